"""The hover task of :mod:`pipeline.envs.quadrotor` for N vehicles at once: the vector
environment PPO trains on (a stable-baselines3 ``VecEnv``, integrated with the batched equations
of :mod:`pipeline.envs.batched`)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from pipeline.config import Config
from pipeline.envs.batched import error_state_batch, step_batch
from pipeline.envs.quadrotor import (
    TaskSpec,
    action_to_forces,
    observation,
    outside_box,
    reward,
    scaled_initial,
    task_spaces,
)
from pipeline.geometry import FloatArray
from pipeline.trajectories import random_initial_state


class QuadrotorVecEnv(VecEnv):
    """N vehicles of the hover task integrated together (:func:`~pipeline.envs.batched.step_batch`).

    Auto-resets finished episodes like SB3's vector environments: the returned observation is
    the new episode's first one, ``infos[i]["terminal_observation"]`` the last one, and
    ``infos[i]["TimeLimit.truncated"]`` marks a time-limit end (so PPO bootstraps its value).
    The initial-range fraction ``init_fraction`` can be changed between steps (curriculum).
    """

    render_mode = None

    def __init__(self, cfg: Config, n_envs: int, seed: int = 0, init_fraction: float = 1.0) -> None:
        self.task = TaskSpec.from_config(cfg)
        obs_space, act_space = task_spaces()
        super().__init__(n_envs, obs_space, act_space)
        self.init_fraction = init_fraction
        self._rng = np.random.default_rng(seed)
        self._x = np.zeros((n_envs, 13))
        self._t = np.zeros(n_envs, dtype=np.int64)
        self._actions = np.zeros((n_envs, 4))

    def _draw(self, n: int) -> FloatArray:
        s = self.task
        traj = scaled_initial(s.initial, self.init_fraction)
        return np.stack(
            [random_initial_state(traj, s.p_ref_W, self._rng).to_vector() for _ in range(n)]
        )

    def reset(self) -> np.ndarray:
        if self._seeds[0] is not None:
            self._rng = np.random.default_rng(self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        self._x = self._draw(self.num_envs)
        self._t[:] = 0
        return observation(self.task, error_state_batch(self._x, self.task.p_ref_W))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 4)

    def step_wait(self) -> VecEnvStepReturn:
        s = self.task
        a = self._actions
        self._x = step_batch(s.vehicle, self._x, action_to_forces(s.vehicle, a), s.dt_s, s.substeps)
        self._t += 1
        e = error_state_batch(self._x, s.p_ref_W)
        obs = observation(s, e)
        rew = reward(s, e, a).astype(np.float32)
        terminated = outside_box(s, e)
        truncated = (self._t >= s.max_steps) & ~terminated
        done = terminated | truncated
        norms = np.linalg.norm(e, axis=1)
        infos: list[dict[str, Any]] = [{"error_norm": float(n)} for n in norms]
        idx = np.flatnonzero(done)
        if idx.size:
            for i in idx:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
            self._x[idx] = self._draw(idx.size)
            self._t[idx] = 0
            obs[idx] = observation(s, error_state_batch(self._x[idx], s.p_ref_W))
        return obs, rew, done, infos

    def close(self) -> None:
        return None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        raise NotImplementedError("QuadrotorVecEnv has no per-environment objects")

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False] * len(self._indices(indices))
