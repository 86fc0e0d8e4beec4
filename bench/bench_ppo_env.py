"""Training-environment benchmark: environment steps per second (zero actions, auto-reset) of
SB3's ``DummyVecEnv`` and ``SubprocVecEnv`` over :class:`pipeline.envs.quadrotor.QuadrotorEnv`
(:func:`pipeline.dynamics.step` per vehicle) and of the batched
:class:`~pipeline.envs.vector.QuadrotorVecEnv` that training uses, measured in the same run.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from pipeline.config import load_config
from pipeline.files.atomic import write_text_atomic

SECONDS = 3.0


def _steps_per_s(venv: object, n_envs: int) -> float:
    venv.reset()  # type: ignore[attr-defined]
    actions = np.zeros((n_envs, 4), dtype=np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < SECONDS:
        venv.step(actions)  # type: ignore[attr-defined]
        n += n_envs
    rate = n / (time.perf_counter() - t0)
    venv.close()  # type: ignore[attr-defined]
    return rate


def main(out_dir: Path) -> str:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from pipeline.envs.quadrotor import QuadrotorEnv
    from pipeline.envs.vector import QuadrotorVecEnv

    cfg = load_config()
    cores = os.cpu_count() or 1
    load = os.getloadavg()[0]
    fns = [lambda: QuadrotorEnv(cfg) for _ in range(cores)]
    rows = {
        f"DummyVecEnv x{cores}": _steps_per_s(DummyVecEnv(fns), cores),
        f"SubprocVecEnv x{cores}": _steps_per_s(SubprocVecEnv(fns), cores),
        "QuadrotorVecEnv x128 (batched)": _steps_per_s(QuadrotorVecEnv(cfg, 128), 128),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"steps_per_s": rows, "cpu_count": cores, "load_average_1min": load}
    write_text_atomic(out_dir / "ppo_env.json", json.dumps(record, indent=2) + "\n")
    base = rows[f"DummyVecEnv x{cores}"]
    lines = [
        "## PPO training environment (env steps per second, same run)",
        "",
        "| vector environment | steps/s | vs DummyVecEnv |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {v:,.0f} | {v / base:.1f}× |" for k, v in rows.items()]
    lines += ["", f"{cores} CPU cores, 1-min load average {load:.1f} at the start."]
    return "\n".join(lines)
