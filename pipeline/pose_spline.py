"""A smooth trajectory through timed poses: what a recorded or planned flight did between them.

Positions: the interpolating quintic B-spline through the poses (C⁴: velocity, acceleration and
jerk continuous; ``scipy.interpolate.make_interp_spline``, not-a-knot ends). Attitude: the cubic
rotation spline of scipy (``RotationSpline``: C² in the rotation, so the body rate and its
derivative are continuous), whose first derivative is the body rate ω_B. Both pass through
every pose exactly; between poses they are the smoothest such curves of their kind, so an
IMU simulated from them (specific force ``R_WBᵀ (a_W + g e_z)``, rate ω_B) is as smooth as the
poses allow. What they cannot give back is motion faster than the poses' spacing (a 100 Hz
ground truth of a vehicle whose accelerations jump every 10 ms: docs/flight.md "Importing a
trajectory" gives the figure).

Pure: :func:`check_poses` (InputError naming the first bad row) and :func:`fit_pose_spline`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline
from scipy.spatial.transform import Rotation, RotationSpline

from pipeline.errors import InputError
from pipeline.geometry import FloatArray, quat_wxyz_to_xyzw, quat_xyzw_to_wxyz
from pipeline.timestamps import check_timestamps

#: the fewest poses a quintic spline passes through
MIN_POSES = 6
#: a quaternion whose norm is further than this from 1 is not an attitude
UNIT_TOLERANCE = 1e-3
#: an interval longer than this many times the median interval is a gap (the spline would
#: invent the motion in it)
MAX_GAP_X_MEDIAN = 5.0


def check_poses(t_ns: np.ndarray, p_W: FloatArray, q_WB: FloatArray, source: Path | str) -> None:
    """InputError unless the poses can be splined: at least :data:`MIN_POSES`, strictly
    increasing timestamps [ns], finite values, unit quaternions (wxyz, within
    :data:`UNIT_TOLERANCE`), no interval longer than :data:`MAX_GAP_X_MEDIAN` medians."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    p_W, q_WB = np.asarray(p_W, float), np.asarray(q_WB, float)
    if len(t_ns) < MIN_POSES:
        raise InputError(f"{source}: {len(t_ns)} poses; a trajectory needs at least {MIN_POSES}")
    check_timestamps(t_ns, source)
    bad = ~np.all(np.isfinite(np.hstack([p_W, q_WB])), axis=1)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(f"{source}: pose {k + 1} (t = {int(t_ns[k])} ns) is not finite (NaN/inf)")
    norm = np.linalg.norm(q_WB, axis=1)
    off = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if np.any(off):
        k = int(np.argmax(off))
        raise InputError(
            f"{source}: pose {k + 1} (t = {int(t_ns[k])} ns): quaternion norm {norm[k]:.6g}, "
            "not a unit quaternion"
        )
    dt = np.diff(t_ns)
    gap = dt > MAX_GAP_X_MEDIAN * np.median(dt)
    if np.any(gap):
        k = int(np.argmax(gap))
        raise InputError(
            f"{source}: a gap of {dt[k] * 1e-9:.3f} s after t = {int(t_ns[k])} ns (the median "
            f"interval is {np.median(dt) * 1e-9:.4f} s): fill it or split the trajectory there"
        )


@dataclass(frozen=True)
class Kinematics:
    """The spline's motion at N times (``t_s`` [s] from the first pose)."""

    p_W: FloatArray  # (N, 3) position [m]
    v_W: FloatArray  # (N, 3) velocity [m s^-1]
    a_W: FloatArray  # (N, 3) acceleration [m s^-2]
    q_WB: FloatArray  # (N, 4) attitude, wxyz
    omega_B: FloatArray  # (N, 3) body rate [rad s^-1]
    omega_dot_B: FloatArray  # (N, 3) body angular acceleration [rad s^-2]


@dataclass(frozen=True)
class PoseSpline:
    """Position and attitude splines on the time since the first pose [s]."""

    position: BSpline
    attitude: RotationSpline
    duration_s: float

    def __call__(self, t_s: FloatArray) -> Kinematics:
        """The motion at times ``t_s`` [s] (0 ≤ t ≤ ``duration_s``)."""
        t = np.asarray(t_s, float)
        q_xyzw = self.attitude(t).as_quat()
        q = quat_xyzw_to_wxyz(q_xyzw)
        q = q * np.where(q[:, :1] < 0.0, -1.0, 1.0)  # w ≥ 0, as the simulator keeps it
        return Kinematics(
            self.position(t), self.position(t, 1), self.position(t, 2), q,
            self.attitude(t, 1), self.attitude(t, 2),
        )  # fmt: skip


def fit_pose_spline(t_ns: np.ndarray, p_W: FloatArray, q_WB: FloatArray) -> PoseSpline:
    """The splines through poses (``t_ns`` [ns], ``p_W`` [m], ``q_WB`` wxyz), checked by
    :func:`check_poses` first; time 0 is the first pose."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    t = (t_ns - t_ns[0]) * 1e-9
    q = np.asarray(q_WB, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    position = make_interp_spline(t, np.asarray(p_W, float), k=5)
    attitude = RotationSpline(t, Rotation.from_quat(quat_wxyz_to_xyzw(q)))
    return PoseSpline(position, attitude, float(t[-1]))
