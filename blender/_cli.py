"""The command-line pattern shared by ``blender.*`` entry points (as in ``pipeline.cli``).

Exit codes: 0 success, 2 a user error (one line on stderr, nothing written), 1 an internal
failure, 130 interrupted.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from pipeline.errors import UserError


def run_user_errors(work: Callable[[], int]) -> int:
    """Run ``work`` and turn a :class:`UserError` into ``error: ...`` on stderr and exit code 2."""
    try:
        return int(work())
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
