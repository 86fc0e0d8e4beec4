"""Classical controller: the paper's convergence criterion and hover holding."""

from dataclasses import replace

import numpy as np
import pytest

from pipeline.controllers import error_state, make_controller
from pipeline.dynamics import make_vehicle, step
from pipeline.trajectories import random_initial_state, setpoint_W


@pytest.mark.slow
def test_lqr_meets_paper_criterion_on_100_random_episodes(cfg):
    """100 random starts flown together (``step_batch``, the model of ``step``: tests/
    test_ppo_env.py), the LQR's batched forces checked against its own call first."""
    from pipeline.controllers.validation import final_norms_batch
    from pipeline.dynamics import State
    from pipeline.envs.batched import error_state_batch

    vehicle = make_vehicle(cfg.vehicle)
    ctl = make_controller(replace(cfg.controller, kind="classical"), vehicle, cfg.sim.dt_s)
    p_ref = setpoint_W(cfg.sim.altitude_m)
    rng = np.random.default_rng(2024)
    traj = cfg.trajectory("random")
    x0 = np.stack([random_initial_state(traj, p_ref, rng).to_vector() for _ in range(100)])
    one_by_one = np.stack([ctl(State.from_vector(x), p_ref) for x in x0])
    np.testing.assert_allclose(ctl.forces_batch(error_state_batch(x0, p_ref)), one_by_one,
                               rtol=0, atol=1e-12)  # fmt: skip
    assert cfg.ppo.episode_s == 10.0  # the paper's criterion, judged after 10 s
    ok = final_norms_batch(cfg, ctl.forces_batch, x0).successes
    assert ok >= 98, ok


def test_lqr_holds_hover(cfg):
    vehicle = make_vehicle(cfg.vehicle)
    ctl = make_controller(replace(cfg.controller, kind="classical"), vehicle, cfg.sim.dt_s)
    p_ref = setpoint_W(cfg.sim.altitude_m)
    rng = np.random.default_rng(0)
    s = random_initial_state(replace(cfg.trajectory("random"), position_range_m=0.05,
                                     velocity_range_m_s=0.05, angle_range_rad=0.02,
                                     rate_range_rad_s=0.02), p_ref, rng)  # fmt: skip
    worst = 0.0
    dt = cfg.sim.dt_s
    for k in range(3000):
        s = step(vehicle, s, ctl(s, p_ref), dt, 1)
        if k > 300:
            worst = max(worst, float(np.linalg.norm(s.p_W - p_ref)))
    assert worst < 0.01


def test_error_state_matches_geometry_conventions():
    from pipeline.dynamics import State
    from pipeline.geometry import euler321_to_quat, quat_to_euler321

    rng = np.random.default_rng(4)
    for _ in range(50):
        e = rng.uniform([-3, -1.5, -3], [3, 1.5, 3])
        s = State(rng.normal(size=3), rng.normal(size=3), euler321_to_quat(*e), rng.normal(size=3))
        x = error_state(s, np.array([0.0, 0.0, 3.0]))
        assert np.allclose(x[6:9], quat_to_euler321(s.q_WB), atol=1e-12)
        assert np.allclose(x[0:3], s.p_W - [0, 0, 3]) and np.allclose(x[9:12], s.omega_B)
