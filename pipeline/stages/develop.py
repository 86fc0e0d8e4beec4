"""The ``develop`` stage: the image sensor model applied to a run's linear frames (re-runnable).

``python -m pipeline develop --run DIR [--config FILE] [--no-progress]``

With ``imaging.enabled`` the renderer keeps each frame's linear radiance
(``mav0/cam0/linear/<ns>.exr``) and ``pipeline render`` develops them at once; this stage does it
again without re-rendering, e.g. under another ISO or JPEG quality (``--config``): every PNG
of ``cam0/data`` is replaced atomically by :func:`pipeline.imaging.develop` of its linear frame
(sensor noise on the per-frame stream ``imaging`` of the run seed and the timestamp, so the same
settings give the same bytes; the lens distortion ``camera.distortion_k1_k2_p1_p2_k3`` first,
:func:`pipeline.imaging.distort_image`), exposed for the time the run was rendered with (its
``render.yaml`` preset's ``shutter_s``, :func:`exposure_time_s`), then ``cam0/develop.yaml``
records the settings, the exposure time, each frame's ISO and the frames' SHA-256. The run's
stored config is not changed: ``develop.yaml`` says what the PNGs hold.
"""

from __future__ import annotations

import argparse
import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from pipeline import seeds
from pipeline.camera import intrinsics, rig_size
from pipeline.config import Config
from pipeline.configio import to_plain
from pipeline.errors import ConfigError, InputError
from pipeline.files.atomic import write_bytes_atomic, write_yaml_atomic
from pipeline.files.exr import read_linear_exr
from pipeline.files.manifest import sha256_file
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, read_cam_index, read_record
from pipeline.imaging import (
    camera_unit,
    develop,
    distort_image,
    exposure,
    jpeg_roundtrip,
    sensor_signal,
)


@dataclass(frozen=True)
class DevelopResult:
    run_dir: Path
    n_frames: int


def develop_run(
    run_dir: Path, config_file: Path | None = None, *, progress: bool = True
) -> DevelopResult:
    """Develop every frame of ``run_dir`` from its linear EXR (module docstring).

    Raises
    ------
    UserError
        Not a run, ``imaging.enabled`` false, a linear frame missing or unreadable.
    """
    root = Path(run_dir)
    resolved = resolve_config(run_dir=root, config_file=config_file)
    cfg = resolved.cfg
    im = cfg.imaging
    if not im.enabled:
        raise ConfigError("imaging.enabled is false: there is no sensor model to apply")
    if im.jpeg_quality and im.output_bits != 8:
        raise ConfigError("imaging.jpeg_quality needs imaging.output_bits 8")
    seed = int(resolved.run.get("seed", cfg.seed))
    rig = RunPaths(root).rig(rig_size(cfg.camera))
    cam_t, _ = read_cam_index(rig[0].cam)
    for paths in rig:  # every camera rendered before anything is developed
        missing = [int(t) for t in cam_t if not paths.linear(int(t)).is_file()]
        if missing:
            raise InputError(
                f"{paths.linear(missing[0])}: missing ({len(missing)} linear frames): render the "
                "run with imaging.enabled first"
            )
    for paths in rig:
        exposure_s = exposure_time_s(paths, cfg)
        hashes, isos = {}, {}
        name = f"develop cam{paths.camera}" if paths.camera else "develop"
        for t in tqdm(cam_t, desc=name, unit="frame", disable=not progress):
            data, isos[int(t)] = develop_frame(cfg, seed, int(t), paths.linear(int(t)),
                                               exposure_s, camera=paths.camera)  # fmt: skip
            write_bytes_atomic(paths.frame(int(t)), data)
            hashes[int(t)] = hashlib.sha256(data).hexdigest()
        unit = replace(cfg, imaging=camera_unit(cfg.imaging, paths.camera))  # its own seed
        write_yaml_atomic(paths.develop_record,
                          develop_record(unit, seed, exposure_s, isos, hashes))  # fmt: skip
    return DevelopResult(root, len(cam_t) * len(rig))


def exposure_time_s(paths: RunPaths, cfg: Config) -> float:
    """The exposure time of a rendered run's frames [s]: its ``render.yaml`` preset's
    ``shutter_s`` (the blur rendered), ``imaging.unblurred_exposure_s`` where that is 0.

    Raises
    ------
    InputError
        No or a malformed ``render.yaml`` (the run is not rendered).
    """
    path = paths.render_log.with_name("render.yaml")
    record = read_record(path, strict=True, what="render record")
    if record is None:
        raise InputError(f"{path}: missing: render the run first")
    preset = record.get("preset")
    shutter = preset.get("shutter_s") if isinstance(preset, dict) else None
    if not isinstance(shutter, (int, float)) or isinstance(shutter, bool) or shutter < 0:
        raise InputError(f"{path}: malformed render record (no preset.shutter_s)")
    return float(shutter) if shutter > 0 else cfg.imaging.unblurred_exposure_s


