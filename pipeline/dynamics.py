"""Quadrotor rigid-body dynamics (paper eqs. 1-6, Table I), pure functions.

State: ``p_W`` [m], ``v_W`` [m/s], ``q_WB`` (wxyz), ``omega_B`` [rad/s]. Input: the four motor
forces ``u`` [N] of a "+" layout with motors 1..4 on +x_B, +y_B, -x_B, -y_B at distance D.

Corrections to the printed model (SUMMARY §1):

- The mixer (eq. 1) carries the arm length D and the torque/thrust ratio K_m/K_f:
  ``m_x = D (u2 - u4)``, ``m_y = D (u3 - u1)``, ``m_z = (K_m/K_f)(-u1 + u2 - u3 + u4)``. The
  printed ``m_x ∝ -u1 + u3, m_y ∝ u2 - u4`` is the same mixer with the motors numbered from the
  y axis; the yaw row is the paper's. It means rotors 1 and 3 spin counter-clockwise seen from
  above (their drag pushes the body clockwise) and rotors 2 and 4 clockwise.
- Rotational drag keeps the air density ρ that the printed formula drops:
  ``-(1/3) ρ D⁴ l C_d [|ω_x|ω_x, |ω_y|ω_y, 2|ω_z|ω_z]``.
- Gyroscopic torque: the physical ``-ω × H_R`` with the rotors' angular momentum
  ``H_R = I_R (w1 - w2 + w3 - w4) e_z = -I_R w_r e_z`` (spin directions as above,
  ``w_r = -w1 + w2 - w3 + w4``), i.e. ``I_R w_r [ω_y, -ω_x, 0]``. The printed
  ``[-ω_x I_R w_r, ω_y I_R w_r, 0]`` is not a cross product at all (a typo).
- Quaternion kinematics ``q̇ = ½ Ω(ω) q`` (the printed eq. 6 drops the ½); the quaternion is
  renormalised after every step.

Integration: classical RK4 with the motor forces held over the step (zero-order hold).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.config import VehicleConfig
from pipeline.geometry import FloatArray, quat_to_rotmat


@dataclass(frozen=True)
class State:
    """Rigid-body state of the quadrotor."""

    p_W: FloatArray  # (3,) position of the centre of gravity in W [m]
    v_W: FloatArray  # (3,) velocity in W [m s^-1]
    q_WB: FloatArray  # (4,) attitude, wxyz, body → world
    omega_B: FloatArray  # (3,) angular rate in B [rad s^-1]

    def to_vector(self) -> FloatArray:
        """Flat (13,) vector ``[p_W, v_W, q_WB, omega_B]``."""
        return np.concatenate([self.p_W, self.v_W, self.q_WB, self.omega_B])

    @staticmethod
    def from_vector(x: FloatArray) -> State:
        x = np.asarray(x, dtype=np.float64)
        return State(x[0:3].copy(), x[3:6].copy(), x[6:10].copy(), x[10:13].copy())


@dataclass(frozen=True)
class Vehicle:
    """Derived constants of a vehicle (built once from :class:`VehicleConfig`)."""

    config: VehicleConfig
    J: FloatArray  # (3, 3) inertia in B [kg m^2]
    J_inv: FloatArray
    mixer: FloatArray  # (4, 4): [f, m_x, m_y, m_z] = mixer @ u
    mixer_inv: FloatArray
    trans_drag: FloatArray  # (3,) ρ C_d l D · [1, 1, 2] [kg m^-1]
    rot_drag: FloatArray  # (3,) (1/3) ρ D⁴ l C_d · [1, 1, 2] [kg m^2]

    @functools.cached_property
    def J_list(self) -> list[list[float]]:
        """``J`` as nested floats, for :func:`rates`."""
        return self.J.tolist()  # type: ignore[no-any-return]

    @functools.cached_property
    def J_inv_list(self) -> list[list[float]]:
        return self.J_inv.tolist()  # type: ignore[no-any-return]

    @functools.cached_property
    def trans_drag_list(self) -> list[float]:
        return self.trans_drag.tolist()  # type: ignore[no-any-return]

    @functools.cached_property
    def rot_drag_list(self) -> list[float]:
        return self.rot_drag.tolist()  # type: ignore[no-any-return]

    @property
    def hover_force_N(self) -> float:
        """Force per motor that balances gravity, m g / 4 [N]."""
        return self.config.mass_kg * self.config.gravity_m_s2 / 4.0


#: rotors 1-4 in the body frame, in units of the arm length D ('+' layout: the mixer's roll and
#: pitch rows put rotor 1 on +x_B, 2 on +y_B, 3 on -x_B, 4 on -y_B)
ROTOR_AXES_B = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))
#: each rotor's spin about +z_B (+1: counter-clockwise seen from above): the mixer's yaw row
#: gives rotors 1 and 3 the drag torque -K_m w^2 on the body, opposite to their spin
ROTOR_SPIN = (1.0, -1.0, 1.0, -1.0)


def rotor_speeds_rad_s(cfg: VehicleConfig, u_N: FloatArray) -> FloatArray:
    """Rotor speeds ``w_i = sqrt(u_i / K_f)`` [rad/s] of motor forces ``u_N`` [N] (the paper's
    mixer, ``u_i = K_f w_i^2``; a negative force counts as none)."""
    return np.sqrt(np.clip(np.asarray(u_N, float), 0.0, None) / cfg.thrust_coeff_N_s2)


def make_vehicle(cfg: VehicleConfig) -> Vehicle:
    """Precompute inertia, mixer and drag constants of ``cfg``."""
    J = cfg.inertia_kg_m2  # positive definite: VehicleConfig.validate
    D = cfg.arm_length_m
    k = cfg.torque_coeff_N_m_s2 / cfg.thrust_coeff_N_s2
    mixer = np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [0.0, D, 0.0, -D],
            [-D, 0.0, D, 0.0],
            [-k, k, -k, k],
        ]
    )
    rho_cd = cfg.air_density_kg_m3 * cfg.drag_coeff
    axes = np.array([1.0, 1.0, 2.0])
    trans = rho_cd * cfg.arm_thickness_m * D * axes if cfg.translational_drag else np.zeros(3)
    rot = rho_cd * D**4 * cfg.arm_thickness_m / 3.0 * axes if cfg.rotational_drag else np.zeros(3)
    return Vehicle(cfg, J, np.linalg.inv(J), mixer, np.linalg.inv(mixer), trans, rot)


def clip_forces(vehicle: Vehicle, u: FloatArray) -> FloatArray:
    """Motor forces limited to ``[motor_force_min_N, motor_force_max_N]``."""
    return np.clip(u, vehicle.config.motor_force_min_N, vehicle.config.motor_force_max_N)


def rotor_speeds(vehicle: Vehicle, u: FloatArray) -> FloatArray:
    """Rotor speeds ``w_i = sqrt(u_i / K_f)`` [rad s^-1] of motor forces ``u`` [N]."""
    return np.sqrt(np.maximum(u, 0.0) / vehicle.config.thrust_coeff_N_s2)


def rates(
    vehicle: Vehicle, v_W: Sequence[Any], q_WB: Sequence[Any], omega_B: Sequence[Any],
    wrench: Sequence[Any], w_r: Any, wind_W: Sequence[float] | None = None,
) -> tuple[Any, ...]:  # fmt: skip
    """The 13 state rates of paper eqs. 1-6 (with the corrections of the module docstring).

    Written with ``+ - * /`` and ``abs`` only, so the same code serves one vehicle (Python
    floats: the simulator's hot path) and a batch (NumPy arrays of N vehicles: PPO training).

    Parameters
    ----------
    v_W, q_WB, omega_B : 3, 4 and 3 scalars or (N,) arrays
        Velocity [m s^-1], attitude (wxyz, unit), body rate [rad s^-1].
    wrench : 4 scalars or (N,) arrays
        ``[thrust, m_x, m_y, m_z]`` = mixer @ u (eq. 1) [N, N m].
    w_r : scalar or (N,) array
        ``-w1 + w2 - w3 + w4`` [rad s^-1] (ignored without the gyroscopic term).
    wind_W : 3 floats, optional
        Air velocity in W [m s^-1]: the translational drag acts on ``v_W - wind_W``
        (:mod:`pipeline.wind`); None is still air.

    Returns
    -------
    tuple of 13
        ``(ṗ_W, v̇_W, q̇_WB, ω̇_B)`` component by component.
    """
    cfg = vehicle.config
    vx, vy, vz = v_W
    q0, q1, q2, q3 = q_WB
    wx, wy, wz = omega_B
    f, mx, my, mz = wrench
    # R_WB of the unit quaternion (renormalised by the integrator).
    r00 = 1 - 2 * (q2 * q2 + q3 * q3)
    r01 = 2 * (q1 * q2 - q0 * q3)
    r02 = 2 * (q1 * q3 + q0 * q2)
    r10 = 2 * (q1 * q2 + q0 * q3)
    r11 = 1 - 2 * (q1 * q1 + q3 * q3)
    r12 = 2 * (q2 * q3 - q0 * q1)
    r20 = 2 * (q1 * q3 - q0 * q2)
    r21 = 2 * (q2 * q3 + q0 * q1)
    r22 = 1 - 2 * (q1 * q1 + q2 * q2)
    # Body-frame translational drag (eq. 2) on the airspeed, then rotate to W and add gravity.
    if wind_W is not None:
        vx, vy, vz = vx - wind_W[0], vy - wind_W[1], vz - wind_W[2]
    bx = r00 * vx + r10 * vy + r20 * vz
    by = r01 * vx + r11 * vy + r21 * vz
    bz = r02 * vx + r12 * vy + r22 * vz
    cx, cy, cz = vehicle.trans_drag_list
    fx = -cx * abs(bx) * bx
    fy = -cy * abs(by) * by
    fz = f - cz * abs(bz) * bz
    m = cfg.mass_kg
    ax = (r00 * fx + r01 * fy + r02 * fz) / m
    ay = (r10 * fx + r11 * fy + r12 * fz) / m
    az = (r20 * fx + r21 * fy + r22 * fz) / m - cfg.gravity_m_s2
    # Torques: mixer, rotational drag (eq. 4), gyroscopic -ω × H_R with H_R = (0, 0, h).
    dx, dy, dz = vehicle.rot_drag_list
    tx = mx - dx * abs(wx) * wx
    ty = my - dy * abs(wy) * wy
    tz = mz - dz * abs(wz) * wz
    if cfg.gyroscopic:
        h = -cfg.rotor_inertia_kg_m2 * w_r
        tx = tx - wy * h
        ty = ty + wx * h
    # Euler's equation (eq. 5): ω̇ = J⁻¹ (τ - ω × J ω).
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = vehicle.J_list
    jx = j00 * wx + j01 * wy + j02 * wz
    jy = j10 * wx + j11 * wy + j12 * wz
    jz = j20 * wx + j21 * wy + j22 * wz
    gx = tx - (wy * jz - wz * jy)
    gy = ty - (wz * jx - wx * jz)
    gz = tz - (wx * jy - wy * jx)
    (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = vehicle.J_inv_list
    # Quaternion kinematics (eq. 6 with the ½): q̇ = ½ Ω(ω) q.
    return (
        v_W[0],
        v_W[1],
        v_W[2],
        ax,
        ay,
        az,
        0.5 * (-wx * q1 - wy * q2 - wz * q3),
        0.5 * (wx * q0 + wz * q2 - wy * q3),
        0.5 * (wy * q0 - wz * q1 + wx * q3),
        0.5 * (wz * q0 + wy * q1 - wx * q2),
        k00 * gx + k01 * gy + k02 * gz,
        k10 * gx + k11 * gy + k12 * gz,
        k20 * gx + k21 * gy + k22 * gz,
    )


def derivatives(
    vehicle: Vehicle, x: FloatArray, u: FloatArray, wind_W: FloatArray | None = None
) -> FloatArray:
    """Time derivative of the flat state (13,) under motor forces ``u`` (4,) [N] (:func:`rates`).

    ``wind_W`` (3,): air velocity in W [m s^-1] (None: still air).
    """
    s = x.tolist()
    w_r = 0.0
    if vehicle.config.gyroscopic:
        w1, w2, w3, w4 = rotor_speeds(vehicle, u).tolist()
        w_r = -w1 + w2 - w3 + w4
    wrench = (vehicle.mixer @ u).tolist()
    wind = None if wind_W is None else wind_W.tolist()
    return np.array(rates(vehicle, s[3:6], s[6:10], s[10:13], wrench, w_r, wind))


def specific_force_B(
    vehicle: Vehicle, state: State, u: FloatArray, wind_W: FloatArray | None = None
) -> FloatArray:
    """What an ideal accelerometer at the CG reads: ``R_BW (a_W + g e_z)`` [m s^-2]."""
    x = state.to_vector()
    a_W = derivatives(vehicle, x, u, wind_W)[3:6]
    g = np.array([0.0, 0.0, vehicle.config.gravity_m_s2])
    return quat_to_rotmat(state.q_WB).T @ (a_W + g)


def step(
    vehicle: Vehicle, state: State, u: FloatArray, dt_s: float, substeps: int = 1,
    wind_W: FloatArray | None = None,
) -> State:  # fmt: skip
    """Advance ``state`` by ``dt_s`` under motor forces ``u`` (clipped to the motor range).

    Classical RK4, ``substeps`` equal substeps, zero-order hold on ``u`` and on the wind
    ``wind_W`` (3,) [m s^-1] (None: still air); the quaternion is renormalised after every
    substep. Pure: the input state is not modified.
    """
    u = clip_forces(vehicle, np.asarray(u, dtype=np.float64))
    f = derivatives if wind_W is None else functools.partial(derivatives, wind_W=wind_W)
    x = rk4(f, vehicle, state.to_vector(), u, dt_s, substeps)
    return State.from_vector(x)


def rk4(
    f: Callable[[Vehicle, FloatArray, FloatArray], FloatArray],
    vehicle: Vehicle, x: FloatArray, u: FloatArray, dt_s: float, substeps: int,
) -> FloatArray:  # fmt: skip
    """Classical RK4 of ``ẋ = f(vehicle, x, u)`` over ``dt_s`` in equal substeps, ``u`` held.

    ``x`` is one flat state (13,) or a batch (N, 13); the quaternion(s) ``x[..., 6:10]`` are
    renormalised after every substep.
    """
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = f(vehicle, x, u)
        k2 = f(vehicle, x + 0.5 * h * k1, u)
        k3 = f(vehicle, x + 0.5 * h * k2, u)
        k4 = f(vehicle, x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[..., 6:10] /= np.sqrt(np.sum(x[..., 6:10] ** 2, axis=-1, keepdims=True))
    return x
