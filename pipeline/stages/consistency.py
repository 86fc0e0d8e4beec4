"""The ``consistency`` stage: the ``ekf``'s NEES averaged over many seeds (Monte Carlo).

``python -m pipeline consistency --out DIR [--config FILE] [--seeds N] [--vision
synthetic|frames] [--preset NAME]``

One run's NEES is one draw of run-constant errors (the calibration's, the receiver's slow
wander, the turn-on biases), so its time average says little about the covariance; the
average over M independent runs does (Bar-Shalom, Li, Kirubarajan 2001, §5.4). For each of
the hover and random-start trajectories, seeds 0 … N-1 are flown (``DIR/<traj>-seed<N>``,
simulated if missing, as the paper stage lays them out), the ekf is run on each, and at every
step ``k`` the average ``ε̄_k = (1/M) Σ_i ε_k^i`` of the position (3 dof), attitude (3) and pose
(6) NEES is compared with the two-sided χ² 95 % interval ``χ²_{M d}(0.025, 0.975) / M``. The
stage reports the time average of ``ε̄_k`` and the share of steps whose ``ε̄_k`` lies inside.

Vision: ``synthetic`` (default) poses from the truth plus noise and a calibration error drawn per
run (``estimators.synthetic_vision.calibration_std_px``, considered by the ekf);
``frames``: each run rendered at ``--preset`` (the renderer resumes), the camera calibrated on
rendered views (cached), the board detected with that calibrated K. ``--calibration per-seed``
(default) calibrates seed s on its own views and noise (``vision.calibration.seed = s``, the
hover and the random start of a seed sharing it), so the average runs over the calibration's
error too; ``shared`` detects every seed with the config's one calibration, an average
conditional on that calibration's draw. Results go to
``DIR/consistency.json``, ``DIR/consistency.md`` and the plot ``DIR/consistency.png``, with the
conditions; ``--noise-scale S`` scales every noise figure the filter is tuned with
(``estimators.ekf.noise_scale``) on the same flights, into ``consistency-noise-x<S>.*``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pipeline import metrics as M
from pipeline.config import Config
from pipeline.configio import to_plain
from pipeline.errors import InputError
from pipeline.estimators.runner import ekf_nees_series, ekf_vision_covariances
from pipeline.files.atomic import write_text_atomic
from pipeline.files.calibration_file import DEFAULT_CACHE
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, frame_size, frames_complete, read_groundtruth
from pipeline.files.sensorlog import read_sensor_log
from pipeline.report.document import to_json_text
from pipeline.report.plots import plot_consistency
from pipeline.stages.calibrate import calibrate
from pipeline.stages.common import launch_renderer
from pipeline.stages.evaluate import load_vision
from pipeline.stages.simulate import simulate

log = logging.getLogger(__name__)

TRAJECTORIES = ("hover", "random")
#: ``--calibration``: each seed its own calibration, or the config's one for every seed
CALIBRATIONS = ("per-seed", "shared")
BLOCKS = {"position": 3, "attitude": 3, "pose": 6}
CONFIDENCE = 0.95
#: the config sections a flight's data depend on (the filter's may change between reports)
FLIGHT_SECTIONS = ("sim", "vehicle", "disturbances", "sensors", "controller", "trajectories")


def seed_config(cfg: Config, seed: int, calibration: str) -> Config:
    """The config of seed ``seed``'s run: its seed, and with ``calibration`` ``per-seed`` its
    own calibration's (``vision.calibration.seed``: other views, other noise)."""
    if calibration == "per-seed":
        cal = dataclasses.replace(cfg.vision.calibration, seed=seed)
        cfg = dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, calibration=cal))
    return dataclasses.replace(cfg, seed=seed)


