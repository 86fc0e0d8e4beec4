"""The ``render`` stage: render a run's camera frames with Blender Cycles, in a subprocess.

``python -m pipeline render --run DIR [--preset NAME] [--scene FILE.blend] [--threads N]
[--device auto|cpu|gpu] [--no-progress]``

The renderer itself is :mod:`blender.render` (it can be run directly as ``python -m
blender.render`` with the same options); this stage launches it the one way every stage does
(:func:`pipeline.stages.common.launch_renderer`), so a failed render is one line and exit 2.
The renderer reads the run's stored config: rendering never changes what was simulated.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.errors import InputError
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths
from pipeline.stages.common import launch_renderer
from pipeline.stages.develop import develop_run


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory to render")
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (default: the run config's render.preset)")  # fmt: skip
    p.add_argument(
        "--scene",
        type=Path,
        help="world .blend (default: scenes/world.blend, or "
        "for a run of another board or world its own, built once in RUN/../worlds/)",
    )
    p.add_argument("--threads", type=int, help="Cycles threads (default: all usable CPUs)")
    p.add_argument("--device", choices=("auto", "cpu", "gpu"),
                   help="where Cycles renders (default: the run's render.device)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    if args.threads is not None and args.threads < 0:
        raise InputError(f"--threads must be >= 0, got {args.threads}")
    if not RunPaths(args.run).config.is_file():
        raise InputError(f"{args.run}: not a run directory (no config.yaml)")
    launch_renderer(args.run, args.preset, scene=args.scene, threads=args.threads,
                    device=args.device, progress=not args.no_progress)  # fmt: skip
    if resolve_config(run_dir=args.run).cfg.imaging.enabled:  # the sensor model, at once
        develop_run(args.run, progress=not args.no_progress)
    return 0
