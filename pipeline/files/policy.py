"""The policy file (``.npz``): read, check and serialise a :class:`NumpyPolicy`.

The arrays' format and their checks are :mod:`pipeline.controllers.ppo`'s (a pure layer); this
module does the file IO: the configured policy's path, reading it, and its bytes for an atomic
writer.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pipeline.config import REPO_ROOT, ControllerConfig
from pipeline.controllers.ppo import NumpyPolicy, policy_from_arrays
from pipeline.errors import PolicyError


def policy_path(cfg: ControllerConfig) -> Path:
    """Absolute path of the configured policy file (relative paths: from the repository root)."""
    path = Path(cfg.ppo_policy)
    return path if path.is_absolute() else REPO_ROOT / path


def read_policy(path: Path) -> NumpyPolicy:
    """Read and check a policy file.

    Raises
    ------
    PolicyError
        Missing or unreadable file, wrong format version, missing keys or inconsistent shapes;
        the one-line message names the file.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k]) for k in z.files}
    except FileNotFoundError:
        raise PolicyError(f"{path}: policy file not found (train one with `make train`)") from None
    except Exception as e:  # noqa: BLE001 - a corrupt archive raises many kinds
        raise PolicyError(f"{path}: not a readable policy file ({type(e).__name__})") from None
    return policy_from_arrays(data, str(path))


def flight_policy(cfg: ControllerConfig) -> NumpyPolicy | None:
    """The policy a flight of ``cfg`` needs: the configured file's for ``kind: ppo``, else None.

    Raises
    ------
    PolicyError
        As :func:`read_policy`.
    """
    return read_policy(policy_path(cfg)) if cfg.kind == "ppo" else None


def policy_npz_bytes(policy: NumpyPolicy) -> bytes:
    """The policy file's content (:meth:`NumpyPolicy.to_arrays`); write it atomically."""
    buf = io.BytesIO()
    np.savez(buf, **policy.to_arrays())
    return buf.getvalue()
