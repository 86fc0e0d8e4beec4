"""Estimator benchmark: milliseconds per IMU step of the ``ekf`` (31 error states: the GPS
wander, the accelerometer's scale factors, the intrinsics and the print's shape considered),
the ``gps_ekf`` and the conventional MEMS integration (the baseline, measured in the same run
on the same log), and per frame of the vision noise (the PnP covariance and the consider
Jacobian).

The log is a 30 s default-profile hover (3,001 IMU steps, 301 frames, GPS at 10 Hz), vision
poses synthetic with a calibration error considered: what ``evaluate`` runs, without the files.
Best of three runs each.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pipeline.config import load_config
from pipeline.estimators.conventional import mems_model, run_conventional
from pipeline.estimators.ekf import run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.runner import ekf_vision_covariances, vision_covariances
from pipeline.files.atomic import write_text_atomic
from pipeline.files.rundir import RunPaths, read_groundtruth
from pipeline.files.sensorlog import read_sensor_log
from pipeline.stages.evaluate import load_vision
from pipeline.stages.simulate import simulate


def _best_s(fn: Callable[[], object], repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(out_dir: Path) -> str:
    cfg = load_config()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "hover"
        simulate(cfg, "hover", run, progress=False, force=True)
        paths = RunPaths(run)
        gt, log = read_groundtruth(paths), read_sensor_log(paths)
        vin = load_vision(paths, cfg, gt, "synthetic", False)  # as evaluate --vision synthetic
    vis, k_cov = vin.poses, vin.intrinsics_cov_px2
    assert vis is not None
    noise, _ = ekf_vision_covariances(cfg, vis, None, k_cov)
    assert noise is not None
    x0 = (gt.p_W[0], gt.v_W[0], gt.q_WB[0])
    n = len(log.timestamps_ns)
    ekf = ekf_model(cfg, True, None, k_cov)
    gps = ekf_model(cfg, False)
    mems = mems_model(cfg)
    t_conv = _best_s(lambda: run_conventional(mems, log, *x0))
    jac = noise.consider_jac
    t_ekf = _best_s(lambda: run_ekf(ekf, log, vis, *x0, noise.cov, vision_consider_jac=jac))
    t_gps = _best_s(lambda: run_ekf(gps, log, None, *x0))
    found = int(vis.found.sum())
    # the PnP covariance path of detected frames (640 x 360): the poses with a 0.05 px RMS
    vis_frames = dataclasses.replace(vis, reproj_rms_px=np.full(len(vis.timestamps_ns), 0.05))
    t_cov = _best_s(lambda: vision_covariances(cfg, vis_frames, (640, 360)))
    t_noise = _best_s(lambda: ekf_vision_covariances(cfg, vis_frames, (640, 360), k_cov))
    res = {
        "steps": n, "frames_found": found,
        "conventional_ms_per_step": 1e3 * t_conv / n,
        "ekf_ms_per_step": 1e3 * t_ekf / n, "gps_ekf_ms_per_step": 1e3 * t_gps / n,
        "pnp_covariance_ms_per_frame": 1e3 * t_cov / max(found, 1),
        "vision_noise_ms_per_frame": 1e3 * t_noise / max(found, 1),
    }  # fmt: skip
    write_text_atomic(out_dir / "estimators.json", json.dumps(res, indent=1) + "\n")
    c = res["conventional_ms_per_step"]
    rows = [
        ("conventional (baseline)", c),
        ("gps_ekf (31 states, no vision)", res["gps_ekf_ms_per_step"]),
        ("ekf (31 states, vision every 10 steps)", res["ekf_ms_per_step"]),
    ]
    lines = [
        "## Estimators", "",
        f"30 s default-profile hover, {n} IMU steps, {found} vision poses (synthetic, the "
        "calibration's error considered); best of three.", "",
        "| estimator | ms / step | × conventional |", "|---|---|---|",
        *(f"| {name} | {v:.4f} | {v / c:.1f} |" for name, v in rows), "",
        f"Vision noise per found frame (640 × 360): PnP covariance "
        f"{res['pnp_covariance_ms_per_frame']:.2f} ms, with the consider Jacobian "
        f"{res['vision_noise_ms_per_frame']:.2f} ms.",
    ]  # fmt: skip
    return "\n".join(lines)
