"""What several stages share: launching the renderer, one error mapping for it.

The renderer (:mod:`blender.render`) runs in its own ``bpy`` process: ``pipeline/`` never imports
Blender, and the two sides talk only through the run directory. :func:`launch_renderer` is the one
place that starts it.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from pipeline.config import REPO_ROOT, Config, load_config
from pipeline.errors import OutputError, UserError
from pipeline.files.atomic import write_bytes_atomic
from pipeline.files.runconfig import resolve_config
from pipeline.files.world import world_key, world_overlay

log = logging.getLogger(__name__)


class RenderFailed(UserError):
    """The renderer could not render a run (its reason in one line; exit code 2)."""


def launch_renderer(
    run_dir: Path,
    preset: str | None = None,
    *,
    scene: Path | None = None,
    threads: int | None = None,
    device: str | None = None,
    progress: bool = True,
) -> None:
    """Render ``run_dir`` with ``python -m blender.render`` in a subprocess (resumable there),
    on ``device`` (auto, cpu, gpu; default: the run config's ``render.device``).

    The renderer's progress bar passes through; its one-line error (a user error: exit code 2)
    comes back here through a file and is raised as :class:`RenderFailed`, as is any other
    failure (a crash, a kill), so every stage reports a failed render the same way.

    Raises
    ------
    RenderFailed
        The renderer exited non-zero; the message says why and that rerunning resumes.
    """
    if scene is None:
        scene = run_world(Path(run_dir))
    cmd = ["--run", str(run_dir)]
    if preset is not None:
        cmd += ["--preset", preset]
    if scene is not None:
        cmd += ["--scene", str(scene)]
    if threads is not None:
        cmd += ["--threads", str(threads)]
    if device is not None:
        cmd += ["--device", device]
    if not progress:
        cmd.append("--no-progress")
    code, message = _run_blender_module("blender.render", cmd)
    if code == 0:
        return
    if message:
        raise RenderFailed(message)
    if code < 0:
        raise RenderFailed(
            f"{run_dir}: the renderer was killed (signal {-code}); rerunning resumes"
        )
    if code == 130:
        raise RenderFailed(f"{run_dir}: rendering interrupted; rerunning resumes")
    raise RenderFailed(
        f"{run_dir}: the renderer failed (exit {code}, its output is above); rerunning resumes"
    )


def bpy_env() -> dict[str, str]:
    """The environment of a bpy subprocess: this checkout first on its path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run_blender_module(module: str, args: list[str]) -> tuple[int, str]:
    """Run ``python -m module args`` (a bpy process): (exit code, its one-line error or "").

    ``module`` must take ``--error-file`` (``pipeline.entry.run_user_errors`` writes a user
    error there instead of printing it).
    """
    env = bpy_env()
    with tempfile.TemporaryDirectory(prefix="quadvision-blender-error-") as tmp:
        error_file = Path(tmp) / "error.txt"
        cmd = [sys.executable, "-m", module, *args, "--error-file", str(error_file)]
        log.info("running: %s", " ".join(cmd[1:-2]))
        try:
            proc = subprocess.run(cmd, env=env)
        except OSError as e:
            raise RenderFailed(f"cannot start {module}: {e.strerror}") from None
        message = error_file.read_text().strip() if error_file.is_file() else ""
    return proc.returncode, message


def build_scene(out: Path, overlay: Mapping[str, Any]) -> None:
    """Build the world ``.blend`` ``out`` for a config ``overlay`` (``python -m blender.scene``).

    Raises
    ------
    RenderFailed
        The scene builder failed.
    """
    with tempfile.TemporaryDirectory(prefix="quadvision-scene-") as tmp:
        cfg_file = Path(tmp) / "world.yaml"
        cfg_file.write_text(yaml.safe_dump(dict(overlay), sort_keys=False))
        out.parent.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "blender.scene", "--config", str(cfg_file), "--out", str(out)]
        proc = subprocess.run(cmd, env=bpy_env(), capture_output=True, text=True)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        raise RenderFailed(f"{out}: building the world failed: {last}")


def scene_for(cfg: Config, folder: Path) -> Path | None:
    """The world ``.blend`` that renders ``cfg``: None (``scenes/world.blend``) unless its board
    or world differ from the default config's, else :func:`world_scene` in ``folder``."""
    if world_overlay(cfg) == world_overlay(load_config()):
        return None
    return world_scene(cfg, folder)


def run_world(run_dir: Path) -> Path | None:
    """The world of a run whose board or world is not the default's (built once, shared by
    the runs beside it in ``<parent>/worlds/``); None for the default world, or for a run whose
    config cannot be read (the renderer then says what is wrong with it)."""
    try:
        cfg = resolve_config(run_dir=run_dir).cfg
    except UserError:
        return None
    return scene_for(cfg, run_dir.parent / "worlds")


#: a folder of worlds shared by every run, sweep and dataset that names it (optional): a world
#: missing from a run's folder is copied from it, or built and added to it
WORLD_CACHE_ENV = "QUADVISION_WORLD_CACHE"


def world_scene(cfg: Config, folder: Path) -> Path:
    """The world ``.blend`` of ``cfg`` in ``folder`` (``<world key>.blend``, the key of its
    inputs: :func:`pipeline.files.world.world_key`), built once (or copied from the shared
    folder ``$QUADVISION_WORLD_CACHE``: a world is a function of its key)."""
    name = f"{world_key(cfg)}.blend"
    path = Path(folder) / name
    if path.is_file():
        return path
    shared = Path(os.environ[WORLD_CACHE_ENV]) / name if os.environ.get(WORLD_CACHE_ENV) else None
    if shared is not None and shared.is_file():
        write_bytes_atomic(path, shared.read_bytes())
        return path
    build_scene(path, world_overlay(cfg))
    if shared is not None:
        try:
            write_bytes_atomic(shared, path.read_bytes())
        except OutputError as e:  # (the shared folder is a cache: the run has its world)
            log.warning("not cached: %s", e)
    return path
