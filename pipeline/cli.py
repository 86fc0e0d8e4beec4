"""``python -m pipeline STAGE ...``: one thin entry per stage.

Each stage module (:data:`pipeline.stages.STAGES`) defines ``add_arguments(parser)`` and
``run_cli(args) -> int``. Exit codes: 0 success, 2 a user error (one line on stderr, nothing
written), 1 an internal failure, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM: raised as
:class:`pipeline.entry.Terminated` in the main thread, so that a stage's cleanup runs as for
Ctrl-C: its renderer subprocess is killed with it, temporaries are removed; rerunning resumes).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading

from pipeline.entry import OneLineParser, raise_terminated, run_user_errors
from pipeline.stages import STAGES


def main(argv: list[str] | None = None) -> int:
    """Parse ``STAGE [options]`` and run that stage; only the chosen stage's module is imported."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, raise_terminated) if in_main else None
    try:
        return _main(sys.argv[1:] if argv is None else list(argv))
    except SystemExit as e:  # argparse: -h (0) or a usage error (2, already reported)
        return e.code if isinstance(e.code, int) else 2
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str]) -> int:
    top = OneLineParser(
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
    parser = OneLineParser(prog=f"python -m pipeline {ns.stage}", description=help_text)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    module.add_arguments(parser)
    args = parser.parse_args(ns.options)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s"
    )
    return run_user_errors(lambda: module.run_cli(args))