def develop_frame(
    cfg: Config, seed: int, timestamp_ns: int, linear: Path, exposure_s: float,
    *, camera: int = 0,
) -> tuple[bytes, float]:  # fmt: skip
    """The PNG bytes of one frame of camera ``camera`` of the rig developed from its linear
    EXR ``linear`` (run seed ``seed``, exposed for ``exposure_s`` [s]) and the ISO its exposure
    took.

    The lens distortion first (if any), then the sensor model on the frame's own ``imaging``
    stream, then the JPEG round trip (if ``imaging.jpeg_quality``). Each camera of the rig is a
    unit of its own: its own temporal noise and fixed pattern
    (:func:`pipeline.imaging.camera_unit`).
    """
    im = camera_unit(cfg.imaging, camera)
    rgb, K = _on_the_sensor(cfg, linear)
    rng = seeds.frame_rng(seed, "imaging", timestamp_ns, camera)
    img, exposed = develop(im, rgb, rng, exposure_s=exposure_s, K=K)
    if im.jpeg_quality:
        img = jpeg_roundtrip(img, im.jpeg_quality)
    ok, buf = cv2.imencode(".png", img[..., ::-1])
    if not ok:
        raise InputError(f"{linear}: PNG encoding failed")
    return bytes(buf.tobytes()), exposed.iso(im)


def _on_the_sensor(cfg: Config, linear: Path) -> tuple[np.ndarray, np.ndarray]:
    """The linear frame as it reaches the sensor (through the lens's distortion) and K."""
    rgb = read_linear_exr(linear)
    K = intrinsics(cfg.camera, rgb.shape[1], rgb.shape[0]).K
    dist = np.asarray(cfg.camera.distortion_k1_k2_p1_p2_k3, float)
    if np.any(dist):
        rgb = distort_image(rgb.astype(np.float32), K, dist).astype(np.float64)
    return rgb, K


def frame_iso(cfg: Config, linear: Path, exposure_s: float) -> float:
    """The ISO :func:`develop_frame` takes for the linear frame ``linear`` (its exposure has
    no random draw: the record of frames developed elsewhere)."""
    rgb, K = _on_the_sensor(cfg, linear)
    return exposure(cfg.imaging, sensor_signal(cfg.imaging, rgb, K), exposure_s).iso(cfg.imaging)


def develop_record(
    cfg: Config,
    seed: int,
    exposure_s: float,
    frames_iso: dict[int, float],
    frames_sha256: dict[int, str],
) -> dict[str, Any]:
    """The content of ``cam0/develop.yaml``: the imaging settings, the seed, the exposure time
    [s], each frame's ISO (auto exposure's gain) and every PNG's hash."""
    order = sorted(frames_sha256)
    return {"imaging": to_plain(cfg.imaging), "seed": seed, "exposure_s": exposure_s,
            "frames_iso": {str(t): round(float(frames_iso[t]), 3) for t in order},
            "frames_sha256": {str(t): frames_sha256[t] for t in order}}  # fmt: skip


def record_developed(paths: RunPaths, cfg: Config, seed: int, t_ns: list[int]) -> None:
    """Write each camera's ``develop.yaml`` for frames developed elsewhere (a render worker's:
    the dataset's, the closed loop's), from the PNGs and linear frames on disk."""
    for cam in paths.rig(rig_size(cfg.camera)):
        unit = replace(cfg, imaging=camera_unit(cfg.imaging, cam.camera))
        hashes = {t: sha256_file(cam.frame(t)) for t in t_ns}
        exposure_s = exposure_time_s(cam, cfg)
        isos = {t: frame_iso(unit, cam.linear(t), exposure_s) for t in t_ns}
        write_yaml_atomic(cam.develop_record, develop_record(unit, seed, exposure_s, isos, hashes))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory (rendered)")
    p.add_argument("--config", type=Path, help="YAML overlaying the run's imaging settings")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    res = develop_run(args.run, args.config, progress=not args.no_progress)
    print(f"{res.run_dir}: developed {res.n_frames} frames")
    return 0
