"""The paper's controller criterion (§3) on seeded validation episodes.

An episode starts from the paper's initial distribution (``cfg.ppo.trajectory``) and flies for
``cfg.ppo.episode_s`` (10 s); it *succeeds* when the final norm of the 12-state error
(:func:`pipeline.controllers.error_state`) is ``<= cfg.ppo.success_norm`` (0.01). The criterion
is met when at least ``cfg.ppo.success_fraction`` (95%) of the episodes succeed.

:func:`validate_controller` flies any :class:`~pipeline.controllers.Controller` with
:func:`pipeline.dynamics.step` (the reference); :func:`final_norms_batch` flies a batched policy
with :func:`pipeline.envs.batched.step_batch`, fast enough for periodic checks during training.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from pipeline.config import Config
from pipeline.controllers import Controller, error_state
from pipeline.dynamics import State, make_vehicle, step
from pipeline.geometry import FloatArray
from pipeline.trajectories import random_initial_state, setpoint_W


@dataclass(frozen=True)
class ValidationResult:
    """Final error norms of the validation episodes and the criterion."""

    final_norms: FloatArray  # (n,) norm of the 12-state error after episode_s
    success_norm: float
    success_fraction_required: float

    @property
    def successes(self) -> int:
        return int(np.sum(self.final_norms <= self.success_norm))

    @property
    def success_fraction(self) -> float:
        return self.successes / len(self.final_norms)

    @property
    def met(self) -> bool:
        return self.success_fraction >= self.success_fraction_required

    @property
    def failures(self) -> list[int]:
        """Indices of the episodes that did not converge."""
        return [int(i) for i in np.flatnonzero(~(self.final_norms <= self.success_norm))]

    def summary(self) -> str:
        """One line: ``k/n episodes (p%) end with |e| <= tol; median, worst``."""
        n = len(self.final_norms)
        worst = (
            float(np.nanmax(self.final_norms)) if np.isfinite(self.final_norms).any() else np.nan
        )
        return (
            f"{self.successes}/{n} episodes ({100 * self.success_fraction:.1f}%) end with "
            f"|e| <= {self.success_norm:g}; median {np.median(self.final_norms):.2e}, "
            f"worst {worst:.2e}"
        )


def validation_initial_states(cfg: Config, n: int, seed: int | None = None) -> FloatArray:
    """Flat initial states (n, 13) of the seeded validation episodes (seed: ``cfg.ppo.eval_seed``).

    Episode ``i`` is the ``i``-th draw of ``default_rng(seed)``, so the first ``k`` episodes of a
    larger set are the same ``k`` episodes.
    """
    rng = np.random.default_rng(cfg.ppo.eval_seed if seed is None else seed)
    traj = cfg.trajectory(cfg.ppo.trajectory)
    sp = setpoint_W(cfg.sim.altitude_m)
    return np.stack([random_initial_state(traj, sp, rng).to_vector() for _ in range(n)])


def _result(cfg: Config, norms: FloatArray) -> ValidationResult:
    norms = np.where(np.isfinite(norms), norms, np.inf)
    return ValidationResult(norms, cfg.ppo.success_norm, cfg.ppo.success_fraction)


def validate_controller(
    cfg: Config, controller: Controller, x0: FloatArray, *, progress: bool = False
) -> ValidationResult:
    """Fly ``controller`` from each initial state ``x0`` (n, 13) with the reference ``step``."""
    vehicle = make_vehicle(cfg.vehicle)
    sp = setpoint_W(cfg.sim.altitude_m)
    n_steps = int(round(cfg.ppo.episode_s / cfg.sim.dt_s))
    c = cfg.vehicle
    norms = np.empty(len(x0))
    for i in tqdm(range(len(x0)), desc="validate", unit="episode", disable=not progress):
        state = State.from_vector(x0[i])
        for _ in range(n_steps):
            u = np.clip(controller(state, sp), c.motor_force_min_N, c.motor_force_max_N)
            state = step(vehicle, state, u, cfg.sim.dt_s, cfg.sim.dynamics_substeps)
        norms[i] = np.linalg.norm(error_state(state, sp))
    return _result(cfg, norms)


def final_norms_batch(
    cfg: Config, forces: Callable[[FloatArray], FloatArray], x0: FloatArray
) -> ValidationResult:
    """Fly a batched policy ``forces(e (n, 12)) -> u (n, 4) [N]`` from ``x0`` (n, 13) together."""
    from pipeline.envs.batched import error_state_batch, step_batch

    vehicle = make_vehicle(cfg.vehicle)
    sp = setpoint_W(cfg.sim.altitude_m)
    n_steps = int(round(cfg.ppo.episode_s / cfg.sim.dt_s))
    x = np.array(x0, dtype=np.float64)
    with np.errstate(all="ignore"):
        for _ in range(n_steps):
            x = step_batch(
                vehicle,
                x,
                forces(error_state_batch(x, sp)),
                cfg.sim.dt_s,
                cfg.sim.dynamics_substeps,
            )
        norms = np.linalg.norm(error_state_batch(x, sp), axis=1)
    return _result(cfg, norms)
