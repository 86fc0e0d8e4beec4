"""The pattern of every entry point, ``python -m pipeline`` and ``python -m blender.*``.

Exit codes: 0 success, 2 a user error (one line ``error: ...`` on stderr, nothing written),
1 an internal failure, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM, raised as
:class:`Terminated` by :func:`raise_terminated`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from pipeline.errors import UserError


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line (``error: PROG: ...``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} -h)\n")


class Terminated(BaseException):
    """The process got SIGTERM (a scheduler, ``kill PID``): unwinds like ``KeyboardInterrupt``."""


def raise_terminated(signum: int, frame: object) -> NoReturn:
    """A SIGTERM handler: raise :class:`Terminated` where the main thread is."""
    raise Terminated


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
