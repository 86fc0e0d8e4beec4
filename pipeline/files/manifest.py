"""A dataset's ``manifest.yaml``: provenance, seeds, and every content file with its SHA-256.

Written last by the dataset stage (docs/datasets.md "Layout"), so a dataset with a manifest is
complete; the files it hashes are :func:`dataset_files`. The render log (``logs/*.csv``: wall
times and memory, different on every run) is listed by name, not hashed, so the manifest of a
rerun with the same seeds holds the same bytes.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from pipeline.files.atomic import write_yaml_atomic
from pipeline.files.provenance import provenance
from pipeline.files.rundir import RunPaths, read_cam_index


def sha256_file(path: Path) -> str:
    """The SHA-256 of the file at ``path`` (hex), read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def dataset_files(out: Path) -> list[Path]:
    """The dataset's content files (what the manifest hashes), sorted: ``dataset.yaml`` and
    everything under ``flights/`` except temporaries (``.tmp-*``, ``.old-*``) and hidden files."""
    files = [out / "dataset.yaml"]
    for root, dirs, names in os.walk(out / "flights"):
        dirs[:] = sorted(d for d in dirs if not d.startswith((".tmp-", ".old-")))
        files += [Path(root) / n for n in sorted(names) if not n.startswith((".tmp-", "."))]
    return sorted(files)


def write_manifest(out: Path, record: dict[str, Any]) -> Path:
    """Write ``out/manifest.yaml`` and return its path.

    Parameters
    ----------
    out : Path
        The dataset directory.
    record : dict
        The dataset record (what ``dataset.yaml`` holds): ``dataset_file`` (the dataset file's
        content), ``preset`` and ``flights`` (each flight's name, seed, trajectory, variety
        and config hash).

    Returns
    -------
    Path
        ``out/manifest.yaml``: the dataset seed, the preset, the flights (with their frame
        counts), provenance, every content file's path, size and SHA-256, and the logs' names.
    """
    files = [{"path": p.relative_to(out).as_posix(), "size": p.stat().st_size,
              "sha256": sha256_file(p)} for p in dataset_files(out)]  # fmt: skip
    logs = [p.relative_to(out).as_posix() for p in sorted((out / "logs").glob("*.csv"))]
    doc = {
        "dataset_seed": record["dataset_file"].get("dataset", {}).get("seed", 0),
        "preset": record["preset"],
        "flights": [
            {**f, "frames": len(read_cam_index(RunPaths(out / "flights" / f["name"]).cam)[0])}
            for f in record["flights"]
        ],  # fmt: skip
        "provenance": provenance(),
        "files": files,
        "logs": logs,  # timings and memory: they differ from run to run, so are not hashed
    }
    path = out / "manifest.yaml"
    write_yaml_atomic(path, doc)
    return path
