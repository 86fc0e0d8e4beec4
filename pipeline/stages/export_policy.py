"""The ``export-policy`` stage: put a trained policy into the package, saying what it replaces.

``python -m pipeline export-policy --from RUN/policy.npz [--to FILE] [--config FILE]``

``make train`` writes its policy only under ``runs/``; this explicit step copies one policy file
(and its record ``policy.yaml`` beside it) onto ``--to`` (default: the configured
``controller.ppo_policy``, the package's ``pipeline/controllers/ppo_policy.npz``). The policy is
checked first (format, shapes, finite weights, trained for this config's vehicle); the copy is
atomic; the message names the file replaced with both SHA-256 prefixes and validation results.
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

from pipeline.config import REPO_ROOT
from pipeline.controllers.ppo import check_policy_vehicle
from pipeline.dynamics import make_vehicle
from pipeline.errors import InputError
from pipeline.files.atomic import write_bytes_atomic
from pipeline.files.policy import policy_path, read_policy
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import read_record


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12] if path.is_file() else "none"


def _validation(record: Path) -> str:
    """The validation summary of a policy record (``policy.yaml``), or ``unknown``."""
    data = read_record(record)
    summary = data.get("validation") if data is not None else None
    return str(summary) if summary else "unknown"


def shown(path: Path) -> str:
    """``path`` relative to the repository when inside it (no machine paths in messages)."""
    path = Path(path).resolve()
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)


def export_policy(source: Path, target: Path, vehicle_config_file: Path | None = None) -> str:
    """Copy policy ``source`` (+ its ``.yaml`` record) onto ``target``; returns the message.

    Raises
    ------
    PolicyError
        ``source`` is not a valid policy, or not one for this config's vehicle.
    InputError
        ``source`` and ``target`` are the same file.
    """
    source, target = Path(source), Path(target)
    cfg = resolve_config(config_file=vehicle_config_file).cfg
    policy = read_policy(source)
    check_policy_vehicle(source, policy, make_vehicle(cfg.vehicle))
    if target.exists() and source.resolve() == target.resolve():
        raise InputError(f"{source}: is already the target policy file")
    record_src, record_dst = source.with_suffix(".yaml"), target.with_suffix(".yaml")
    old = f"{shown(target)} (sha256 {_sha(target)}, validation {_validation(record_dst)})"
    new = f"{shown(source)} (sha256 {_sha(source)}, validation {_validation(record_src)})"
    if record_src.is_file():
        write_bytes_atomic(record_dst, record_src.read_bytes())
    write_bytes_atomic(target, source.read_bytes())
    return f"replaced {old}\n    with {new}"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--from", dest="source", required=True, type=Path,
                   help="trained policy file (e.g. runs/train/ppo-seed0/policy.npz)")  # fmt: skip
    p.add_argument("--to", type=Path, help="policy file to replace (default controller.ppo_policy)")
    p.add_argument("--config", type=Path, help="YAML overlaying configs/default.yaml (vehicle)")


def run_cli(args: argparse.Namespace) -> int:
    cfg = resolve_config(config_file=args.config).cfg
    target = args.to or policy_path(cfg.controller)
    print(export_policy(args.source, target, args.config))
    return 0
