"""Quadrotor hover task for reinforcement learning, over :mod:`pipeline.dynamics`.

Task (paper §3): from an initial state drawn uniformly in the paper's ranges about the set-point
(``cfg.ppo.trajectory``, by default ±2.5 m, ±2.5 m/s, ±0.5 rad, ±0.5 rad/s), drive the 12
states of :func:`pipeline.controllers.error_state` to zero with the four motor forces.

- **Observation** (12,) float32: the error state ``[p - p_ref, v, roll, pitch, yaw, omega_B]``
  divided by the initial ranges (so the initial observation lies in [-1, 1]) and clipped to
  ``[-OBS_CLIP, OBS_CLIP]``.
- **Action** (4,) in [-1, 1]: motor forces about hover, ``u_i = u_hover + a_i (u_max - u_hover)``,
  clipped to ``[u_min, u_max]``: ``a = 0`` is hover (m g / 4 = 2.526 N), ``a = 1`` the maximum
  (6 N), ``a <= -u_hover / (u_max - u_hover)`` (-0.727) the minimum (0 N).
- **Reward** per step: ``mean_s exp(-|e| / s)`` over ``cfg.ppo.reward_scales`` (in (0, 1]; the
  small scales reward precision, the large one guides from far away) minus
  ``action_penalty * mean(a²)``. It is positive, so ending an episode early only loses reward.
- **Termination** when any state leaves the safety box (position, velocity, roll/pitch, rates,
  ``cfg.ppo.box_*``); **truncation** after ``cfg.ppo.episode_s`` (10 s).

:class:`QuadrotorEnv` is the gymnasium environment of one vehicle, integrated with
:func:`pipeline.dynamics.step` itself. :class:`pipeline.envs.vector.QuadrotorVecEnv` runs N of
them at once for training with the batched equations of :mod:`pipeline.envs.batched` (in its
own module: its stable-baselines3 base class brings torch, 3 s of imports); both share the
observation, action, reward and termination functions below.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from pipeline.config import Config, PpoConfig, TrajectoryConfig
from pipeline.dynamics import State, Vehicle, make_vehicle, step
from pipeline.envs.batched import error_state_batch
from pipeline.geometry import FloatArray
from pipeline.trajectories import random_initial_state, setpoint_W

#: Observations are clipped to ± this many initial ranges.
OBS_CLIP = 10.0


@dataclass(frozen=True)
class TaskSpec:
    """Everything the hover task needs, resolved from a :class:`Config`."""

    vehicle: Vehicle
    dt_s: float
    substeps: int
    p_ref_W: FloatArray  # (3,) set-point [m]
    initial: TrajectoryConfig  # initial distribution (the paper's ranges)
    ppo: PpoConfig
    obs_scale: FloatArray  # (12,) initial ranges dividing the error state
    max_steps: int  # truncation length [steps]

    @staticmethod
    def from_config(cfg: Config) -> TaskSpec:
        """Resolve the task of ``cfg`` (``cfg.ppo`` and the trajectory it names)."""
        traj = cfg.trajectory(cfg.ppo.trajectory)
        scale = np.array(
            [traj.position_range_m] * 3
            + [traj.velocity_range_m_s] * 3
            + [traj.angle_range_rad] * 3
            + [traj.rate_range_rad_s] * 3
        )
        return TaskSpec(
            vehicle=make_vehicle(cfg.vehicle),
            dt_s=cfg.sim.dt_s,
            substeps=cfg.sim.dynamics_substeps,
            p_ref_W=setpoint_W(cfg.sim.altitude_m),
            initial=traj,
            ppo=cfg.ppo,
            obs_scale=np.where(scale > 0, scale, 1.0),
            max_steps=int(round(cfg.ppo.episode_s / cfg.sim.dt_s)),
        )


def observation(spec: TaskSpec, e: FloatArray) -> FloatArray:
    """Scaled, clipped float32 observation of error states ``e`` (..., 12)."""
    return np.clip(e / spec.obs_scale, -OBS_CLIP, OBS_CLIP).astype(np.float32)


def action_to_forces(vehicle: Vehicle, a: FloatArray) -> FloatArray:
    """Motor forces [N] of normalised actions ``a`` (..., 4): hover + a (max - hover), clipped."""
    c = vehicle.config
    hover = vehicle.hover_force_N
    u = hover + np.clip(a, -1.0, 1.0) * (c.motor_force_max_N - hover)
    return np.clip(u, c.motor_force_min_N, c.motor_force_max_N)


def reward(spec: TaskSpec, e: FloatArray, a: FloatArray) -> FloatArray:
    """Per-step reward of error states ``e`` (N, 12) reached after actions ``a`` (N, 4)."""
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    scales = np.asarray(spec.ppo.reward_scales)
    r = np.mean(np.exp(-n / scales), axis=-1)
    return r - spec.ppo.action_penalty * np.mean(np.clip(a, -1.0, 1.0) ** 2, axis=-1)


def outside_box(spec: TaskSpec, e: FloatArray) -> NDArray[np.bool_]:
    """Boolean (N,): some state of ``e`` (N, 12) is outside the safety box."""
    p = spec.ppo
    return (
        (np.abs(e[:, 0:3]).max(axis=1) > p.box_position_m)
        | (np.abs(e[:, 3:6]).max(axis=1) > p.box_velocity_m_s)
        | (np.abs(e[:, 6:8]).max(axis=1) > p.box_angle_rad)
        | (np.abs(e[:, 9:12]).max(axis=1) > p.box_rate_rad_s)
        | ~np.isfinite(e).all(axis=1)
    )


def scaled_initial(traj: TrajectoryConfig, fraction: float) -> TrajectoryConfig:
    """``traj`` with its initial ranges multiplied by ``fraction`` (curriculum)."""
    return dataclasses.replace(
        traj,
        position_range_m=traj.position_range_m * fraction,
        velocity_range_m_s=traj.velocity_range_m_s * fraction,
        angle_range_rad=traj.angle_range_rad * fraction,
        rate_range_rad_s=traj.rate_range_rad_s * fraction,
    )


def task_spaces() -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(12,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    return obs, act


class QuadrotorEnv(gym.Env[np.ndarray, np.ndarray]):
    """One vehicle, integrated with :func:`pipeline.dynamics.step` (see the module docstring).

    Parameters
    ----------
    cfg : Config
        Resolved configuration (vehicle, rate, set-point, ``ppo`` task settings).
    init_fraction : float
        Fraction of the initial ranges to draw from (1 = the paper's distribution).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, cfg: Config, init_fraction: float = 1.0) -> None:
        super().__init__()
        self.spec_task = TaskSpec.from_config(cfg)
        self.observation_space, self.action_space = task_spaces()
        self.init_fraction = init_fraction
        self._state: State | None = None
        self._t = 0

    def _error(self) -> FloatArray:
        assert self._state is not None
        return error_state_batch(self._state.to_vector()[None, :], self.spec_task.p_ref_W)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        s = self.spec_task
        traj = scaled_initial(s.initial, self.init_fraction)
        self._state = random_initial_state(traj, s.p_ref_W, self.np_random)
        self._t = 0
        return observation(s, self._error()[0]), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        assert self._state is not None, "call reset() first"
        s = self.spec_task
        a = np.asarray(action, dtype=np.float64).reshape(1, 4)
        u = action_to_forces(s.vehicle, a)[0]
        self._state = step(s.vehicle, self._state, u, s.dt_s, s.substeps)
        self._t += 1
        e = self._error()
        terminated = bool(outside_box(s, e)[0])
        truncated = self._t >= s.max_steps
        r = float(reward(s, e, a)[0])
        return (
            observation(s, e[0]),
            r,
            terminated,
            truncated,
            {"error_norm": float(np.linalg.norm(e))},
        )
