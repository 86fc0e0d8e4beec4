"""The command-line pattern shared by ``blender.*`` entry points (``pipeline.entry``).

Exit codes: 0 success, 2 a user error (one line on stderr, nothing written), 1 an internal
failure, 130 interrupted.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

from pipeline.entry import OneLineParser, run_user_errors

__all__ = ["OneLineParser", "native_output_silenced", "run_user_errors"]


@contextlib.contextmanager
def native_output_silenced(*, stderr: bool = False) -> Iterator[None]:
    """Silence what Blender's C code prints (file descriptor 1, and 2 if ``stderr``).

    Blender logs every render tile and file read; the project's own messages go through Python
    (tqdm and ``error: ...`` lines on stderr) outside this block.
    """
    fds = (1, 2) if stderr else (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)
        os.close(devnull)
