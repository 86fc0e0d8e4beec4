"""Shared fixtures: the default config and small helpers for sensor-free variants."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from pipeline.config import CONFIG_DIR, Config, load_config
from pipeline.files.policy import flight_policy
from pipeline.flight import Flight
from pipeline.flight import fly as fly_with

PAPER_CONFIG = CONFIG_DIR / "paper.yaml"
#: fixtures that start Blender (a renderer process): a test that uses one is marked ``bpy``
RENDERING_FIXTURES = {"rendered"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``bpy`` every test that renders through a fixture (``make check`` leaves them out)."""
    for item in items:
        if RENDERING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.bpy)


@pytest.fixture(scope="session")
def cfg() -> Config:
    """The default config: the realistic flight."""
    return load_config()


@pytest.fixture(scope="session")
def paper_cfg() -> Config:
    """The paper's idealised conditions (``configs/paper.yaml``)."""
    return load_config(PAPER_CONFIG)


def noise_free(cfg: Config) -> Config:
    """``cfg`` with every sensor's noise and bias set to zero."""
    s = cfg.sensors
    zero = {
        "noise_std": 0.0, "bias_drift": 0.0, "initial_bias_max_frac": 0.0, "turn_on_bias_std": 0.0,
        "scale_factor_std": 0.0, "cross_axis_std": 0.0,
    }  # fmt: skip
    sensors = dataclasses.replace(
        s,
        accel=dataclasses.replace(s.accel, **zero),
        gyro=dataclasses.replace(s.gyro, **zero, g_sensitivity_std=0.0),
        mag=dataclasses.replace(s.mag, **zero),
        gps=dataclasses.replace(
            s.gps, position_std_m=0.0, white_position_std_m=0.0, velocity_std_m_s=0.0
        ),
    )
    return dataclasses.replace(cfg, sensors=sensors)


def fly(cfg: Config, traj_name: str, *, progress: bool = False) -> Flight:
    """``pipeline.flight.fly`` with the configured controller's policy, read as the simulate
    stage reads it."""
    return fly_with(cfg, traj_name, policy=flight_policy(cfg.controller), progress=progress)


@pytest.fixture(scope="session", autouse=True)
def _shared_worlds(tmp_path_factory: pytest.TempPathFactory):
    """One folder of built worlds for the whole test run (across xdist workers), as
    ``QUADVISION_WORLD_CACHE`` lets a user share them: each world is built once, not once per
    test's folder (27 builds of about 1.3 CPU-s each, most of them the same few worlds)."""
    import os

    from pipeline.stages.common import WORLD_CACHE_ENV

    if os.environ.get(WORLD_CACHE_ENV):  # the caller's own
        yield
        return
    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared-worlds"
    os.environ[WORLD_CACHE_ENV] = str(shared)
    yield
    del os.environ[WORLD_CACHE_ENV]


@pytest.fixture(scope="session")
def hover_run(tmp_path_factory: pytest.TempPathFactory):
    """``hover_run(duration_s, profile="default") -> Path``: a hover run simulated once for the
    whole test run (across xdist workers: the first to ask simulates it under a lock, the others
    wait for it), in the default or the paper profile. Read-only: copy it to write into it."""
    import fcntl
    import os
    import shutil

    from pipeline.stages.simulate import simulate

    base = tmp_path_factory.getbasetemp()  # under xdist: this worker's, in the run's folder
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared-runs"
    shared.mkdir(exist_ok=True)

    def get(duration_s: float, profile: str = "default") -> Path:
        run = shared / f"hover-{profile}-{duration_s:g}s"
        with open(shared / f"{run.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not run.is_dir():
                cfg = load_config(PAPER_CONFIG if profile == "paper" else None)
                simulate(cfg, "hover", run.with_name(run.name + ".tmp"), duration_s, progress=False,
                         force=True)  # fmt: skip
                shutil.move(run.with_name(run.name + ".tmp"), run)
        return run

    return get