def run_seed(
    out: Path, cfg: Config, traj: str, seed: int, vision: str, preset: str,
    calib_cache: Path, calibration: str = "per-seed",
) -> dict[str, np.ndarray]:  # fmt: skip
    """Fly (if missing), calibrate and render (frames), and run the ekf on one seed: its
    per-step NEES. With frames the seed's calibration (its own, or the shared one) is made if
    it is not cached, and the board is detected with its K: never the exported exact K."""
    run_dir = out / f"{traj}-seed{seed}"
    paths = RunPaths(run_dir)
    if not paths.config.is_file():
        simulate(dataclasses.replace(cfg, seed=seed), traj, run_dir, progress=False, force=True)
    stored = resolve_config(run_dir=paths.root).cfg  # before any calibration or render
    if any(to_plain(getattr(stored, k)) != to_plain(getattr(cfg, k)) for k in FLIGHT_SECTIONS):
        raise InputError(
            f"{run_dir}: flown under another config than this one (its "
            f"{', '.join(FLIGHT_SECTIONS)} differ): use another --out"
        )
    run_cfg = seed_config(cfg, seed, calibration)  # the filter and the calibration are its
    calibration_file = None
    if vision == "frames":
        calibration_file, _ = calibrate(run_cfg, preset, cache_dir=calib_cache)  # (cached)
        if not frames_complete(paths):
            launch_renderer(run_dir, preset, progress=False)
    gt = read_groundtruth(paths)
    sensor_log = read_sensor_log(paths)
    source = "frames" if vision == "frames" else "synthetic"
    vis = load_vision(paths, run_cfg, gt, source, False, calibration_file, calib_cache)  # type: ignore[arg-type]
    size = frame_size(paths) if vis.source == "poses.csv" else None
    noise, _ = ekf_vision_covariances(run_cfg, vis.poses, size, vis.intrinsics_cov_px2)
    return ekf_nees_series(run_cfg, sensor_log, gt, vis.poses, size, noise)


def summarise(series: list[dict[str, np.ndarray]]) -> dict[str, Any]:
    """The Monte Carlo average NEES of each block over the runs of one trajectory."""
    m = len(series)
    n = min(len(s["pose"]) for s in series)
    out: dict[str, Any] = {"runs": m, "steps": n}
    for err in ("position_error_m", "attitude_error_rad"):
        out[err.replace("_error", "_rms")] = float(
            np.sqrt(np.mean([np.mean(s[err][:n] ** 2) for s in series]))
        )
    for block, dof in BLOCKS.items():
        avg = np.mean([s[block][:n] for s in series], axis=0)
        lo, hi = M.chi2_interval(dof, m, CONFIDENCE)
        out[block] = {
            "dof": dof, "mean": float(np.mean(avg)), "median": float(np.median(avg)),
            "interval": [lo, hi], "frac_in_interval": float(np.mean((avg >= lo) & (avg <= hi))),
            "average_per_step": avg,
        }  # fmt: skip
    return out


def report_stem(cfg: Config) -> str:
    """``consistency``, or ``consistency-noise-x<s>`` for a filter whose noise figures are
    scaled by ``estimators.ekf.noise_scale`` = s ≠ 1 (the runs are shared: only the filter
    differs)."""
    s = cfg.estimators.ekf.noise_scale
    return "consistency" if s == 1.0 else f"consistency-noise-x{s:g}"


def consistency(
    out: Path, cfg: Config, seeds: int, vision: str, preset: str, *,
    calib_cache: Path = DEFAULT_CACHE, progress: bool = True, calibration: str = "per-seed",
) -> dict[str, Any]:  # fmt: skip
    """Run (or resume) every seed of both trajectories; write the report; return its document.

    The filter is the config's (``estimators.ekf``, with its ``noise_scale``); the flights are
    the config's with seeds 0 … N-1, flown once and shared by every tuning."""
    if seeds < 2:
        raise InputError(f"--seeds {seeds}: a Monte Carlo average needs at least 2 runs")
    cfg.preset(preset)  # ConfigError early for an unknown preset
    if calibration not in CALIBRATIONS:
        raise InputError(f"--calibration {calibration}: one of {', '.join(CALIBRATIONS)}")
    results: dict[str, Any] = {}
    jobs = [(t, s) for t in TRAJECTORIES for s in range(seeds)]
    series: dict[str, list[dict[str, np.ndarray]]] = {t: [] for t in TRAJECTORIES}
    for traj, seed in tqdm(jobs, desc="consistency", unit="run", disable=not progress):
        series[traj].append(
            run_seed(out, cfg, traj, seed, vision, preset, calib_cache, calibration)
        )
    for traj in TRAJECTORIES:
        results[traj] = summarise(series[traj])
    doc = {
        "vision": vision, "preset": preset, "seeds": list(range(seeds)),
        "calibration": calibration if vision == "frames" else "drawn per seed (synthetic)",
        "tuning": cfg.estimators.ekf.tuning, "noise_scale": cfg.estimators.ekf.noise_scale,
        "confidence": CONFIDENCE, "conditions": cfg.conditions(),
        "trajectories": {
            t: {k: ({kk: vv for kk, vv in v.items() if kk != "average_per_step"}
                    if isinstance(v, dict) else v) for k, v in r.items()}
            for t, r in results.items()
        },
    }  # fmt: skip
    stem = report_stem(cfg)
    write_text_atomic(out / f"{stem}.json", to_json_text(doc))
    write_text_atomic(out / f"{stem}.md", render_report(doc))
    curves = {
        traj: {b: (r[b]["average_per_step"], tuple(r[b]["interval"])) for b in BLOCKS}
        for traj, r in results.items()
    }
    plot_consistency(
        out / f"{stem}.png", curves, cfg.sim.dt_s,
        f"ekf ({cfg.estimators.ekf.tuning} tuning x{cfg.estimators.ekf.noise_scale:g}), {vision} "
        f"vision, {seeds} seeds; " + "; ".join(f"{k} {v}" for k, v in cfg.conditions().items()),
    )  # fmt: skip
    return doc


