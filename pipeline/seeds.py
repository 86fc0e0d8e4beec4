"""The seed-stream registry: every random stream of a run, derived from the run seed.

A run has one integer seed (``seed`` in the config). Each consumer draws from its own
independent stream, so adding noise to one sensor never changes another's samples:

- :data:`SPAWNED` streams come from ``SeedSequence(seed).spawn(len(SPAWNED))`` in this order
  (never reorder or insert in the middle: appending keeps old runs' streams);
- :data:`KEYED` streams are ``SeedSequence([seed, key])``: consumers added later (the
  disturbances, the onboard filter's start) and those outside the simulation; drawing from one
  never shifts another, so a profile without them keeps the paper runs' bytes.

Both lists are recorded in every run's ``config.yaml`` (``run.streams``).
"""

from __future__ import annotations

import numpy as np

#: Order of the streams spawned from the run seed (never reorder).
SPAWNED = ("initial_state", "accel", "gyro", "mag", "gps", "render")
#: Streams keyed by a fixed integer next to the run seed.
KEYED: dict[str, int] = {
    "synthetic_vision": 0x5157,
    "wind": 0x57AD,
    "motors": 0x3070,
    "turn_on_bias": 0x7B1A,
    "vibration": 0x71B0,
    "onboard_estimator": 0x0B0A,
    "imaging": 0x1A6E,
    "sensor_errors": 0x5E4E,
    "calibration_error": 0xCA1B,
}


def spawn_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """One independent ``SeedSequence`` per simulation consumer, spawned from ``seed``."""
    return dict(zip(SPAWNED, np.random.SeedSequence(seed).spawn(len(SPAWNED))))


def stream(seed: int, name: str) -> np.random.SeedSequence:
    """The ``SeedSequence`` of stream ``name`` (spawned or keyed) of run seed ``seed``."""
    if name in KEYED:
        return np.random.SeedSequence([int(seed), KEYED[name]])
    if name in SPAWNED:
        return spawn_streams(seed)[name]
    raise KeyError(f"no random stream {name!r} (spawned: {SPAWNED}, keyed: {tuple(KEYED)})")


def rng(seed: int, name: str) -> np.random.Generator:
    """A generator on stream ``name`` of run seed ``seed``."""
    return np.random.default_rng(stream(seed, name))


def frame_rng(seed: int, name: str, timestamp_ns: int, camera: int = 0) -> np.random.Generator:
    """A generator for one frame of keyed stream ``name`` (independent of the other frames and,
    for ``camera`` > 0, of the rig's other cameras; cam0's as before there were more)."""
    key = [int(seed), KEYED[name], int(timestamp_ns)] + ([int(camera)] if camera else [])
    return np.random.default_rng(np.random.SeedSequence(key))


def cycles_seed(seed: int) -> int:
    """Cycles' integer seed, derived from the run seed's ``render`` stream."""
    return int(stream(seed, "render").generate_state(1)[0] % (2**31 - 1))


def registry() -> dict[str, list[str]]:
    """The stream names, as recorded in ``config.yaml``."""
    return {"spawned": list(SPAWNED), "keyed": list(KEYED)}


#: Streams of a dataset (``pipeline dataset``), keyed by the dataset's seed and a flight index:
#: each flight's run seed, and its draws of the dataset's ``vary`` entries. Not run streams.
DATASET_KEYS: dict[str, int] = {"flight_seed": 0xDA7A, "variety": 0x7A21}


def dataset_flight_seed(dataset_seed: int, index: int) -> int:
    """The run seed of flight ``index`` of a dataset (31 bits; independent of the flight count)."""
    ss = np.random.SeedSequence([int(dataset_seed), DATASET_KEYS["flight_seed"], int(index)])
    return int(ss.generate_state(1)[0] % (2**31 - 1))


def dataset_variety_rng(dataset_seed: int, index: int) -> np.random.Generator:
    """The generator of flight ``index``'s variety draws (independent of the flight count)."""
    return np.random.default_rng(
        np.random.SeedSequence([int(dataset_seed), DATASET_KEYS["variety"], int(index)])
    )
