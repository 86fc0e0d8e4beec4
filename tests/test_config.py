"""Configuration: precedence, strictness, provenance."""

import dataclasses

import pytest
import yaml

from pipeline.config import config_from_dict, config_to_dict, load_config
from pipeline.errors import ConfigError


def test_precedence_default_file_cli(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("seed: 5\nsim:\n  altitude_m: 4.0\n")
    c = load_config(f)
    assert c.seed == 5 and c.sim.altitude_m == 4.0 and c.sim.rate_hz == 100.0
    c2 = load_config(f, {"seed": 9})
    assert c2.seed == 9 and c2.sim.altitude_m == 4.0


def test_round_trip_through_yaml(cfg):
    data = yaml.safe_load(yaml.safe_dump(config_to_dict(cfg)))
    assert config_from_dict(data, "x") == cfg


def test_cross_field_validation(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("vehicle:\n  motor_force_max_N: 2.0\n")
    with pytest.raises(ConfigError, match="cannot lift"):
        load_config(f)
    f.write_text("render:\n  preset: ultra\n")
    with pytest.raises(ConfigError, match="ultra"):
        load_config(f)


def test_unknown_nested_key_names_file_and_key(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("trajectories:\n  hover:\n    duration: 3\n")
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert str(f) in str(e.value) and "trajectories.hover.duration: unknown key" in str(e.value)


def test_stored_config_missing_a_newer_key_still_loads(cfg):
    data = config_to_dict(cfg)
    del data["sim"]["dynamics_substeps"]
    assert config_from_dict(data, "old-run/config.yaml") == cfg
    data["sim"]["warp_drive"] = True
    with pytest.raises(ConfigError, match="sim.warp_drive: unknown key"):
        config_from_dict(data, "old-run/config.yaml")


def test_a_stored_preset_older_than_a_preset_key_takes_the_keys_code_default(cfg):
    """A run rendered at `fast` before `supersample` existed was rendered at 1 sub-pixel; it
    resolves so (a resumed render and its evaluation see the preset it was made with), where
    today's `fast` is 2 x 2."""
    assert cfg.preset("fast").supersample == 2
    data = config_to_dict(cfg)
    for preset in data["render"]["presets"].values():
        del preset["supersample"]
    old = config_from_dict(data, "old-run/config.yaml")
    assert {p.supersample for p in old.render.presets.values()} == {1}
    assert dataclasses.replace(old.preset("fast"), supersample=2) == cfg.preset("fast")


def test_stored_config_with_a_renamed_key_loads_under_the_new_name(cfg, tmp_path):
    """A run stored when the default preset was ``render.quality`` still loads (as
    ``render.preset``); in a config file the old name is an unknown key."""
    data = config_to_dict(cfg)
    data["render"] = {"quality": "paper", **{k: v for k, v in data["render"].items()
                                             if k != "preset"}}  # fmt: skip
    assert config_from_dict(data, "old-run/config.yaml").render.preset == "paper"
    f = tmp_path / "c.yaml"
    f.write_text("render:\n  quality: paper\n")
    with pytest.raises(ConfigError, match="render.quality: unknown key"):
        load_config(f)
