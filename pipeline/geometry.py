"""Rotations, quaternions and frame conventions (the only place they are defined).

Conventions (see README "Conventions"):

- Quaternions are Hamilton, scalar first: ``q = (w, x, y, z)``. ``q_AB`` rotates vectors from
  frame B to frame A: ``v_A = R(q_AB) @ v_B``. Products compose like matrices:
  ``q_AC = quat_mul(q_AB, q_BC)``.
- Euler angles are the aerospace 3-2-1 (yaw ψ about z, then pitch θ about the new y, then roll φ
  about the new x): ``R_WB = Rz(ψ) Ry(θ) Rx(φ)``; returned as ``(roll, pitch, yaw)`` in rad.
- ``T_A_B`` is a 4x4 homogeneous transform mapping B coordinates to A: ``p_A = T_A_B @ p_B``.
- The OpenCV camera frame C has x right, y down, z along the optical axis. Blender's camera
  object frame (called ``Cb`` here) looks down its -z with y up. They differ by a rotation of π
  about x; :func:`R_Cb_C` is the one function that converts them.

All functions accept a single quaternion ``(4,)`` or a stack ``(N, 4)`` unless stated otherwise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def quat_normalize(q_wxyz: ArrayLike) -> FloatArray:
    """Return the unit quaternion(s) along ``q_wxyz`` (shape (4,) or (N, 4))."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_conj(q_wxyz: ArrayLike) -> FloatArray:
    """Conjugate (the inverse for unit quaternions)."""
    q = np.array(q_wxyz, dtype=np.float64)
    q[..., 1:] *= -1.0
    return q


