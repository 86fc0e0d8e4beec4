"""What to record next to every output: package versions and the code revision."""

from __future__ import annotations

import hashlib
import importlib.metadata
import platform
import subprocess
from typing import Any

from pipeline.config import REPO_ROOT

PACKAGES = (
    "numpy", "scipy", "opencv-contrib-python-headless", "bpy", "OpenEXR", "torch",
    "stable-baselines3", "gymnasium", "PyYAML",
)  # fmt: skip


def package_versions() -> dict[str, str]:
    """Installed versions of the packages that shape outputs ('absent' if not installed)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def code_revision() -> str:
    """``git describe``-like revision of the checkout, ``+dirty`` if it has local changes."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT, capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")


def code_changes_digest() -> str:
    """SHA-256 (16 hex digits) of the checkout's uncommitted changes to tracked files (``git
    diff HEAD``; empty text when clean): what ``+dirty`` does not say, for a stage that resumes
    only work made by the same code."""
    try:
        diff = subprocess.run(["git", "diff", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                              check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return hashlib.sha256(diff).hexdigest()[:16]


def provenance() -> dict[str, Any]:
    """Versions and revision, for the ``provenance`` block of output metadata."""
    return {"code_revision": code_revision(), "packages": package_versions()}
