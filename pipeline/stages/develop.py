"""The ``develop`` stage: the image sensor model applied to a run's linear frames (re-runnable).

``python -m pipeline develop --run DIR [--config FILE] [--no-progress]``

With ``imaging.enabled`` the renderer keeps each frame's linear radiance
(``mav0/cam0/linear/<ns>.exr``) and ``pipeline render`` develops them at once; this stage does it
again without re-rendering, e.g. under another ISO or JPEG quality (``--config``): every PNG
of ``cam0/data`` is replaced atomically by :func:`pipeline.imaging.develop` of its linear frame
(sensor noise on the per-frame stream ``imaging`` of the run seed and the timestamp, so the same
settings give the same bytes; the lens distortion ``camera.distortion_k1_k2_p1_p2_k3`` first,
:func:`pipeline.imaging.distort_image`), then ``cam0/develop.yaml`` records the settings and
the frames' SHA-256. The run's stored config is not changed: ``develop.yaml`` says what the
PNGs hold.
"""

from __future__ import annotations

import argparse
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from pipeline import seeds
from pipeline.camera import intrinsics
from pipeline.config import Config
from pipeline.configio import to_plain
from pipeline.errors import ConfigError, InputError
from pipeline.files.atomic import write_bytes_atomic, write_yaml_atomic
from pipeline.files.exr import read_linear_exr
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, read_cam_index
from pipeline.imaging import develop, distort_image, jpeg_roundtrip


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
    paths = RunPaths(Path(run_dir))
    resolved = resolve_config(run_dir=paths.root, config_file=config_file)
    cfg = resolved.cfg
    im = cfg.imaging
    if not im.enabled:
        raise ConfigError("imaging.enabled is false: there is no sensor model to apply")
    if im.jpeg_quality and im.output_bits != 8:
        raise ConfigError("imaging.jpeg_quality needs imaging.output_bits 8")
    cam_t, _ = read_cam_index(paths.cam)
    missing = [int(t) for t in cam_t if not paths.linear(int(t)).is_file()]
    if missing:
        raise InputError(
            f"{paths.linear(missing[0])}: missing ({len(missing)} linear frames): render the run "
            "with imaging.enabled first"
        )
    seed = int(resolved.run.get("seed", cfg.seed))
    hashes = {}
    for t in tqdm(cam_t, desc="develop", unit="frame", disable=not progress):
        data = develop_frame(cfg, seed, int(t), paths.linear(int(t)))
        write_bytes_atomic(paths.frame(int(t)), data)
        hashes[int(t)] = hashlib.sha256(data).hexdigest()
    write_yaml_atomic(paths.develop_record, develop_record(cfg, seed, hashes))
    return DevelopResult(paths.root, len(cam_t))


def develop_frame(cfg: Config, seed: int, timestamp_ns: int, linear: Path) -> bytes:
    """The PNG bytes of one frame developed from its linear EXR ``linear`` (run seed ``seed``).

    The lens distortion first (if any), then the sensor model on the frame's own ``imaging``
    stream, then the JPEG round trip (if ``imaging.jpeg_quality``).
    """
    im = cfg.imaging
    rgb = read_linear_exr(linear)
    dist = np.asarray(cfg.camera.distortion_k1_k2_p1_p2_k3, float)
    if np.any(dist):
        K = intrinsics(cfg.camera, rgb.shape[1], rgb.shape[0]).K
        rgb = distort_image(rgb.astype(np.float32), K, dist).astype(np.float64)
    img = develop(im, rgb, seeds.frame_rng(seed, "imaging", timestamp_ns))
    if im.jpeg_quality:
        img = jpeg_roundtrip(img, im.jpeg_quality)
    ok, buf = cv2.imencode(".png", img[..., ::-1])
    if not ok:
        raise InputError(f"{linear}: PNG encoding failed")
    return bytes(buf.tobytes())


def develop_record(cfg: Config, seed: int, frames_sha256: dict[int, str]) -> dict[str, Any]:
    """The content of ``cam0/develop.yaml``: the imaging settings, the seed, every PNG's hash."""
    hashes = {str(t): frames_sha256[t] for t in sorted(frames_sha256)}
    return {"imaging": to_plain(cfg.imaging), "seed": seed, "frames_sha256": hashes}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory (rendered)")
    p.add_argument("--config", type=Path, help="YAML overlaying the run's imaging settings")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    res = develop_run(args.run, args.config, progress=not args.no_progress)
    print(f"{res.run_dir}: developed {res.n_frames} frames")
    return 0
