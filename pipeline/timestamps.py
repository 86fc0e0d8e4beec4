"""Checks on integer-nanosecond time series (pure; used by every reader and by the metrics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import InputError


def check_timestamps(timestamps_ns: np.ndarray, source: Path | str) -> None:
    """InputError unless ``timestamps_ns`` is strictly increasing (no duplicates, sorted).

    ``source`` names the data in the message (a file path, or a label such as an estimator).
    """
    d = np.diff(timestamps_ns)
    if np.any(d == 0):
        k = int(np.argmax(d == 0))
        raise InputError(f"{source}: duplicate timestamp {int(timestamps_ns[k])}")
    if np.any(d < 0):
        k = int(np.argmax(d < 0))
        raise InputError(f"{source}: timestamps not sorted at row {k + 2}")
