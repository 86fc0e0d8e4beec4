"""``python -m pipeline STAGE ...``: one thin entry per stage.

Each stage module (:data:`pipeline.stages.STAGES`) defines ``add_arguments(parser)`` and
``run_cli(args) -> int``. Exit codes: 0 success, 2 a user error (one line on stderr, nothing
written), 1 an internal failure, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM: raised as
:class:`Terminated` in the main thread, so that a stage's cleanup runs as for Ctrl-C: its
renderer subprocess is killed with it, temporaries are removed; rerunning resumes).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from pipeline.errors import UserError
from pipeline.stages import STAGES


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (``error: PROG: ...``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} -h)\n")


class Terminated(BaseException):
    """The process got SIGTERM (a scheduler, ``kill PID``): unwinds like ``KeyboardInterrupt``."""


def _raise_terminated(signum: int, frame: object) -> NoReturn:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    """Parse ``STAGE [options]`` and run that stage; only the chosen stage's module is imported."""
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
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


def run_user_errors(work: Callable[[], int], error_file: Path | None = None) -> int:
    """Run ``work``; a :class:`UserError` becomes ``error: ...`` on stderr and exit code 2.

    With ``error_file`` the message goes into that file instead (how a parent stage that
    launched this process reports it, in its own one line).
    """
    try:
        return int(work())
    except UserError as e:
        if error_file is not None:
            try:
                Path(error_file).write_text(str(e) + "\n")
                return 2
            except OSError:
                pass
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("terminated", file=sys.stderr)
        return 143
