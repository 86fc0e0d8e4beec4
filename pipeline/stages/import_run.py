"""The ``import`` stage: a recorded pose trajectory becomes a run (sensors simulated along it).

``python -m pipeline import (--tum FILE | --euroc DIR) [--run DIR] [--config FILE] [--seed N]
[--offset X Y Z] [--force]``

The poses (a TUM file: ``timestamp[s] tx ty tz qx qy qz qw``; a EuRoC sequence's ground truth
or motion capture, :mod:`pipeline.files.euroc`) are the body's in this project's world frame
(z up, the board's centre at the origin), shifted by ``--offset`` [m]. They are checked
(:func:`pipeline.pose_spline.check_poses`), splined and sampled on the 10 ms grid with the
configured sensors (:func:`pipeline.replay.replay`), and written as an ordinary run directory
(:func:`pipeline.stages.simulate.write_flight`), plus ``mav0/import.yaml``: the source, its
SHA-256, the source clock's time of the run's t = 0, and how much of the motion the vehicle
model could not fly (:attr:`pipeline.replay.Replay.infeasible`). ``render`` and ``evaluate``
then work on it as on any run. The run directory is written atomically, as ``simulate``
writes one.
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.config import Config
from pipeline.errors import InputError, OutputError
from pipeline.files import rundir
from pipeline.files.atomic import atomic_dir, write_text_atomic, write_yaml_atomic
from pipeline.files.euroc import read_euroc_poses
from pipeline.files.manifest import sha256_file
from pipeline.files.runconfig import resolve_config
from pipeline.files.tum import read_tum
from pipeline.pose_spline import check_poses, fit_pose_spline
from pipeline.replay import replay
from pipeline.stages.simulate import write_flight

log = logging.getLogger(__name__)

#: the lowest a pose may be [m]: the ground's top is a few mm below z = 0
MIN_HEIGHT_M = 0.0


@dataclass(frozen=True)
class ImportResult:
    run_dir: Path
    n_poses: int
    n_steps: int
    n_frames: int
    infeasible: float  # fraction of steps the vehicle model could not fly


def read_poses(tum: Path | None, euroc: Path | None) -> tuple[Path, str, np.ndarray, np.ndarray,
                                                             np.ndarray]:  # fmt: skip
    """(file, format, t [ns], p [m], q wxyz) of the one source given."""
    if tum is not None:
        t, p, q = read_tum(Path(tum))
        return Path(tum), "tum", t, p, q
    assert euroc is not None
    path, t, p, q = read_euroc_poses(Path(euroc))
    return path, "euroc", t, p, q


def import_run(
    cfg: Config, run_dir: Path, *, tum: Path | None = None, euroc: Path | None = None,
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0), force: bool = False,
) -> ImportResult:  # fmt: skip
    """Import the poses of ``tum`` or ``euroc`` (exactly one) as run ``run_dir``.

    Raises
    ------
    UserError
        No or two sources, a missing or malformed file, poses that cannot be splined, a pose
        below the ground, an existing run without ``force``, an unwritable location.
    """
    if (tum is None) == (euroc is None):
        raise InputError("give one source: --tum FILE or --euroc DIR")
    if not np.all(np.isfinite(offset_m)):
        raise InputError(f"--offset {' '.join(map(str, offset_m))}: not a finite offset [m]")
    source, kind, t_ns, p_W, q_WB = read_poses(tum, euroc)
    check_poses(t_ns, p_W, q_WB, source)
    p_W = p_W + np.asarray(offset_m, float)
    low = p_W[:, 2] < MIN_HEIGHT_M
    if np.any(low):
        k = int(np.argmax(low))
        raise InputError(
            f"{source}: pose {k + 1} is below the ground (z = {p_W[k, 2]:.3f} m after the offset):"
            " shift the trajectory with --offset"
        )
    run_dir = Path(run_dir)
    if run_dir.exists() and not force:
        raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
    spline = fit_pose_spline(t_ns, p_W, q_WB)
    if spline.duration_s < cfg.sim.dt_s:
        raise InputError(f"{source}: the poses span {spline.duration_s:.4f} s, under one step")
    with atomic_dir(run_dir) as tmp:
        rep = replay(cfg, spline)
        paths = rundir.RunPaths(tmp)
        write_flight(paths, cfg, rep.flight)
        write_yaml_atomic(paths.mav0 / "import.yaml", {
            "comment": "a recorded trajectory imported as this run (python -m pipeline import)",
            "source": source.name, "format": kind, "sha256": sha256_file(source),
            "n_poses": int(len(t_ns)), "source_t0_ns": int(t_ns[0]),
            "span_s": spline.duration_s, "offset_m": [float(x) for x in offset_m],
            "position_spline": "interpolating quintic B-spline (C4), not-a-knot",
            "attitude_spline": "cubic rotation spline (C2), scipy RotationSpline",
            "infeasible_fraction": rep.infeasible,
        })  # fmt: skip
    fl = rep.flight
    return ImportResult(run_dir, len(t_ns), fl.n_steps, len(fl.camera_t_ns), rep.infeasible)


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--tum", type=Path, help="a TUM file (timestamp[s] tx ty tz qx qy qz qw)")
    src.add_argument("--euroc", type=Path, help="a EuRoC sequence (its ground truth or mocap0)")
    p.add_argument("--run", type=Path, help="run directory to write (default runs/imported-NAME)")
    p.add_argument("--config", type=Path, help="YAML file overlaying configs/default.yaml")
    p.add_argument("--seed", type=int, help="run seed (overrides the config's)")
    p.add_argument("--offset", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "Z"), help="added to every position [m]")  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace an existing run directory")


def run_cli(args: argparse.Namespace) -> int:
    overrides = {"seed": args.seed} if args.seed is not None else None
    cfg = resolve_config(config_file=args.config, overrides=overrides).cfg
    source = args.tum if args.tum is not None else args.euroc
    run_dir = args.run or Path("runs") / f"imported-{Path(source).stem}"
    res = import_run(cfg, run_dir, tum=args.tum, euroc=args.euroc, offset_m=tuple(args.offset),
                     force=args.force)  # fmt: skip
    write_text_atomic(res.run_dir.parent / "LATEST", res.run_dir.name + "\n")
    if res.infeasible > 0.0:
        log.warning(
            "%s: the vehicle could not fly %.1f %% of the steps (motor forces out of range or a "
            "sideways force; the IMU records the motion all the same)", res.run_dir,
            100.0 * res.infeasible,
        )  # fmt: skip
    print(f"{res.run_dir}: {res.n_steps} steps, {res.n_frames} frame timestamps "
          f"(imported: {res.n_poses} poses)")  # fmt: skip
    return 0
