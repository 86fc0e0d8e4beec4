"""Controller benchmark: microseconds per control step of the PPO policy (NumPy, as flown, and the
same network in torch) and of the LQR, all measured in this run on the same states.

A control step is the full ``controller(state, p_ref_W) -> u`` call (error state, observation,
forward pass, force mapping) for the NumPy policy and the LQR. The torch figure is the forward
pass alone (batch of one, ``torch.no_grad``, one thread) of the committed policy's weights
loaded into ``torch.nn`` layers, what flying with torch would cost at least; it is compared
with the NumPy forward pass alone. Also the batched NumPy step over 128 vehicles, per vehicle.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pipeline.config import load_config
from pipeline.controllers import error_state, make_controller
from pipeline.controllers.classical import LqrController
from pipeline.dynamics import make_vehicle
from pipeline.files.atomic import write_text_atomic
from pipeline.files.policy import flight_policy
from pipeline.trajectories import random_initial_state, setpoint_W

N_CALLS = 3000


def _us_per_call(fn: Callable[[int], object], n: int = N_CALLS) -> float:
    """Best-of-five mean time per call of ``fn(i)`` [µs]."""
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(n):
            fn(i)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / n


def main(out_dir: Path) -> str:
    import torch

    cfg = load_config()
    vehicle = make_vehicle(cfg.vehicle)
    sp = setpoint_W(cfg.sim.altitude_m)
    rng = np.random.default_rng(0)
    states = [random_initial_state(cfg.trajectory("random"), sp, rng) for _ in range(64)]
    ppo = make_controller(cfg.controller, vehicle, cfg.sim.dt_s, flight_policy(cfg.controller))
    lqr = LqrController.design(vehicle, cfg.controller.lqr, cfg.sim.dt_s)
    pol = ppo.policy

    layers: list[torch.nn.Module] = []
    for W, b in zip(pol.weights, pol.biases):
        lin = torch.nn.Linear(W.shape[1], W.shape[0])
        lin.weight.data, lin.bias.data = (
            torch.tensor(W, dtype=torch.float32),
            torch.tensor(b, dtype=torch.float32),
        )
        layers += [lin, torch.nn.Tanh()]
    net = torch.nn.Sequential(*layers)
    W_out = torch.tensor(pol.W_out, dtype=torch.float32)
    with torch.no_grad():
        h0 = net(torch.zeros(1, 12))
    obs = [
        torch.tensor(pol.observation(error_state(s, sp))[None, :], dtype=torch.float32)
        for s in states
    ]
    torch.set_num_threads(1)

    def torch_forward(i: int) -> object:
        with torch.no_grad():
            return (net(obs[i % 64]) - h0) @ W_out.T

    obs_np = [pol.observation(error_state(s, sp)) for s in states]
    e_batch = np.stack([error_state(s, sp) for s in states] * 2)  # (128, 12)
    results = {
        "numpy_policy_us": _us_per_call(lambda i: ppo(states[i % 64], sp)),
        "numpy_forward_us": _us_per_call(lambda i: pol.action(obs_np[i % 64])),
        "torch_forward_us": _us_per_call(torch_forward),
        "lqr_us": _us_per_call(lambda i: lqr(states[i % 64], sp)),
        "numpy_batch128_us_per_vehicle": _us_per_call(
            lambda i: pol.forces(pol.action(pol.observation(e_batch))), 300
        )
        / 128,
        "actor_parameters": pol.n_parameters,
        "torch_threads": 1,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / "controller.json", json.dumps(results, indent=2) + "\n")
    r = results
    return "\n".join(
        [
            "## Controller (µs per control step, same run)",
            "",
            "| controller | µs / step | vs LQR |",
            "|---|---|---|",
            f"| PPO policy, NumPy (as flown) | {r['numpy_policy_us']:.1f} | "
            f"{r['numpy_policy_us'] / r['lqr_us']:.2f}× |",
            f"| PPO policy, NumPy forward only | {r['numpy_forward_us']:.1f} | "
            f"{r['numpy_forward_us'] / r['lqr_us']:.2f}× |",
            f"| PPO policy, torch forward only | {r['torch_forward_us']:.1f} | "
            f"{r['torch_forward_us'] / r['lqr_us']:.2f}× |",
            f"| LQR | {r['lqr_us']:.1f} | 1.00× |",
            f"| PPO NumPy, batch of 128, per vehicle | {r['numpy_batch128_us_per_vehicle']:.2f} |"
            " |",
            "",
            f"Actor: {r['actor_parameters']} parameters.",
        ]
    )