def render_report(doc: dict[str, Any]) -> str:
    """The Markdown table of the average NEES (one row per trajectory and block)."""
    c = doc["conditions"]
    lines = [
        "# ekf consistency over seeds (Monte Carlo average NEES)", "",
        f"Vision: {doc['vision']}, preset {doc['preset']}, seeds 0-{len(doc['seeds']) - 1}, "
        f"calibration {doc.get('calibration', 'shared')}; "
        f"filter tuning: {doc['tuning']} x{doc['noise_scale']:g}; conditions: {c}.", "",
        "| trajectory | block | dof | average NEES | χ² 95 % interval | steps inside | RMS error |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for traj, r in doc["trajectories"].items():
        for block in BLOCKS:
            b = r[block]
            lo, hi = b["interval"]
            err = {
                "position": f"{1e3 * r['position_rms_m']:.2f} mm",
                "attitude": f"{1e3 * r['attitude_rms_rad']:.2f} mrad", "pose": "",
            }[block]  # fmt: skip
            lines.append(
                f"| {traj} ({r['runs']} runs) | {block} | {b['dof']} | {b['mean']:.2f} | "
                f"{lo:.2f}-{hi:.2f} | {100 * b['frac_in_interval']:.0f} % | {err} |"
            )
    return "\n".join(lines) + "\n"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("runs/consistency"), help="output directory")
    p.add_argument("--config", type=Path, help="YAML overlaying configs/default.yaml")
    p.add_argument("--seeds", type=int, default=20, help="seeds 0 … N-1 per trajectory (≥ 2)")
    p.add_argument("--vision", choices=("synthetic", "frames"), default="synthetic",
                   help="synthetic poses, or render + calibrate + detect")  # fmt: skip
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset for --vision frames (default: the config's)")  # fmt: skip
    p.add_argument("--noise-scale", type=float, metavar="S",
                   help="scale the filter's noise figures (tuning table: 0.5, 1, 2)")  # fmt: skip
    p.add_argument("--calibration", choices=CALIBRATIONS, default="per-seed",
                   help="--vision frames: calibrate each seed on its own views (default), or "
                   "one calibration for every seed")  # fmt: skip


def run_cli(args: argparse.Namespace) -> int:
    cfg = resolve_config(config_file=args.config).cfg
    preset = args.preset or cfg.render.preset
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"{args.out}: exists and is not a directory")
    if args.noise_scale is not None:
        if not (math.isfinite(args.noise_scale) and args.noise_scale > 0.0):
            raise InputError(f"--noise-scale {args.noise_scale}: must be positive")
        ekf = dataclasses.replace(cfg.estimators.ekf, noise_scale=args.noise_scale)
        cfg = dataclasses.replace(cfg, estimators=dataclasses.replace(cfg.estimators, ekf=ekf))
    consistency(args.out, cfg, args.seeds, args.vision, preset, calibration=args.calibration)
    print((args.out / f"{report_stem(cfg)}.md").read_text())
    return 0
