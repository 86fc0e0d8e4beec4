"""The quick paper reproduction's numbers, flattened for an exact comparison (test_profiles.py).

``tests/data/paper_quick_reference.json`` was written by :func:`snapshot` from the code before
the realistic-flight profile existed (commit 924e0e6, default config = the paper's conditions);
the paper profile must reproduce it: the flights' files to the byte (the IMU's through its
metrics: its last printed digit can differ between CPUs), the numbers to 1e-12 relative.
Synthetic vision only: on rendered frames the ekf's vision covariance changed on purpose (no
tuned model term; configs/paper.yaml says so).

The ``ekf``'s own numbers moved on purpose on 2026-12-22 (the honest filter: the synthetic
poses' covariance is the σ they were drawn with, no longer the fixed 3 mm / 2 mrad): they are
compared with ``tests/data/paper_quick_ekf_reference.json``, written by :func:`snapshot` at
that change (:func:`is_ekf` says which keys); every other number still with 924e0e6's.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

#: the quick reproduction: one short episode of each kind (overlaid on the paper profile)
QUICK = {
    "estimators": {"evaluation": {"paper_hover_episodes": 1, "paper_random_episodes": 1}},
    "trajectories": {"hover": {"duration_s": 4.0}, "random": {"duration_s": 4.0}},
}
#: the sensor and truth files whose bytes the paper profile keeps
RUN_FILES = ("state_groundtruth_estimate0", "imu0", "mag0", "gps0", "cam0")
_SKIP = ("timing", "seconds", "ms_per_step")


def flatten(doc: Any, prefix: str = "") -> dict[str, float | int | str]:
    """Every number and string of ``doc`` by dotted key, timing entries left out."""
    out: dict[str, float | int | str] = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if any(s in k for s in _SKIP) or k.endswith("_ms"):
                continue
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.update(flatten(v, f"{prefix}{i}."))
    elif isinstance(doc, (int, float, str)) and not isinstance(doc, bool):
        out[prefix.rstrip(".")] = doc
    return out


def is_ekf(key: str) -> bool:
    """A flattened key of the ``ekf``'s own scores (an episode's ``ekf.…`` or a table's
    ``<traj>.methods.ekf.…``; not ``gps_ekf``)."""
    return key.startswith("ekf.") or ".methods.ekf." in key


def only(doc: dict[str, Any], keep: Any) -> dict[str, Any]:
    """The snapshot ``doc`` with the numbers whose key passes ``keep`` (files kept)."""
    return {
        "episodes": {
            n: {"methods": {k: v for k, v in e["methods"].items() if keep(k)}, "files": e["files"]}
            for n, e in doc["episodes"].items()
        },
        "tables": {k: v for k, v in doc["tables"].items() if keep(k)},
    }


def snapshot(paper_dir: Path) -> dict[str, Any]:
    """Scores and file hashes of a quick ``paper`` output directory."""
    episodes = {}
    for run in sorted(p for p in paper_dir.iterdir() if p.is_dir()):
        doc = json.loads((run / "metrics.json").read_text())
        files = {
            f: hashlib.sha256((run / "mav0" / f / "data.csv").read_bytes()).hexdigest()
            for f in RUN_FILES
        }
        episodes[run.name] = {"methods": flatten(doc["methods"]), "files": files}
    tables = json.loads((paper_dir / "metrics.json").read_text())["tables"]
    return {"episodes": episodes, "tables": flatten(tables)}
