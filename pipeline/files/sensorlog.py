"""Reading a run's MEMS/GPS measurements into the estimators' :class:`SensorLog`."""

from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.estimators.common import SensorLog
from pipeline.files.rundir import GPS_HEADER, IMU_HEADER, MAG_HEADER, RunPaths, read_csv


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
