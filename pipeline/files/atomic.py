"""Atomic files and directory swaps: the one way this project writes outputs.

A crash or kill at any moment leaves either the old output or the complete new one, never a
partial one under the final name. Temporaries sit beside their target (same file system, so the
final ``os.replace``/``rename`` is atomic) and start with ``.tmp-``; a directory being replaced
is first moved aside under ``.old-``. Directory temporaries carry their process id, so a later
run deletes what a killed one left (:func:`remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from pipeline.errors import InputError, OutputError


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
    except OutputError as e:  # a writer's own error: name the output, not the temporary
        raise OutputError(str(e).replace(str(tmp), str(path))) from None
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


def yaml_text(data: Any) -> str:
    """``data`` as the YAML :func:`write_yaml_atomic` writes (keys in insertion order)."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def write_yaml_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as YAML (keys in insertion order) atomically."""
    write_text_atomic(path, yaml_text(data))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(final: Path) -> list[Path]:
    """Delete the ``.tmp-<name>-<pid>-*`` and ``.old-<name>-<pid>-*`` directories beside
    ``final`` whose process is gone (a killed run's leftovers); the ones deleted."""
    final = Path(final)
    gone: list[Path] = []
    if not final.parent.is_dir():
        return gone
    for kind in (".tmp-", ".old-"):
        for p in final.parent.glob(f"{kind}{final.name}-*-*"):
            m = re.fullmatch(r"(\d+)-[^-]+", p.name[len(kind) + len(final.name) + 1 :])
            if p.is_dir() and m and not _pid_alive(int(m.group(1))):
                shutil.rmtree(p, ignore_errors=True)
                gone.append(p)
    return gone


def temporary_dir_beside(final: Path) -> Path:
    """A fresh ``.tmp-<name>-<pid>-*`` directory beside ``final`` (OutputError if impossible);
    the leftovers of killed processes beside it are deleted first."""
    final = Path(final)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(final)
        return Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-{os.getpid()}-", dir=final.parent))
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
            prefix = f".old-{final.name}-{os.getpid()}-"
            old = Path(tempfile.mkdtemp(prefix=prefix, dir=final.parent))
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
        try:
            yield tmp
        except OutputError as e:  # name the output the user asked for, not the temporary
            raise OutputError(str(e).replace(str(tmp), str(final))) from None
        swap_directory(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


@contextlib.contextmanager
def exclusive_lock(lock_path: Path, busy: str) -> Iterator[None]:
    """Hold an exclusive, non-blocking ``flock`` on ``lock_path`` (created if needed).

    Raises
    ------
    OutputError
        The lock file cannot be created.
    InputError
        Another process holds the lock (``busy`` is the message).
    """
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise OutputError(f"{Path(lock_path).parent}: cannot write: {e.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(busy) from None
        yield
    finally:
        os.close(fd)
