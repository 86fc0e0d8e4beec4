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
from pathlib import Path

from pipeline.config import REPO_ROOT
from pipeline.errors import UserError

log = logging.getLogger(__name__)


class RenderFailed(UserError):
    """The renderer could not render a run (its reason in one line; exit code 2)."""


def launch_renderer(
    run_dir: Path,
    quality: str | None = None,
    *,
    scene: Path | None = None,
    threads: int | None = None,
    progress: bool = True,
) -> None:
    """Render ``run_dir`` with ``python -m blender.render`` in a subprocess (resumable there).

    The renderer's progress bar passes through; its one-line error (a user error: exit code 2)
    comes back here through a file and is raised as :class:`RenderFailed`, as is any other
    failure (a crash, a kill), so every stage reports a failed render the same way.

    Raises
    ------
    RenderFailed
        The renderer exited non-zero; the message says why and that rerunning resumes.
    """
    cmd = [sys.executable, "-m", "blender.render", "--run", str(run_dir)]
    if quality is not None:
        cmd += ["--quality", quality]
    if scene is not None:
        cmd += ["--scene", str(scene)]
    if threads is not None:
        cmd += ["--threads", str(threads)]
    if not progress:
        cmd.append("--no-progress")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    with tempfile.TemporaryDirectory(prefix="quadvision-render-error-") as tmp:
        error_file = Path(tmp) / "error.txt"
        cmd += ["--error-file", str(error_file)]
        log.info("rendering: %s", " ".join(cmd[1:-2]))
        try:
            proc = subprocess.run(cmd, env=env)
        except OSError as e:
            raise RenderFailed(f"cannot start the renderer: {e.strerror}") from None
        message = error_file.read_text().strip() if error_file.is_file() else ""
    if proc.returncode == 0:
        return
    if message:
        raise RenderFailed(message)
    if proc.returncode < 0:
        raise RenderFailed(
            f"{run_dir}: the renderer was killed (signal {-proc.returncode}); rerunning resumes"
        )
    if proc.returncode == 130:
        raise RenderFailed(f"{run_dir}: rendering interrupted; rerunning resumes")
    raise RenderFailed(
        f"{run_dir}: the renderer failed (exit {proc.returncode}, its output is above); "
        "rerunning resumes"
    )
