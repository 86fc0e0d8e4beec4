"""Vision in the loop: what the vehicle does on truth, GPS and vision feedback, and what it costs.

1. **The table** (``fast``, the default realistic profile): 3 hover seeds of 30 s and the 7 random
   starts of 15 s (seeds 0-6, the paper stage's episodes), each flown on ``truth``, ``estimate``
   (the onboard GPS filter) and ``vision`` (frames rendered in the loop, ``pipeline fly``). Per
   flight: the fraction of frames whose board is wholly in view (from the true camera pose,
   every inner corner 2 px inside the frame), the true position's hold about the set-point over
   the flight's second half (RMS, max), the onboard filter's position error (RMS from 1 s
   after the first sighting, or over the flight without one) and its position NEES (3 dof,
   per-axis σ: the run records the σ of δp), and the time from the first sighting until the
   vehicle stays within 0.2 m of the set-point.
   Flights are kept in ``runs/bench/loop/`` and not flown again (a long table resumes).
2. **The loop's cost** per frame (render, develop and I/O, detection, PnP, covariance, filter,
   controller) and its real-time factor at ``test``, ``fast`` and ``paper``: a 2 s hover on
   vision (1 s at ``paper``), the onboard K from a calibration of synthetic views (the cost does
   not depend on it).

3. **The controllers** (``LOOP_PART=synthetic``): the same flights for the LQR and the PPO
   policy on ``truth``, ``estimate`` and ``vision`` with the synthetic camera
   (``fly --vision synthetic``: truth + the configured noise, nothing rendered; seconds a
   flight), the same figures.

``BENCH=loop`` runs the cost (minutes); ``LOOP_PART=table`` the table (about 2 h of rendering
on 2 cores, resumable; ``LOOP_FLIGHTS=random-0,random-5`` a part of it),
``LOOP_PART=synthetic`` the controllers (minutes), ``LOOP_PART=all`` the
cost and the table (environment).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pipeline.camera import T_B_C_mounted, intrinsics
from pipeline.config import Config, load_config
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, read_cam_index, read_csv, read_groundtruth
from pipeline.geometry import quat_to_rotmat, transform
from pipeline.metrics import time_to_converge
from pipeline.stages.calibrate import calibrate
from pipeline.stages.fly import fly_run, fly_synthetic
from pipeline.stages.simulate import simulate
from pipeline.trajectories import setpoint_W
from pipeline.vision.synthetic import board_in_view

FEEDBACKS = ("truth", "estimate", "vision")
FLIGHTS = [("hover", s) for s in range(3)] + [("random", s) for s in range(7)]
#: flown in this order, so a table cut short has both kinds: the random starts whose start on
#: GPS keeps the board out of view (seeds 0, 1, 2, 5 on the synthetic camera: the vehicle never
#: sees it, its flight is the GPS one) last
ORDER = [FLIGHTS[i] for i in (0, 6, 7, 9, 1, 2, 3, 4, 5, 8)]
#: "holding": within this of the set-point (the PPO policy, trained in still air, holds the
#: hover in the default wind to 6-14 cm RMS, the LQR to 3-5 cm)
HOLD_M = 0.2
#: the onboard filter's error is scored from this long after the first sighting (before it,
#: the start on GPS: metres)
SETTLE_S = 1.0


def flown(out: Path, traj: str, seed: int, feedback: str, preset: str = "fast",
          duration_s: float | None = None, calibration: Path | None = None,
          controller: str = "ppo", synthetic: bool = False) -> Path:  # fmt: skip
    """The run of one flight (flown once; vision feedback renders as it flies)."""
    name = f"{traj}-seed{seed}-{feedback}" + (f"-{preset}-{duration_s:g}s" if duration_s else "")
    run = out / name
    if (run / "config.yaml").is_file():
        return run
    cfg = load_config(
        overrides={"seed": seed, "controller": {"feedback": feedback, "kind": controller}}
    )
    if feedback == "vision" and synthetic:
        fly_synthetic(cfg, traj, run, duration_s=duration_s, force=True)
    elif feedback == "vision":
        fly_run(cfg, traj, run, duration_s=duration_s, preset=preset, calibration=calibration,
                force=True)  # fmt: skip
    else:  # the flight does not depend on its frames: the board's view from the true pose
        simulate(cfg, traj, run, duration_s, force=True, progress=False)
    return run


def flight_metrics(run: Path, preset: str = "fast") -> dict[str, Any]:
    """The table's figures of one run (module docstring)."""
    cfg: Config = resolve_config(run_dir=run).cfg
    paths = RunPaths(run)
    gt = read_groundtruth(paths)
    p = cfg.preset(preset)
    K = intrinsics(cfg.camera, p.width_px, p.height_px).K
    T_BC = T_B_C_mounted(cfg.camera)
    cam_t, _ = read_cam_index(paths.cam)
    idx = np.searchsorted(gt.timestamps_ns, cam_t)
    seen = np.array([
        board_in_view(K, transform(quat_to_rotmat(gt.q_WB[i]), gt.p_W[i]) @ T_BC, cfg.board,
                      p.width_px, p.height_px, 2.0)
        for i in idx
    ])  # fmt: skip
    sp = setpoint_W(cfg.sim.altitude_m)
    d = np.linalg.norm(gt.p_W - sp, axis=1)
    t = gt.timestamps_ns
    half = t >= t[-1] // 2
    first = int(cam_t[np.argmax(seen)]) if seen.any() else None
    out: dict[str, Any] = {
        "in_view": float(seen.mean()),
        "hold_rms_m": float(np.sqrt(np.mean(d[half] ** 2))),
        "hold_max_m": float(d[half].max()),
        "to_hold_s": math.nan if first is None else time_to_converge(t, d, first, HOLD_M),
        "ekf_rms_m": math.nan,
        "ekf_nees": math.nan,
    }
    if paths.onboard.is_file():
        _, ob = read_csv(paths.onboard, 28)
        err = ob[:, 0:3] - gt.p_W
        after = t >= (first + int(SETTLE_S * 1e9) if first is not None else 0)
        out["ekf_rms_m"] = float(np.sqrt(np.mean(np.sum(err[after] ** 2, axis=1))))
        out["ekf_nees"] = float(np.mean(np.sum((err / ob[:, 19:22]) ** 2, axis=1)[after]))
    fly_record = run / "fly.yaml"
    if fly_record.is_file():
        out["loop"] = yaml.safe_load(fly_record.read_text())
    return out