def quat_mul(p_wxyz: ArrayLike, q_wxyz: ArrayLike) -> FloatArray:
    """Hamilton product ``p ⊗ q`` (broadcasts over leading axes)."""
    p = np.asarray(p_wxyz, dtype=np.float64)
    q = np.asarray(q_wxyz, dtype=np.float64)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_to_rotmat(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation matrix ``R`` (3x3 or Nx3x3) of unit quaternion(s) ``q_wxyz``."""
    q = quat_normalize(q_wxyz)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return R.reshape(q.shape[:-1] + (3, 3))


def rotmat_to_quat(R: ArrayLike) -> FloatArray:
    """Unit quaternion (w ≥ 0) of rotation matrix/matrices ``R`` (Shepperd's method)."""
    M = np.asarray(R, dtype=np.float64)
    single = M.ndim == 2
    M = M.reshape(-1, 3, 3)
    q = np.empty((M.shape[0], 4))
    tr = np.trace(M, axis1=1, axis2=2)
    diag = np.stack([tr, M[:, 0, 0], M[:, 1, 1], M[:, 2, 2]], axis=1)
    choice = np.argmax(diag, axis=1)
    for i, (m, c) in enumerate(zip(M, choice)):
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = [
                0.25 * s,
                (m[2, 1] - m[1, 2]) / s,
                (m[0, 2] - m[2, 0]) / s,
                (m[1, 0] - m[0, 1]) / s,
            ]
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q[i] = [
                (m[2, 1] - m[1, 2]) / s,
                0.25 * s,
                (m[0, 1] + m[1, 0]) / s,
                (m[0, 2] + m[2, 0]) / s,
            ]
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q[i] = [
                (m[0, 2] - m[2, 0]) / s,
                (m[0, 1] + m[1, 0]) / s,
                0.25 * s,
                (m[1, 2] + m[2, 1]) / s,
            ]
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q[i] = [
                (m[1, 0] - m[0, 1]) / s,
                (m[0, 2] + m[2, 0]) / s,
                (m[1, 2] + m[2, 1]) / s,
                0.25 * s,
            ]
    q = quat_normalize(q)
    q[q[:, 0] < 0] *= -1.0
    return q[0] if single else q


def quat_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """Quaternion of rotation vector(s) ``axis * angle`` [rad] (the exponential map)."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x/2)/x with its Taylor series near zero.
    small = angle < 1e-8
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half), k * r], axis=-1)


def interpolate_pose(
    t_ns: np.ndarray, p_W: FloatArray, v_W: FloatArray, q_WB: FloatArray, t_query_ns: int
) -> tuple[FloatArray, FloatArray]:
    """Pose ``(p_W [m], q_WB wxyz)`` at ``t_query_ns`` between the samples of a trajectory.

    Position: cubic Hermite between the neighbouring samples with their velocities ``v_W``
    [m/s] (exact for constant acceleration); attitude: the shortest rotation from one sample to
    the next, a fraction of the way (slerp). At a sample time it returns that sample; outside the
    samples, the first or last one.
    """
    t = np.asarray(t_ns)
    i = int(np.searchsorted(t, t_query_ns, side="right")) - 1
    if i < 0:
        return p_W[0].copy(), q_WB[0].copy()
    if i >= len(t) - 1 or t[i] == t_query_ns:
        return p_W[i].copy(), q_WB[i].copy()
    h = float(t[i + 1] - t[i]) * 1e-9
    s = float(t_query_ns - t[i]) * 1e-9 / h
    h00, h10, h01, h11 = (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )
    p = h00 * p_W[i] + h10 * h * v_W[i] + h01 * p_W[i + 1] + h11 * h * v_W[i + 1]
    dq = quat_to_rotvec(quat_mul(quat_conj(q_WB[i]), q_WB[i + 1]))
    return p, quat_normalize(quat_mul(q_WB[i], quat_from_rotvec(s * dq)))


def quat_to_rotvec(q_wxyz: ArrayLike) -> FloatArray:
    """Rotation vector(s) [rad] of unit quaternion(s), angle in [0, π] (the logarithm map)."""
    q = quat_normalize(q_wxyz)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-8
    k = np.where(small, 2.0 / np.where(small, q[..., :1], 1.0), angle / np.where(small, 1.0, s))
    return k * q[..., 1:]


def euler321_to_quat(roll_rad: ArrayLike, pitch_rad: ArrayLike, yaw_rad: ArrayLike) -> FloatArray:
    """Quaternion ``q_WB`` of aerospace 3-2-1 Euler angles.

    ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)``; angles in rad, broadcast together.
    """
    hr, hp, hy = (0.5 * np.asarray(a, dtype=np.float64) for a in (roll_rad, pitch_rad, yaw_rad))
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_euler321(q_wxyz: ArrayLike) -> FloatArray:
    """Aerospace 3-2-1 Euler angles ``(roll, pitch, yaw)`` [rad] of ``q_WB`` (inverse of
    :func:`euler321_to_quat`; pitch in [-π/2, π/2])."""
    q = quat_normalize(q_wxyz)
    w, x, y, z = np.moveaxis(q, -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_angle_rad(q1_wxyz: ArrayLike, q2_wxyz: ArrayLike) -> FloatArray:
    """Geodesic angle [rad] between two rotations (invariant to q vs -q)."""
    d = np.abs(np.sum(quat_normalize(q1_wxyz) * quat_normalize(q2_wxyz), axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def quat_sign_align(q_wxyz: ArrayLike, reference_wxyz: ArrayLike) -> FloatArray:
    """Flip ``q`` to ``-q`` where needed so that ``q · reference ≥ 0`` (same rotation)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    ref = np.asarray(reference_wxyz, dtype=np.float64)
    sign = np.where(np.sum(q * ref, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return q * sign


def quat_wxyz_to_xyzw(q_wxyz: ArrayLike) -> FloatArray:
    """Reorder to the scalar-last layout that TUM files and SciPy use."""
    return np.roll(np.asarray(q_wxyz, dtype=np.float64), -1, axis=-1)


def quat_xyzw_to_wxyz(q_xyzw: ArrayLike) -> FloatArray:
    """Reorder a scalar-last quaternion to this project's scalar-first layout."""
    return np.roll(np.asarray(q_xyzw, dtype=np.float64), 1, axis=-1)


def skew(v: ArrayLike) -> FloatArray:
    """Cross-product matrix ``[v]×`` with ``[v]× @ u = v × u``."""
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def omega_matrix(omega_B: ArrayLike) -> FloatArray:
    """Ω(ω) of the quaternion kinematics ``q̇ = ½ Ω(ω) q`` (paper eq. 6, with the ½)."""
    wx, wy, wz = np.asarray(omega_B, dtype=np.float64)
    return np.array(
        [
            [0.0, -wx, -wy, -wz],
            [wx, 0.0, wz, -wy],
            [wy, -wz, 0.0, wx],
            [wz, wy, -wx, 0.0],
        ]
    )


def transform(R: ArrayLike, p: ArrayLike) -> FloatArray:
    """4x4 homogeneous transform from rotation ``R`` (3x3) and translation ``p`` (3,)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(p, dtype=np.float64)
    return T


def transform_inv(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid 4x4 transform."""
    M = np.asarray(T, dtype=np.float64)
    R = M[:3, :3]
    return transform(R.T, -R.T @ M[:3, 3])


def R_Cb_C() -> FloatArray:
    """Rotation from the OpenCV camera frame C to Blender's camera frame Cb.

    OpenCV: x right, y down, z forward. Blender: x right, y up, looking along -z. The two differ
    by π about x: ``v_Cb = R_Cb_C() @ v_C``, hence the Blender camera's world rotation is
    ``R_W_Cb = R_W_C @ R_Cb_C().T`` (the matrix is its own inverse).
    """
    return np.diag([1.0, -1.0, -1.0])


def T_W_Cblender_from_T_W_C(T_W_C: ArrayLike) -> FloatArray:
    """Blender camera object's world matrix from the OpenCV camera pose ``T_W_C``."""
    T = np.array(T_W_C, dtype=np.float64)
    T[:3, :3] = T[:3, :3] @ R_Cb_C().T
    return T


def T_W_C_from_T_W_Cblender(T_W_Cb: ArrayLike) -> FloatArray:
    """OpenCV camera pose ``T_W_C`` from a Blender camera object's world matrix."""
    T = np.array(T_W_Cb, dtype=np.float64)
    T[:3, :3] = T[:3, :3] @ R_Cb_C()
    return T
