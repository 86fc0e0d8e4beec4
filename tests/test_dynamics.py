"""Dynamics (paper eqs. 1-6): equilibria, free fall, conservation laws, signs."""

import dataclasses

import numpy as np
import pytest

from pipeline.dynamics import State, derivatives, make_vehicle, specific_force_B, step
from pipeline.geometry import euler321_to_quat, quat_to_rotmat


@pytest.fixture
def vehicle(cfg):
    return make_vehicle(cfg.vehicle)


def ideal(cfg, **changes):
    """Vehicle without drag and gyroscopic terms (plus any other changes)."""
    base = {"translational_drag": False, "rotational_drag": False, "gyroscopic": False}
    return make_vehicle(dataclasses.replace(cfg.vehicle, **{**base, **changes}))


def rest(p=(0.0, 0.0, 3.0)):
    return State(np.array(p), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


def test_hover_needs_total_thrust_mg(cfg, vehicle):
    u = np.full(4, vehicle.hover_force_N)
    assert np.isclose(u.sum(), cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2)
    assert np.allclose(derivatives(vehicle, rest().to_vector(), u), 0.0, atol=1e-12)
    s = rest()
    for _ in range(500):
        s = step(vehicle, s, u, 0.01)
    assert np.allclose(s.p_W, rest().p_W, atol=1e-12) and np.allclose(s.v_W, 0, atol=1e-12)
    # Less thrust: it sinks; an ideal accelerometer at hover reads +g along z_B.
    assert derivatives(vehicle, rest().to_vector(), 0.9 * u)[5] < 0
    assert np.allclose(specific_force_B(vehicle, rest(), u), [0, 0, cfg.vehicle.gravity_m_s2])


def test_free_fall_accelerates_at_g(cfg):
    v = ideal(cfg)
    s = rest()
    for _ in range(100):
        s = step(v, s, np.zeros(4), 0.01)
    g = cfg.vehicle.gravity_m_s2
    assert np.allclose(s.v_W, [0, 0, -g * 1.0], atol=1e-9)
    assert np.allclose(s.p_W, [0, 0, 3.0 - 0.5 * g], atol=1e-9)
    # With drag the initial acceleration is still -g (v = 0) and the fall is slower.
    d = make_vehicle(cfg.vehicle)
    assert np.isclose(derivatives(d, rest().to_vector(), np.zeros(4))[5], -g)
    s2 = rest()
    for _ in range(100):
        s2 = step(d, s2, np.zeros(4), 0.01)
    assert -g < s2.v_W[2] < 0


def test_free_tumble_conserves_angular_momentum_and_energy(cfg):
    # Full inertia with products of inertia, no drag, no gyroscopic term, no input.
    v = ideal(cfg, inertia_offdiag_kg_m2=(1.0e-3, -0.5e-3, 0.8e-3))
    s = State(
        np.zeros(3), np.zeros(3), euler321_to_quat(0.3, -0.2, 0.5), np.array([3.0, -1.0, 2.0])
    )

    def invariants(st):
        L_W = quat_to_rotmat(st.q_WB) @ v.J @ st.omega_B
        return L_W, 0.5 * st.omega_B @ v.J @ st.omega_B

    L0, E0 = invariants(s)
    for _ in range(1000):  # 10 s
        s = step(v, s, np.zeros(4), 0.01, substeps=4)
        assert abs(np.linalg.norm(s.q_WB) - 1.0) < 1e-12
    L1, E1 = invariants(s)
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-6
    assert abs(E1 - E0) / E0 < 1e-6


def test_gyroscopic_term_conserves_body_plus_rotor_momentum(cfg):
    # Unequal rotor speeds (u1=u3 != u2=u4) and a negligible yaw reaction: the only torque left
    # is the gyroscopic one, so the total angular momentum R (J w + H_R) must stay constant.
    v = ideal(cfg, gyroscopic=True, torque_coeff_N_m_s2=1e-14)
    u = np.array([1.0, 4.0, 1.0, 4.0])
    s = State(np.zeros(3), np.zeros(3), euler321_to_quat(0.1, 0.2, 0.3), np.array([2.0, -1.0, 0.5]))
    w = np.sqrt(u / cfg.vehicle.thrust_coeff_N_s2)
    H_R = np.array([0.0, 0.0, cfg.vehicle.rotor_inertia_kg_m2 * (w[0] - w[1] + w[2] - w[3])])

    def total(st):
        return quat_to_rotmat(st.q_WB) @ (v.J @ st.omega_B + H_R)

    L0 = total(s)
    for _ in range(300):
        s = step(v, s, u, 0.01, substeps=4)
    assert np.linalg.norm(total(s) - L0) / np.linalg.norm(L0) < 1e-6
    # And the term is not negligible: without it the same flight ends elsewhere.
    s_no = State(
        np.zeros(3), np.zeros(3), euler321_to_quat(0.1, 0.2, 0.3), np.array([2.0, -1.0, 0.5])
    )
    v_no = ideal(cfg, torque_coeff_N_m_s2=1e-14)
    for _ in range(300):
        s_no = step(v_no, s_no, u, 0.01, substeps=4)
    assert np.linalg.norm(s_no.omega_B - s.omega_B) > 1e-3


def test_mixer_signs(cfg, vehicle):
    x = rest().to_vector()
    h = vehicle.hover_force_N
    dw = lambda u: derivatives(vehicle, x, np.array(u))[10:13]  # noqa: E731
    assert dw([h, h + 0.1, h, h - 0.1])[0] > 0  # motor 2 (+y) up: roll right-wing-down... +x rate
    assert dw([h - 0.1, h, h + 0.1, h])[1] > 0  # motor 3 (-x) up: nose down is +y rate
    assert dw([h - 0.1, h + 0.1, h - 0.1, h + 0.1])[2] > 0  # paper's yaw row
    D = cfg.vehicle.arm_length_m
    k = cfg.vehicle.torque_coeff_N_m_s2 / cfg.vehicle.thrust_coeff_N_s2
    assert np.allclose(
        vehicle.mixer @ [1, 2, 3, 4], [10, D * (2 - 4), D * (3 - 1), k * (-1 + 2 - 3 + 4)]
    )


def test_motor_forces_are_clipped(cfg, vehicle):
    big = step(vehicle, rest(), np.full(4, 100.0), 0.01)
    capped = step(vehicle, rest(), np.full(4, cfg.vehicle.motor_force_max_N), 0.01)
    assert np.allclose(big.v_W, capped.v_W)


def test_step_is_pure(vehicle):
    s = rest()
    before = s.to_vector().copy()
    step(vehicle, s, np.array([3.0, 2.0, 1.0, 2.5]), 0.01)
    assert np.array_equal(s.to_vector(), before)
