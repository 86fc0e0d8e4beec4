"""A long-lived render server: ``python -m blender.serve`` renders shards of frames on request.

The dataset stage's render workers (:mod:`pipeline.stages.dataset`) each keep one of these
processes, so a worker opens its world once and Cycles keeps its scene between frames (persistent
data) instead of paying a Blender start per shard. It talks only through files and one line of
JSON per request and reply:

- request on stdin: ``{"run": DIR, "preset": NAME, "scene": FILE.blend, "timestamps": [ns, ...],
  "threads": N, "revision": TEXT}``; the run directory holds what
  :func:`pipeline.files.renderplan.plan_render` reads (``config.yaml``, the ground truth,
  ``cam0/data.csv``, the motor forces where there are some); the optional ``revision`` names
  its content: a run restaged with other content (the closed loop's growing flight,
  :mod:`pipeline.stages.fly`) is planned again;
- reply on the file descriptor given by ``--reply-fd`` (stdout is Blender's log, sent to
  stderr): ``{"ok": true, "rows": [[ns, seconds, samples, seed, threads, rss_mib], ...],
  "rss_mib": R}`` or ``{"ok": false, "error": "one line"}``.

Every requested frame whose PNG is not on disk is rendered, for every camera of the run's rig
(cam0 last), with :func:`blender.render.render_frame` (each file written atomically, the PNG
last), with the seed an uninterrupted
``blender.render`` would give it, so a shard rendered here is byte-identical to the same frames
rendered by ``python -m blender.render``. The server exits at the end of its input.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import bpy

from blender._cli import OneLineParser
from blender.render import prepare_scene, render_frame, rss_mib, write_render_records
from blender.scene import open_world, read_build_record
from pipeline.camera import rig_size
from pipeline.errors import InputError, UserError
from pipeline.files.renderplan import RenderPlan, check_scene_record, plan_render


class Server:
    """The state kept between requests: the open world and the plans of the runs seen."""

    def __init__(self, work: Path) -> None:
        self.work = work
        self.scene_path: Path | None = None
        self.scene: bpy.types.Scene | None = None
        self.prepared: tuple[str, str] | None = None  # (run, preset) the scene is set up for
        self.recorded: set[int] = set()  # the cameras whose records are written for it
        #: the run (and the frames asked) whose plans are kept
        self.run: tuple[str, str, str, frozenset[int]] | None = None
        self.plans: dict[int, RenderPlan] = {}  # by camera
        self.cam: bpy.types.Object | None = None

    def plan(
        self, run: str, preset: str, threads: int, wanted: frozenset[int], camera: int = 0,
        revision: str = "",
    ) -> RenderPlan:  # fmt: skip
        """The plan of the frames ``wanted`` of one camera (only those: a frame of a growing
        flight costs what one frame does, not what the flight so far does), checked against
        the open world (which adds the world's record to its ``render.yaml``)."""
        assert self.scene is not None
        key = (run, preset, revision, wanted)
        if key != self.run:  # one request's plans kept, every camera of its rig
            # (restaged: its records are written again into the new copy)
            self.plans, self.run, self.recorded = {}, key, set()
        if camera not in self.plans:
            plan = plan_render(Path(run), preset, threads=threads, camera=camera, only=wanted)
            check_scene_record(plan, read_build_record(self.scene))
            self.plans[camera] = plan
        return self.plans[camera]

    def render(self, request: dict[str, Any]) -> list[list[float]]:
        """Render the requested frames not on disk yet, for every camera of the run's rig (cam0
        last); their render.csv-style rows, each frame's seconds those of all its cameras."""
        run, preset = str(request["run"]), str(request["preset"])
        scene_path = Path(str(request["scene"]))
        threads = int(request.get("threads", 0))
        revision = str(request.get("revision", ""))
        wanted = frozenset(int(t) for t in request["timestamps"])
        if self.scene is None or scene_path != self.scene_path:
            self.scene, self.scene_path, self.prepared = open_world(scene_path), scene_path, None
            self.run = None  # (its plans were checked against another world)
        first = self.plan(run, preset, threads, wanted, 0, revision)  # (InputError: not a frame)
        if self.prepared != (run, preset):  # the rig's cameras share the lens and the preset
            self.cam, _ = prepare_scene(self.scene, first, scene_path)
            self.prepared, self.recorded = (run, preset), set()
        assert self.cam is not None
        seconds: dict[int, float] = {}
        for k in reversed(range(rig_size(first.cfg.camera))):
            plan = self.plan(run, preset, threads, wanted, k, revision)
            if k not in self.recorded:
                write_render_records(plan, self.scene)
                self.recorded.add(k)
            for frame in plan.frames:
                if frame.timestamp_ns in wanted and not frame.png.is_file():
                    s = render_frame(self.scene, self.cam, plan, frame, self.work)
                    seconds[frame.timestamp_ns] = seconds.get(frame.timestamp_ns, 0.0) + s
        return [[f.timestamp_ns, round(seconds[f.timestamp_ns], 4), first.preset.samples,
                 f.cycles_seed, first.threads, round(rss_mib(), 1)]
                for f in first.frames if f.timestamp_ns in seconds]  # fmt: skip


def serve(requests: IO[str], replies: IO[str]) -> int:
    """Answer every request line of ``requests`` on ``replies`` until the input ends."""
    work = Path(tempfile.mkdtemp(prefix="quadvision-serve-"))
    server = Server(work)
    try:
        for line in requests:
            if not line.strip():
                continue
            try:
                request = json.loads(line)
                if not isinstance(request, dict):
                    raise InputError("a request must be a JSON object")
                reply: dict[str, Any] = {"ok": True, "rows": server.render(request)}
            except UserError as e:
                reply = {"ok": False, "error": str(e)}
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
                reply = {"ok": False, "error": f"malformed request: {e}"}
            reply["rss_mib"] = round(rss_mib(), 1)
            replies.write(json.dumps(reply) + "\n")
            replies.flush()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m blender.serve --reply-fd FD``."""
    p = OneLineParser(prog="python -m blender.serve", description=__doc__.splitlines()[0])
    p.add_argument("--reply-fd", type=int, default=1, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    replies = os.fdopen(os.dup(args.reply_fd), "w")
    os.dup2(2, 1)  # Blender's own prints go to stderr, never into the replies
    return serve(sys.stdin, replies)


if __name__ == "__main__":
    sys.exit(main())
