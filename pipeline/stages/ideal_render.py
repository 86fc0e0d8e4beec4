"""Render a run's frames with the ideal reference renderer (:mod:`pipeline.vision.ideal`).

The run directory comes out as a Cycles render's does (``cam0/data`` PNGs, ``cam0/linear``
EXRs with ``imaging.enabled``, ``render.csv``, ``render.yaml``, ``cam0/sensor.yaml``), so
develop, detection and evaluation read it unchanged; ``render.yaml`` says ``renderer: ideal``.
The PNG is the sRGB encoding of the radiance (Blender's ``Standard`` view at 0 EV); the frame's
exposure is the mean of the ideal images at its exposure keys. Resumes frame by frame.
"""

from __future__ import annotations

import resource
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pipeline.camera import rig_size
from pipeline.errors import ConfigError, InputError
from pipeline.files.atomic import (
    atomic_path,
    write_bytes_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from pipeline.files.exr import write_linear_exr
from pipeline.files.renderplan import (
    camera_sensor_yaml,
    format_render_log,
    plan_render,
    read_render_log,
)
from pipeline.imaging import srgb_encode
from pipeline.vision.ideal import ideal_exposure


def render_ideal(run_dir: Path, preset: str, samples: int, *, progress: bool = True) -> int:
    """Render every missing frame of ``run_dir`` ideally; returns how many were rendered.

    No depth pass is written. Raises ConfigError for a rolling shutter (the ideal renderer
    exposes globally), a sheet that is not flat (it draws the printed plane) or objects on the
    print (``world.clutter_on_board``).
    """
    plan = plan_render(Path(run_dir), preset, threads=1)
    if plan.cfg.camera.readout_ms > 0:
        raise ConfigError("the ideal renderer has no rolling shutter (camera.readout_ms > 0)")
    if not plan.cfg.board.flat:
        raise ConfigError("the ideal renderer draws a flat print: set board.curl_m, sag_m and "
                          "waviness_m to 0")  # fmt: skip
    if rig_size(plan.cfg.camera) > 1:
        raise ConfigError("the ideal renderer draws cam0 alone: set camera.stereo_baseline_m "
                          "to 0 and camera.forward_camera to false")  # fmt: skip
    if plan.cfg.world.clutter_on_board > 0:
        raise ConfigError("the ideal renderer draws the print unoccluded: set "
                          "world.clutter_on_board to 0")  # fmt: skip
    paths = plan.paths
    paths.cam_frames.mkdir(parents=True, exist_ok=True)
    if plan.cfg.imaging.enabled:
        paths.linear_frames.mkdir(parents=True, exist_ok=True)
    write_yaml_atomic(paths.render_log.with_name("render.yaml"),
                      {**plan.record, "renderer": "ideal", "lattice_samples": samples})  # fmt: skip
    write_yaml_atomic(paths.cam_sensor, camera_sensor_yaml(plan.cfg, plan.intrinsics))
    log = read_render_log(paths.render_log)  # no depth pass: a frame is its PNG (and EXR)
    rows = {f.timestamp_ns: log[f.timestamp_ns] for f in plan.frames if f.timestamp_ns in log
            and f.png.is_file() and (f.linear is None or f.linear.is_file())}  # fmt: skip
    todo = [f for f in plan.frames if f.timestamp_ns not in rows]
    K, cfg = plan.intrinsics.K, plan.cfg
    for frame in tqdm(todo, desc=f"ideal {preset}", unit="frame", disable=not progress):
        t0 = time.perf_counter()
        keys = [T for _, T in frame.exposure_keys] or [frame.T_W_C]
        grey = ideal_exposure(keys, K, cfg.board, cfg.world, plan.preset, samples=samples)
        rgb = np.repeat(grey[..., None], 3, axis=2)
        seconds = time.perf_counter() - t0
        if frame.linear is not None:
            with atomic_path(frame.linear) as tmp:
                write_linear_exr(tmp, rgb)
        ok, buf = cv2.imencode(".png", np.round(srgb_encode(rgb) * 255).astype(np.uint8))
        if not ok:
            raise InputError(f"{frame.png}: PNG encoding failed")
        write_bytes_atomic(frame.png, buf.tobytes())
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        rows[frame.timestamp_ns] = f"{frame.timestamp_ns},{seconds:.4f},{samples},-1,1,{rss:.1f}"
        write_text_atomic(paths.render_log, format_render_log(rows))
    return len(todo)