def table_flights() -> list[tuple[str, int]]:
    """The table's flights in :data:`ORDER`, or those ``LOOP_FLIGHTS`` names (``random-0,hover-2``:
    a part of the table, say the flights another run did not reach)."""
    names = [x.strip() for x in os.environ.get("LOOP_FLIGHTS", "").split(",") if x.strip()]
    if not names:
        return ORDER
    chosen = [(traj, seed) for traj, seed in ORDER if f"{traj}-{seed}" in names]
    unknown = set(names) - {f"{traj}-{seed}" for traj, seed in chosen}
    if unknown:
        raise SystemExit(f"LOOP_FLIGHTS: no flight {sorted(unknown)} (hover-0..2, random-0..6)")
    return chosen


def table(out: Path) -> tuple[dict[str, Any], str]:
    cal, _ = calibrate(load_config(), "fast")  # the onboard K: the rendered calibration
    rows: dict[str, Any] = {}
    for traj, seed in table_flights():
        for fb in FEEDBACKS:
            run = flown(out / "loop", traj, seed, fb, calibration=cal if fb == "vision" else None)
            rows[f"{traj}-seed{seed}-{fb}"] = flight_metrics(run)
            print(f"{traj}-seed{seed}-{fb}: {rows[f'{traj}-seed{seed}-{fb}']}", flush=True)

    return rows, markdown(rows)


def markdown(rows: dict[str, Any], prefix: str = "") -> str:
    """The table's rows as Markdown, flight by flight, the feedbacks side by side."""

    def cell(v: float, fmt: str) -> str:
        return "—" if not np.isfinite(v) else format(v, fmt)

    lines = [
        "| flight | feedback | board in view | hold RMS / max [cm] | ekf RMS [mm] | ekf NEES (3) "
        "| first sighting → hold [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for traj, seed in FLIGHTS:
        for fb in FEEDBACKS:
            r = rows.get(f"{prefix}{traj}-seed{seed}-{fb}")
            if r is None:
                continue
            lines.append(
                f"| {traj} {seed} | {fb} | {100 * r['in_view']:.0f} % | "
                f"{100 * r['hold_rms_m']:.1f} / {100 * r['hold_max_m']:.1f} | "
                f"{cell(1e3 * r['ekf_rms_m'], '.1f')} | {cell(r['ekf_nees'], '.2f')} | "
                f"{cell(r['to_hold_s'], '.2f')} |"
            )
    return "\n".join(lines)


def synthetic(out: Path) -> tuple[dict[str, Any], str]:
    rows: dict[str, Any] = {}
    text = []
    for kind in ("classical", "ppo"):
        for traj, seed in FLIGHTS:
            for fb in FEEDBACKS:
                run = flown(out / f"loop-synthetic-{kind}", traj, seed, fb, controller=kind,
                            synthetic=True)  # fmt: skip
                rows[f"{kind}/{traj}-seed{seed}-{fb}"] = flight_metrics(run)
        text += [f"Controller `{kind}` (vision: the synthetic camera):", "",
                 markdown(rows, f"{kind}/"), ""]  # fmt: skip
    return rows, "\n".join(text)


def cost(out: Path) -> tuple[dict[str, Any], str]:
    rows: dict[str, Any] = {}
    for preset, duration in (("test", 2.0), ("fast", 2.0), ("paper", 1.0)):
        cal, _ = calibrate(load_config(), preset, cache_dir=out / "loop-cal", synthetic=True)
        run = flown(out / "loop-cost", "hover", 0, "vision", preset, duration, cal)
        rows[preset] = yaml.safe_load((run / "fly.yaml").read_text())
    keys = ("render_s", "develop_io_s", "detect_ms", "pnp_ms", "covariance_ms", "filter_ms",
            "controller_ms")  # fmt: skip
    lines = ["| preset | " + " | ".join(keys) + " | real-time factor |",
             "|---|" + "---|" * (len(keys) + 1)]  # fmt: skip
    for preset, r in rows.items():
        c = r["cost_per_frame"]
        lines.append(f"| {preset} | " + " | ".join(f"{c[k]:.4g}" for k in keys)
                     + f" | {r['realtime_factor']:.3g} |")  # fmt: skip
    return rows, "\n".join(lines)


def main(out: Path) -> str:
    part = os.environ.get("LOOP_PART", "cost")
    result: dict[str, Any] = {"load": os.getloadavg()}
    md = ["## Vision in the loop (bench_loop)"]
    if part in ("all", "cost"):
        result["cost"], text = cost(out)
        md += ["The loop's cost per frame (a hover on vision, default profile):", "", text]
    if part in ("all", "table"):
        result["table"], text = table(out)
        md += ["", "Truth, GPS and vision feedback (fast, default profile):", "", text]
    if part == "synthetic":
        result["synthetic"], text = synthetic(out)
        md += ["", "LQR and PPO on truth, GPS and synthetic vision:", "", text]
    out.mkdir(parents=True, exist_ok=True)
    (out / "loop.json").write_text(json.dumps(result, indent=1, default=str))
    return "\n".join(md)
