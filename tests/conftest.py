"""Shared fixtures: the default config and small helpers for sensor-free variants."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.config import CONFIG_DIR, Config, load_config
from pipeline.files.policy import flight_policy
from pipeline.flight import Flight
from pipeline.flight import fly as fly_with

PAPER_CONFIG = CONFIG_DIR / "paper.yaml"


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
        "noise_std": 0.0, "bias_drift": 0.0, "initial_bias_max_frac": 0.0, "turn_on_bias_std": 0.0
    }  # fmt: skip
    sensors = dataclasses.replace(
        s,
        accel=dataclasses.replace(s.accel, **zero),
        gyro=dataclasses.replace(s.gyro, **zero),
        mag=dataclasses.replace(s.mag, **zero),
        gps=dataclasses.replace(s.gps, position_std_m=0.0, velocity_std_m_s=0.0),
    )
    return dataclasses.replace(cfg, sensors=sensors)


def fly(cfg: Config, traj_name: str, *, progress: bool = False) -> Flight:
    """``pipeline.flight.fly`` with the configured controller's policy, read as the simulate
    stage reads it."""
    return fly_with(cfg, traj_name, policy=flight_policy(cfg.controller), progress=progress)
