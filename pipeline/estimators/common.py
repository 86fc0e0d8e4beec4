"""Inputs and outputs shared by all estimators."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.geometry import FloatArray


@dataclass(frozen=True)
class SensorLog:
    """The MEMS/GPS measurements of a run, as estimators consume them."""

    timestamps_ns: np.ndarray  # (N,) int64, the IMU/magnetometer clock
    gyro_B: FloatArray  # (N, 3) [rad s^-1]
    accel_B: FloatArray  # (N, 3) specific force [m s^-2]
    mag_B: FloatArray  # (N, 3) [mG]
    gps_timestamps_ns: np.ndarray  # (M,) int64
    gps_p_W: FloatArray  # (M, 3) [m]
    gps_v_W: FloatArray  # (M, 3) [m s^-1]

    @property
    def dt_s(self) -> float:
        """IMU period [s] (the run's fixed system step)."""
        return float(self.timestamps_ns[1] - self.timestamps_ns[0]) * 1e-9


@dataclass(frozen=True)
class GroundTruth:
    """Ground-truth trajectory of a run (EuRoC ``state_groundtruth_estimate0``)."""

    timestamps_ns: np.ndarray  # (N,) int64
    p_W: FloatArray  # (N, 3) body position [m]
    q_WB: FloatArray  # (N, 4) body attitude, wxyz
    v_W: FloatArray  # (N, 3) [m s^-1]
    b_gyro_B: FloatArray  # (N, 3) [rad s^-1]
    b_accel_B: FloatArray  # (N, 3) [m s^-2]

    @property
    def t_s(self) -> FloatArray:
        return self.timestamps_ns * 1e-9


@dataclass(frozen=True)
class Estimate:
    """An estimated trajectory on the IMU clock."""

    timestamps_ns: np.ndarray  # (N,) int64
    p_W: FloatArray  # (N, 3) [m]
    q_WB: FloatArray  # (N, 4) wxyz
    v_W: FloatArray  # (N, 3) [m s^-1]
