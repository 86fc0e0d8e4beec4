"""Inputs and outputs shared by all estimators."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.geometry import FloatArray
from pipeline.rundir import GPS_HEADER, IMU_HEADER, MAG_HEADER, RunPaths, read_csv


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


def read_sensor_log(paths: RunPaths) -> SensorLog:
    """Load imu0, mag0 and gps0 of a run (InputError if missing, malformed or misaligned)."""
    t, imu = read_csv(paths.imu, len(IMU_HEADER) - 1)
    tm, mag = read_csv(paths.mag, len(MAG_HEADER) - 1)
    tg, gps = read_csv(paths.gps, len(GPS_HEADER) - 1)
    if len(t) < 2:
        raise InputError(f"{paths.imu}: fewer than two IMU samples")
    if len(tm) != len(t) or np.any(tm != t):
        raise InputError(f"{paths.mag}: timestamps differ from {paths.imu}")
    return SensorLog(t, imu[:, 0:3], imu[:, 3:6], mag, tg, gps[:, 0:3], gps[:, 3:6])


@dataclass(frozen=True)
class Estimate:
    """An estimated trajectory on the IMU clock."""

    timestamps_ns: np.ndarray  # (N,) int64
    p_W: FloatArray  # (N, 3) [m]
    q_WB: FloatArray  # (N, 4) wxyz
    v_W: FloatArray  # (N, 3) [m s^-1]
