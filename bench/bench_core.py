"""Core benchmark: dynamics + sensors against RotorPy, conventional estimator, ``make simulate``.

All figures are measured in the same process run, so the ratios compare like with like.
RotorPy (``pip install '.[bench]'``) integrates with ``scipy.integrate.solve_ivp`` (RK45,
adaptive); ours is a fixed-step RK4 at the 100 Hz system rate.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, load_config
from pipeline.dynamics import State, make_vehicle, specific_force_B, step
from pipeline.estimators.conventional import mems_model, run_conventional
from pipeline.files.atomic import write_text_atomic
from pipeline.files.rundir import RunPaths, read_groundtruth
from pipeline.files.sensorlog import read_sensor_log
from pipeline.stages.simulate import simulate

N_STEPS = 2000


def _rate(fn, n: int) -> float:
    """Calls of ``fn`` per second over ``n`` calls (best of three)."""
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def ours_steps_per_s() -> dict[str, float]:
    cfg = load_config()
    vehicle = make_vehicle(cfg.vehicle)
    u = np.full(4, vehicle.hover_force_N) * np.array([1.01, 0.99, 1.0, 1.0])
    state = [State(np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3))]

    def one() -> None:
        s = state[0]
        specific_force_B(vehicle, s, u)  # what the accelerometer reads at this step
        state[0] = step(vehicle, s, u, cfg.sim.dt_s, cfg.sim.dynamics_substeps)

    return {"dynamics_sensors_steps_per_s": _rate(one, N_STEPS)}


def rotorpy_steps_per_s() -> dict[str, float] | None:
    try:
        from rotorpy.sensors.imu import Imu
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None
    vehicle = Multirotor(quad_params)
    imu = Imu(sampling_rate=100)
    speeds = np.full(4, 1788.53)
    state = [dict(vehicle.initial_state)]

    def one() -> None:
        s = state[0]
        sdot = vehicle.statedot(s, {"cmd_motor_speeds": speeds}, 0.01)
        imu.measurement(s, sdot, with_noise=True)
        state[0] = vehicle.step(s, {"cmd_motor_speeds": speeds}, 0.01)

    return {"dynamics_sensors_steps_per_s": _rate(one, N_STEPS // 4)}


def conventional_us_per_step(run: Path) -> float:
    cfg = load_config()
    paths = RunPaths(run)
    log = read_sensor_log(paths)
    gt = read_groundtruth(paths)
    t0 = time.perf_counter()
    run_conventional(mems_model(cfg), log, gt.p_W[0], gt.v_W[0], gt.q_WB[0])
    return (time.perf_counter() - t0) / len(log.timestamps_ns) * 1e6


def make_simulate_wall_s(out_dir: Path) -> float:
    run = out_dir / "sim-hover"
    t0 = time.perf_counter()
    subprocess.run(
        ["make", "-s", "simulate", "TRAJ=hover", f"SIM_RUN={run}"],
        cwd=REPO_ROOT, check=True, capture_output=True,
    )  # fmt: skip
    return time.perf_counter() - t0


def main(out_dir: Path) -> str:
    out_dir.mkdir(parents=True, exist_ok=True)
    ours = ours_steps_per_s()
    theirs = rotorpy_steps_per_s()
    cfg = load_config()
    run = out_dir / "core-hover"
    simulate(cfg, "hover", run, None, force=True, progress=False)
    conv_us = conventional_us_per_step(run)
    wall = make_simulate_wall_s(out_dir)
    result = {
        "ours": ours,
        "rotorpy": theirs,
        "conventional_us_per_step": conv_us,
        "make_simulate_hover_wall_s": wall,
        "python": sys.version.split()[0],
    }
    write_text_atomic(out_dir / "core.json", json.dumps(result, indent=2) + "\n")
    lines = ["## Core: dynamics, sensors, conventional estimator", ""]
    lines += ["| measure | value |", "|---|---|"]
    o = ours["dynamics_sensors_steps_per_s"]
    lines.append(f"| ours: RK4 dynamics + accelerometer, steps/s | {o:,.0f} |")
    if theirs is not None:
        r = theirs["dynamics_sensors_steps_per_s"]
        lines.append(f"| RotorPy Multirotor.step + Imu, steps/s | {r:,.0f} |")
        lines.append(f"| ratio ours / RotorPy | {o / r:.1f}× |")
    else:
        lines.append("| RotorPy | not installed (`pip install '.[bench]'`) |")
    lines.append(f"| conventional estimator, µs/step (paper: 1160) | {conv_us:.1f} |")
    lines.append(f"| `make simulate TRAJ=hover` (30 s flight), wall s | {wall:.2f} |")
    return "\n".join(lines)
