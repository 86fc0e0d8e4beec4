"""The hover-task environment: gymnasium's checker, the batched dynamics, spaces and auto-reset."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from pipeline.config import load_config
from pipeline.controllers import error_state
from pipeline.dynamics import State, make_vehicle, step
from pipeline.envs.batched import error_state_batch, step_batch
from pipeline.envs.quadrotor import (
    QuadrotorEnv,
    TaskSpec,
    action_to_forces,
    observation,
)
from pipeline.trajectories import random_initial_state, setpoint_W


def test_check_env_passes(cfg):
    env = QuadrotorEnv(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test ...
        warnings.filterwarnings(
            "ignore", message=".*render modes.*"
        )  # ... but this one: no rendering
        check_env(env, skip_render_check=True)


def test_batched_step_matches_reference_dynamics(cfg):
    """step_batch is the same model as pipeline.dynamics.step: 1e-9 over a 3 s random flight."""
    vehicle = make_vehicle(cfg.vehicle)
    rng = np.random.default_rng(7)
    sp = setpoint_W(cfg.sim.altitude_m)
    x = np.stack(
        [random_initial_state(cfg.trajectory("random"), sp, rng).to_vector() for _ in range(6)]
    )
    worst = 0.0
    for _ in range(300):
        u = rng.uniform(-0.5, 6.5, (6, 4))  # also exercises the clipping to [0, 6] N
        xb = step_batch(vehicle, x, u, cfg.sim.dt_s, cfg.sim.dynamics_substeps)
        xr = np.stack(
            [
                step(
                    vehicle, State.from_vector(xi), ui, cfg.sim.dt_s, cfg.sim.dynamics_substeps
                ).to_vector()
                for xi, ui in zip(x, u)
            ]
        )
        worst = max(worst, float(np.abs(xb - xr).max()))
        x = xr
    assert worst <= 1e-9
    assert np.abs(x[:, 3:6]).max() > 1.0  # the flight really moved


def test_error_state_batch_matches_error_state(cfg):
    rng = np.random.default_rng(3)
    sp = setpoint_W(cfg.sim.altitude_m)
    states = [random_initial_state(cfg.trajectory("random"), sp, rng) for _ in range(5)]
    x = np.stack([s.to_vector() for s in states])
    expected = np.stack([error_state(s, sp) for s in states])
    np.testing.assert_allclose(error_state_batch(x, sp), expected, atol=1e-15)


def test_action_mapping_hover_max_min(cfg):
    v = make_vehicle(cfg.vehicle)
    u = action_to_forces(v, np.array([[0.0, 1.0, -1.0, 2.0]]))[0]
    assert u[0] == pytest.approx(cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2 / 4)
    assert u[1] == cfg.vehicle.motor_force_max_N
    assert u[2] == cfg.vehicle.motor_force_min_N
    assert u[3] == cfg.vehicle.motor_force_max_N  # out-of-range actions are clipped


def test_initial_observations_lie_in_unit_box(cfg):
    env = QuadrotorEnv(cfg)
    obs = np.stack([env.reset(seed=s)[0] for s in range(50)])
    assert obs.shape == (50, 12) and obs.dtype == np.float32
    assert np.abs(obs).max() <= 1.0 + 1e-6
    assert np.abs(obs).max() > 0.9  # scaled by the paper's ranges, not by something larger


def test_single_and_vector_env_agree(cfg):
    """Same initial state and actions: the gymnasium env and the batched env give the same data."""
    env = QuadrotorEnv(cfg)
    env.reset(seed=0)
    from pipeline.envs.vector import QuadrotorVecEnv  # (torch: imported where used)

    venv = QuadrotorVecEnv(cfg, 1, seed=0)
    venv.reset()
    assert env._state is not None
    venv._x[0] = env._state.to_vector()
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.uniform(-0.3, 0.3, 4).astype(np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, _, _ = venv.step(a[None, :])
        np.testing.assert_allclose(o1, o2[0], atol=1e-6)
        assert r1 == pytest.approx(float(r2[0]), abs=1e-6)


def test_vector_env_truncates_and_auto_resets(cfg):
    short = load_config(overrides={"ppo": {"episode_s": 0.05}})  # 5 steps
    from pipeline.envs.vector import QuadrotorVecEnv  # (torch: imported where used)

    venv = QuadrotorVecEnv(short, 3, seed=1)
    first = venv.reset()
    for _ in range(5):
        obs, rew, done, infos = venv.step(np.zeros((3, 4)))
    assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"].shape == (12,) for i in infos)
    assert not np.allclose(obs, first)  # new episodes started
    assert (venv._t == 0).all()


def test_leaving_the_box_terminates(cfg):
    task = TaskSpec.from_config(cfg)
    from pipeline.envs.vector import QuadrotorVecEnv  # (torch: imported where used)

    venv = QuadrotorVecEnv(cfg, 1, seed=0)
    venv.reset()
    venv._x[0] = State(task.p_ref_W + [0.0, 0.0, 5.99], np.array([0.0, 0.0, 5.0]),
                       np.array([1.0, 0, 0, 0]), np.zeros(3)).to_vector()  # fmt: skip
    _, _, done, infos = venv.step(np.ones((1, 4)))
    assert done[0] and not infos[0]["TimeLimit.truncated"]
    assert np.abs(observation(task, np.zeros(12))).max() == 0.0
