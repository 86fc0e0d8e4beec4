"""A world's inputs have one definition (``pipeline.files.world``): the cache key, the render
plan's check and the calibration key all follow it, the scene builder's own bytes included."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.config import load_config
from pipeline.errors import InputError
from tests.conftest import PAPER_CONFIG


def test_editing_the_builder_invalidates_the_cached_world(tmp_path: Path, monkeypatch) -> None:
    """An edit of ``blender/scene.py`` (one comment) gives another world file, another
    calibration key, and the render plan refuses the world the old script built."""
    from pipeline.files import world
    from pipeline.files.calibration_file import calibration_key
    from pipeline.files.renderplan import check_scene_record, plan_render, write_pose_run
    from pipeline.stages import common

    cfg = load_config(PAPER_CONFIG)
    built: list[Path] = []

    def build(out: Path, overlay: dict) -> None:  # stands in for the Blender process
        assert overlay == world.world_overlay(cfg)
        built.append(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(b"a world")

    monkeypatch.setattr(common, "build_scene", build)
    monkeypatch.delenv(common.WORLD_CACHE_ENV, raising=False)  # (no stand-in in the shared one)
    first = common.world_scene(cfg, tmp_path / "worlds")
    assert common.world_scene(cfg, tmp_path / "worlds") == first and len(built) == 1  # cached
    old_record, old_calibration = world.world_inputs(cfg), calibration_key(cfg, "test", True)

    edited = tmp_path / "scene.py"
    edited.write_bytes(world.SCENE_SCRIPT.read_bytes() + b"\n# an edit\n")
    monkeypatch.setattr(world, "SCENE_SCRIPT", edited)
    second = common.world_scene(cfg, tmp_path / "worlds")
    assert second != first and built == [first, second]
    assert calibration_key(cfg, "test", True) != old_calibration

    run = tmp_path / "run"
    write_pose_run(run, cfg, np.array([[0.0, 0.0, 3.0]]), np.array([[0.0, 1.0, 0.0, 0.0]]),
                   cycles_seed=1)  # fmt: skip
    plan = plan_render(run, "test")
    with pytest.raises(InputError, match="another version of blender/scene.py"):
        check_scene_record(plan, old_record)
    check_scene_record(plan, world.world_inputs(cfg))  # the new script's world is accepted
    assert plan.record["scene"] == {world.SCRIPT_KEY: world.scene_script_sha256(edited)}


def test_a_shared_world_folder_gives_a_world_built_once_to_every_folder(tmp_path, monkeypatch):
    """With ``QUADVISION_WORLD_CACHE`` a world built for one run's folder is copied into the
    next folder that needs it, not built again; without it each folder builds its own."""
    from pipeline.stages import common

    cfg = load_config(PAPER_CONFIG)
    built: list[Path] = []

    def build(out: Path, overlay: dict) -> None:  # stands in for the Blender process
        built.append(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(b"a world " + str(len(built)).encode())

    monkeypatch.setattr(common, "build_scene", build)
    monkeypatch.setenv(common.WORLD_CACHE_ENV, str(tmp_path / "shared"))
    a = common.world_scene(cfg, tmp_path / "a")
    b = common.world_scene(cfg, tmp_path / "b")
    assert built == [a] and b.read_bytes() == a.read_bytes() == b"a world 1"
    assert (tmp_path / "shared" / a.name).read_bytes() == b"a world 1"
    monkeypatch.delenv(common.WORLD_CACHE_ENV)
    c = common.world_scene(cfg, tmp_path / "c")
    assert built == [a, c] and c.read_bytes() == b"a world 2"


def test_the_default_world_is_the_default_configs_world() -> None:
    """``scene_for`` uses the committed world exactly when the board and world sections are
    the default's (the builder is the same for both)."""
    from pipeline.stages.common import scene_for

    assert scene_for(load_config(), Path("unused")) is None
