"""Named flights: initial state and set-point reference over time.

- ``hover`` (paper Table III): start at the set-point, hold it.
- ``random`` (paper Table IV): start uniformly in ± ``position_range_m``, ± ``velocity_range_m_s``,
  ± ``angle_range_rad`` (roll, pitch, yaw) and ± ``rate_range_rad_s`` about the set-point, then
  converge to it.
- ``survey``: a lemniscate of Gerono in the horizontal plane at the set-point altitude,
  ``x = A sin(ωt)``, ``y = (A/2) sin(2ωt)``, which sweeps the camera over the board (datasets).

:func:`search_offset_W` is the search a vision-feedback vehicle flies while it has not seen the
board (:func:`pipeline.flight.fly`): a spiral about the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import TrajectoryConfig
from pipeline.dynamics import State
from pipeline.geometry import FloatArray, euler321_to_quat


@dataclass(frozen=True)
class Flight:
    """Initial state and reference positions of a flight."""

    initial: State
    p_ref_W: FloatArray  # (N, 3) set-point at each step [m]


def setpoint_W(altitude_m: float) -> FloatArray:
    """Hover set-point above the board's centre [m]."""
    return np.array([0.0, 0.0, altitude_m])


def random_initial_state(
    traj: TrajectoryConfig, p_ref_W: FloatArray, rng: np.random.Generator
) -> State:
    """Initial state drawn uniformly about the set-point in the trajectory's ranges."""
    r = np.array(
        [traj.position_range_m] * 3
        + [traj.velocity_range_m_s] * 3
        + [traj.angle_range_rad] * 3
        + [traj.rate_range_rad_s] * 3
    )
    x = rng.uniform(-1.0, 1.0, 12) * r
    return State(p_ref_W + x[0:3], x[3:6], euler321_to_quat(x[6], x[7], x[8]), x[9:12])


def make_flight(
    traj: TrajectoryConfig, altitude_m: float, n_steps: int, dt_s: float, rng: np.random.Generator
) -> Flight:
    """Initial state and reference for ``n_steps`` samples of trajectory ``traj``."""
    sp = setpoint_W(altitude_m)
    t = np.arange(n_steps) * dt_s
    ref = np.tile(sp, (n_steps, 1))
    if traj.kind == "random":
        return Flight(random_initial_state(traj, sp, rng), ref)
    if traj.kind == "survey":
        w = 2.0 * np.pi / traj.survey_period_s
        a = traj.survey_amplitude_m
        ref[:, 0] += a * np.sin(w * t)
        ref[:, 1] += 0.5 * a * np.sin(2.0 * w * t)
    rest = State(ref[0].copy(), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    return Flight(rest, ref)


def search_offset_W(t_s: float, spacing_m: float, speed_m_s: float, radius_m: float,
                    climb_m: float = 0.0) -> FloatArray:  # fmt: skip
    """Offset (3,) [m] of the search reference ``t_s`` seconds into the search: an Archimedean
    spiral ``r = b θ`` (``b = spacing / 2π``: turns ``spacing_m`` apart, so a camera whose view
    is wider than that misses nothing) flown at about ``speed_m_s`` along it, from the centre out
    to ``radius_m``, then round that circle. Arc length ``s ≈ b θ² / 2`` (exact as θ grows; the
    first turn is faster), so ``θ = √(2 s / b)``.
    """
    if spacing_m <= 0.0 or t_s <= 0.0:
        return np.zeros(3)
    z = min(climb_m, speed_m_s * t_s)  # up to the search height first, at the same speed
    b = spacing_m / (2.0 * np.pi)
    s = speed_m_s * t_s
    s_out = 0.5 * radius_m**2 / b  # arc length to the rim
    if s <= s_out:
        theta = np.sqrt(2.0 * s / b)
        r = b * theta
    else:
        r = radius_m
        theta = radius_m / b + (s - s_out) / radius_m
    return np.array([r * np.cos(theta), r * np.sin(theta), z])
