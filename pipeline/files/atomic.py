"""Atomic files and directory swaps: the one way this project writes outputs.

A crash or kill at any moment leaves either the old output or the complete new one, never a
partial one under the final name. Temporaries sit beside their target (same file system, so the
final ``os.replace``/``rename`` is atomic) and start with ``.tmp-``; a directory being replaced
is first moved aside under ``.old-``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from pipeline.errors import OutputError


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    Raises
    ------
    OutputError
        The folder of ``path`` cannot be created or written (the message names it).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent)
    except OSError as e:
        raise OutputError(f"{path.parent}: cannot write output: {e.strerror}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as e:
        raise OutputError(f"{path}: cannot write: {e.strerror}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_yaml_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as YAML (keys in insertion order) atomically."""
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))


def temporary_dir_beside(final: Path) -> Path:
    """A fresh ``.tmp-<name>-*`` directory beside ``final`` (OutputError if impossible)."""
    final = Path(final)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-", dir=final.parent))
    except OSError as e:
        raise OutputError(f"{final.parent}: cannot create {final.name}: {e.strerror}") from None


def swap_directory(tmp: Path, final: Path) -> None:
    """Move the complete directory ``tmp`` onto ``final``, replacing what was there.

    The old ``final`` is moved aside first and deleted only after ``tmp`` took its place, so a
    kill leaves either the old or the new directory under ``final`` (and, at worst, an
    ``.old-*`` leftover beside it).
    """
    final = Path(final)
    try:
        if final.exists():
            old = Path(tempfile.mkdtemp(prefix=f".old-{final.name}-", dir=final.parent))
            final.rename(old / final.name)
            Path(tmp).rename(final)
            shutil.rmtree(old)
        else:
            Path(tmp).rename(final)
    except OSError as e:
        raise OutputError(f"{final}: cannot write: {e.strerror}") from None


@contextlib.contextmanager
def atomic_dir(final: Path) -> Iterator[Path]:
    """Yield a temporary directory; swap it onto ``final`` only if the block succeeds."""
    tmp = temporary_dir_beside(final)
    try:
        yield tmp
        swap_directory(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
