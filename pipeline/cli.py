"""``python -m pipeline STAGE ...``: one thin entry per stage.

Each stage module defines ``add_arguments(parser)`` and ``run_cli(args) -> int``. Exit codes:
0 success, 2 a user error (one line on stderr, nothing written), 1 an internal failure.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Callable

from pipeline.errors import UserError

#: stage name -> (module, one-line help)
STAGES: dict[str, tuple[str, str]] = {
    "simulate": ("pipeline.simulate", "fly a trajectory and write a run directory"),
    "detect": ("pipeline.vision.stage", "board detection + PnP per frame: vision/poses.csv"),
    "calibrate": ("pipeline.vision.calibrate", "render calibration views and estimate K"),
    "train": ("pipeline.train", "train the PPO motor-force policy (stable-baselines3)"),
    "evaluate": ("pipeline.evaluate", "run the estimators on a run and score them"),
    "paper": ("pipeline.paper", "reproduce the paper's Tables III-V over several episodes"),
}


def main(argv: list[str] | None = None) -> int:
    """Parse ``STAGE [options]`` and run that stage; only the chosen stage's module is imported."""
    argv = sys.argv[1:] if argv is None else list(argv)
    top = argparse.ArgumentParser(
        prog="python -m pipeline",
        description=__doc__.splitlines()[0],
        epilog="stages:\n" + "\n".join(f"  {k:<10} {h}" for k, (_, h) in STAGES.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    top.add_argument("stage", choices=list(STAGES), metavar="STAGE", help="the stage to run")
    top.add_argument("options", nargs=argparse.REMAINDER, help="the stage's options (STAGE -h)")
    ns = top.parse_args(argv)
    module_name, help_text = STAGES[ns.stage]
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=f"python -m pipeline {ns.stage}", description=help_text)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    module.add_arguments(parser)
    args = parser.parse_args(ns.options)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s"
    )
    return run_user_errors(lambda: module.run_cli(args))


def run_user_errors(work: Callable[[], int]) -> int:
    """Run ``work``; a :class:`UserError` becomes ``error: ...`` on stderr and exit code 2."""
    try:
        return int(work())
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
