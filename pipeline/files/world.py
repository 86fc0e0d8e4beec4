"""A world's inputs: the one definition of what a world ``.blend`` is built from.

A world is a pure function of the config's :data:`WORLD_SECTIONS` (``board``, ``world``) and
of the script that builds it, ``blender/scene.py`` and its modules (:data:`BUILDER_MODULES`),
read as bytes. :func:`world_inputs` is that definition, and every user of it goes through it:

- the scene builder stores it in the ``.blend`` as the build record (``blender.scene``);
- the world cache names a built world by :func:`world_key` (``<key>.blend``), so an edited
  builder or another board gives another file;
- the render plan refuses a world whose record differs from the run's
  (:func:`world_mismatch`, :func:`pipeline.files.renderplan.check_scene_record`);
- the calibration key includes it (:func:`pipeline.files.calibration_file.calibration_key`).

The camera is not a world input: the renderer applies the run's camera to every frame.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from pipeline.config import REPO_ROOT, Config
from pipeline.configio import to_plain

#: the script that builds a world from the config
SCENE_SCRIPT = REPO_ROOT / "blender" / "scene.py"
#: the default config's world (tracked; ``python -m blender.scene`` rebuilds it)
DEFAULT_WORLD = REPO_ROOT / "scenes" / "world.blend"
#: the modules it builds the ground, its clutter, their materials and the board's shape with
BUILDER_MODULES = tuple(
    REPO_ROOT / p
    for p in ("blender/ground.py", "blender/nodes.py", "pipeline/clutter.py", "pipeline/board.py")
)
#: the config sections a world is built from
WORLD_SECTIONS = ("board", "world")
#: the build record's key holding :data:`SCENE_SCRIPT`'s SHA-256
SCRIPT_KEY = "scene_script_sha256"


def content_key(data: Any) -> str:
    """A short key of plain data: the first 16 hex digits of the SHA-256 of its sorted JSON."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def scene_script_sha256(script: Path | None = None) -> str:
    """SHA-256 (hex) of the scene builder's bytes: ``script`` (default :data:`SCENE_SCRIPT`)
    followed by each of :data:`BUILDER_MODULES`."""
    h = hashlib.sha256()
    for path in (Path(script or SCENE_SCRIPT), *BUILDER_MODULES):
        h.update(path.read_bytes())
    return h.hexdigest()


def world_overlay(cfg: Config) -> dict[str, Any]:
    """The config overlay a world is built from: ``cfg``'s :data:`WORLD_SECTIONS`, plain."""
    return {section: to_plain(getattr(cfg, section)) for section in WORLD_SECTIONS}


def world_inputs(cfg: Config) -> dict[str, Any]:
    """Everything a world ``.blend`` of ``cfg`` depends on: :func:`world_overlay` plus the
    builder's hash under :data:`SCRIPT_KEY`. The build record stored in the ``.blend``."""
    return {**world_overlay(cfg), SCRIPT_KEY: scene_script_sha256()}


def world_key(cfg: Config) -> str:
    """The cache key of ``cfg``'s world: :func:`content_key` of :func:`world_inputs`."""
    return content_key(world_inputs(cfg))


def world_mismatch(built: dict[str, Any], cfg: Config) -> str | None:
    """How a world's build record ``built`` differs from ``cfg``'s inputs, or None if it is
    ``cfg``'s world: the first differing dotted key with both values, or the builder."""
    wanted = world_inputs(cfg)
    for section in WORLD_SECTIONS:
        have, want = built.get(section) or {}, wanted[section]
        if have != want:
            keys = [*want, *(k for k in have if k not in want)]
            key = next(k for k in keys if have.get(k) != want.get(k))
            return f"{section}.{key} = {have.get(key)!r} where the run has {want.get(key)!r}"
    if built.get(SCRIPT_KEY) != wanted[SCRIPT_KEY]:
        return "another version of blender/scene.py"
    return None
