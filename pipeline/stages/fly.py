"""The ``fly`` stage: a rendered run, its frames rendered by Cycles as the vehicle flies.

``python -m pipeline fly --traj NAME --run DIR [--config FILE] [--seed N] [--duration S]
[--feedback truth|estimate|vision] [--vision frames|synthetic] [--preset NAME]
[--calibration FILE] [--calib-cache DIR] [--threads N] [--force] [--no-progress]``

With ``controller.feedback: truth`` or ``estimate`` it is ``simulate`` and then ``render`` (the
flight does not depend on its frames). With ``vision`` the loop is closed
(:func:`pipeline.flight.fly` with a :class:`~pipeline.flight.VisionLink`): when the simulation
reaches the end of a frame's exposure, this stage writes the flight so far as a run's render
inputs, one long-lived render server (:class:`~pipeline.stages.render_worker.RenderWorker`, the
dataset's) renders that frame with its exposure and read-out keys and develops it with the
sensor model, :class:`~pipeline.stages.detect.BoardTracker` detects the board and solves PnP,
and the pose with its covariance (:func:`pipeline.estimators.runner.pose_noise`) joins the
onboard ``ekf``'s buffer at its stamp, to be applied ``vision.latency_ms`` after it.

- **Calibration**: the onboard filter uses the camera's calibration (``--calibration``, else
  the calibrate stage's, cached: rendered once per camera and preset), its σ as consider
  states, as ``detect`` and ``evaluate`` on the finished run do.
- **The run is an ordinary one**: every frame is the bytes ``pipeline render`` gives the
  recorded flight (its plan only reads the rows before the frame's last key; a test renders
  both), so ``evaluate``, sweeps and exports read it unchanged. Beside the usual files:
  ``mav0/onboard0`` (the filter the vehicle flew on, the poses it was given in ``poses.csv``),
  ``mav0/cam0/loop.csv`` (each frame's cost) and ``fly.yaml`` (the loop's record: costs,
  real-time factor, the filter's update counts).
- **Resume**: the run is built in ``DIR.partial`` and moved onto ``DIR`` at the end. A killed
  flight leaves its frames there; a rerun with the same config flies again from t = 0 (the
  simulation is deterministic and cheap) and takes the frames already on disk instead of
  rendering them, so it ends with the bytes an uninterrupted flight gives.
- Frames whose exposure ends after the flight are rendered after it (they reach no filter).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pipeline.config import Config, config_from_layers, config_to_dict
from pipeline.configio import to_plain
from pipeline.errors import ConfigError, InputError, OutputError
from pipeline.estimators.ekf_model import EkfModel, ekf_model
from pipeline.estimators.runner import considered_intrinsics
from pipeline.files import rundir
from pipeline.files.atomic import (
    atomic_dir,
    exclusive_lock,
    swap_directory,
    write_bytes_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from pipeline.files.calibration_file import DEFAULT_CACHE, CameraCalibration, read_calibration
from pipeline.files.policy import flight_policy
from pipeline.files.provenance import code_changes_digest
from pipeline.files.renderplan import (
    exposure_end_s,
    render_preset,
)
from pipeline.files.runconfig import RunBlock, resolve_config, run_config_text
from pipeline.files.visionfiles import write_poses
from pipeline.files.world import DEFAULT_WORLD
from pipeline.flight import Flight, VisionLink, check_latency, fly, frame_ready_steps
from pipeline.stages.calibrate import calibrate
from pipeline.stages.common import launch_renderer, scene_for
from pipeline.stages.develop import develop_run, record_developed
from pipeline.stages.loop_cameras import LoopCamera, SyntheticCamera
from pipeline.stages.render_worker import FlightOrder, RenderWorker, WorldFile
from pipeline.stages.simulate import (
    add_flight_arguments,
    simulate,
    with_duration,
    write_flight,
)

log = logging.getLogger(__name__)

#: the render server is restarted after this many frames (Blender's memory stays flat)
RECYCLE_FRAMES = 500

LOOP_HEADER = (
    "#timestamp [ns]", "found []", "render [s]", "develop_io [s]", "detect [ms]", "pnp [ms]",
    "covariance [ms]", "resumed []",
)  # fmt: skip


@dataclass(frozen=True)
class FlyResult:
    """What ``fly`` made."""

    run_dir: Path
    n_steps: int
    n_frames: int
    n_found: int  # frames whose pose reached the filter (vision feedback), else 0
    n_resumed: int  # frames taken from an interrupted flight's folder
    realtime_factor: float  # simulated seconds per wall second (NaN without vision feedback)


def fly_synthetic(
    cfg: Config, traj_name: str, run_dir: Path, *, duration_s: float | None = None,
    preset: str | None = None, force: bool = False,
) -> FlyResult:  # fmt: skip
    """A vision-feedback flight on :class:`SyntheticCamera` written as a run (no frames: the
    loop's poses in ``mav0/onboard0/poses.csv``), atomically (seconds: nothing to resume)."""
    if duration_s is not None:
        cfg = with_duration(cfg, traj_name, duration_s)
    if preset is not None:  # the camera's size and exposure: the preset's
        cfg = config_from_layers([(config_to_dict(cfg), "config"),
                                  ({"render": {"preset": preset}}, "--preset")])  # fmt: skip
    name, settings = render_preset(cfg)
    ready = frame_ready_steps(exposure_end_s(cfg, settings), cfg.sim.dt_s)
    camera = SyntheticCamera(cfg)
    model = ekf_model(cfg, True, None, camera.k_cov)
    check_latency(model, ready)
    run_dir = Path(run_dir)
    if run_dir.exists() and not force:
        raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
    with atomic_dir(run_dir) as tmp:
        t0 = time.perf_counter()
        flight = fly(cfg, traj_name, policy=flight_policy(cfg.controller), progress=False,
                     vision=VisionLink(model, ready, camera))  # fmt: skip
        wall_s = time.perf_counter() - t0
        paths = rundir.RunPaths(tmp)
        write_flight(paths, cfg, flight)
        write_poses(paths.onboard.with_name("poses.csv"), camera.poses)
        counts = flight.onboard.counts if flight.onboard is not None else None
        write_yaml_atomic(tmp / "fly.yaml", {
            "comment": "controller.feedback: vision on synthetic poses (--vision synthetic): "
            f"truth + noise at {settings.width_px} px ({name}), nothing rendered",
            "vision": "synthetic", "ready_steps": ready,
            "latency_steps": model.vision_latency_steps,
            "frames_found": int(sum(r.found for r in camera.poses)),
            "filter_updates": None if counts is None else dataclasses.asdict(counts),
        })  # fmt: skip
    n_found = sum(r.found for r in camera.poses)
    return FlyResult(run_dir, flight.n_steps, len(flight.camera_t_ns), n_found, 0,
                     flight.duration_s / wall_s)  # fmt: skip


def fly_run(
    cfg: Config, traj_name: str, run_dir: Path, *, duration_s: float | None = None,
    preset: str | None = None, calibration: Path | None = None,
    cache_dir: Path = DEFAULT_CACHE, threads: int | None = None, force: bool = False,
    progress: bool = True,
) -> FlyResult:  # fmt: skip
    """Fly trajectory ``traj_name`` of ``cfg`` and render its frames (module docstring).

    Raises
    ------
    UserError
        Unknown trajectory or preset, a latency shorter than the frames need, an existing run
        without ``force``, a failed render or calibration, a flight that diverged.
    """
    if duration_s is not None:
        cfg = with_duration(cfg, traj_name, duration_s)
    block = run_block(cfg, traj_name)
    n, n_frames = block.n_steps, block.n_frames
    preset_name, _ = render_preset(cfg, preset)
    run_dir = Path(run_dir)
    if cfg.controller.feedback != "vision":  # the flight does not depend on its frames
        config = run_config_text(block, cfg).encode()
        same = run_dir.is_dir() and config == _read_or_none(rundir.RunPaths(run_dir).config)
        if not same:  # else the run is simulated already: its render resumes
            if run_dir.exists() and not force:
                raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
            simulate(cfg, traj_name, run_dir, force=force, progress=progress)
        launch_renderer(run_dir, preset_name, threads=threads, progress=progress)
        if cfg.imaging.enabled:
            develop_run(run_dir, progress=progress)
        return FlyResult(run_dir, n, n_frames, 0, 0, float("nan"))
    if run_dir.exists() and not force:  # (with --force, one flown with the same inputs is kept)
        raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
    plan = plan_vision_flight(cfg, traj_name, preset_name)  # before anything is rendered
    if calibration is None:
        calibration, _ = calibrate(cfg, preset_name, cache_dir=cache_dir)
    scene = scene_for(cfg, run_dir.parent / "worlds") or DEFAULT_WORLD
    world = WorldFile(scene.stem, scene.read_bytes())
    return fly_vision(plan, run_dir, Path(calibration), str(calibration), world, threads=threads,
                      progress=progress)  # fmt: skip


@dataclass(frozen=True)
class VisionPlan:
    """A closed-loop flight, checked before anything is rendered."""

    cfg: Config
    traj_name: str
    block: RunBlock  # config.yaml's run block
    preset_name: str
    ready_steps: int  # steps from a frame's stamp to the end of its last exposure key


def plan_vision_flight(cfg: Config, traj_name: str, preset: str | None) -> VisionPlan:
    """Check a ``controller.feedback: vision`` flight of ``cfg`` (its duration applied).

    Raises
    ------
    ConfigError
        Unknown trajectory or preset, a flow pass, a latency shorter than the frames need.
    """
    block = run_block(cfg, traj_name)
    preset_name, preset_cfg = render_preset(cfg, preset)
    if preset_cfg.flow:
        raise ConfigError(
            f"render.presets.{preset_name}.flow with controller.feedback: vision: a frame's "
            "flow to the next frame is not known when the frame is rendered (render the "
            "flow with `pipeline render` of the finished run's copy)"
        )
    ready = frame_ready_steps(exposure_end_s(cfg, preset_cfg), cfg.sim.dt_s)
    check_latency(ekf_model(cfg, True, preset_cfg.width_px), ready)
    return VisionPlan(cfg, traj_name, block, preset_name, ready)


def run_block(cfg: Config, traj_name: str) -> RunBlock:
    """config.yaml's run block of a flight of ``traj_name`` (ConfigError if unknown)."""
    traj = cfg.trajectory(traj_name)
    n = int(round(traj.duration_s / cfg.sim.dt_s)) + 1
    n_frames = len(range(0, n, cfg.sim.camera_every_n_steps))
    return RunBlock(traj_name, (n - 1) * cfg.sim.dt_ns / 1e9, cfg.seed, n, n_frames)


def fly_vision(
    plan: VisionPlan, run_dir: Path, calibration: Path, calibration_name: str, world: WorldFile,
    *, worker: RenderWorker | None = None, threads: int | None = None, progress: bool = True,
) -> FlyResult:  # fmt: skip
    """Fly ``plan`` in the loop into ``run_dir`` (built in ``DIR.partial``, resumed; kept if it
    was flown with the same inputs), rendering through ``worker`` (default: a new one, closed
    at the end) from ``world``, the onboard filter on ``calibration`` (recorded in fly.yaml as
    ``calibration_name``).

    Raises
    ------
    UserError
        A calibration of another size, a failed render, a flight that diverged, another fly
        building the run.
    """
    cfg, block, preset_name = plan.cfg, plan.block, plan.preset_name
    preset_cfg = cfg.preset(preset_name)
    width = preset_cfg.width_px
    cal = read_calibration(calibration, cfg.vision.calibration.distortion)
    if (cal.width_px, cal.height_px) != (width, preset_cfg.height_px):
        raise InputError(
            f"{calibration_name}: calibrated at {cal.width_px}x{cal.height_px}, the "
            f"{preset_name} preset renders {width}x{preset_cfg.height_px}"
        )
    model = ekf_model(
        cfg, True, width, considered_intrinsics(cfg, cal.K_cov_px2, (width, cal.height_px))
    )
    work = run_dir.with_name(run_dir.name + ".partial")
    stamp = {  # what the frames depend on beyond config.yaml
        "preset": {"name": preset_name, "settings": to_plain(preset_cfg)},
        "calibration_sha256": hashlib.sha256(Path(calibration).read_bytes()).hexdigest(),
        "world": world.key, "code_changes": code_changes_digest(),
    }  # fmt: skip
    n, n_frames = block.n_steps, block.n_frames
    try:
        run_dir.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{run_dir.parent}: cannot create: {e.strerror}") from None
    with exclusive_lock(run_dir.with_name(f".{run_dir.name}.lock"),
                        f"{run_dir}: another fly is building this run"):  # fmt: skip
        done = rundir.read_record(run_dir / "fly.yaml") if run_dir.is_dir() else None
        if (done is not None and done.get("inputs") == stamp
                and _read_or_none(rundir.RunPaths(run_dir).config)
                == run_config_text(block, cfg).encode()):  # fmt: skip
            log.info("%s: already flown with these inputs", run_dir)  # (--force or not)
            return FlyResult(run_dir, n, n_frames, int(done.get("frames_found", 0)), n_frames,
                             float("nan"))  # fmt: skip
        _start_partial(work, block, cfg, stamp)
        how = VisionLinkInputs(model, plan.ready_steps, preset_name, calibration_name, cal,
                               n_frames, threads, progress, stamp)  # fmt: skip
        return _fly_vision(cfg, plan.traj_name, run_dir, work, world, how, worker)


def fly_order(worker: RenderWorker, order: FlightOrder) -> Path:
    """A dataset's closed-loop flight flown by ``worker`` (its own render server, threads and
    scratch directory): the run directory ``<scratch>/flights/<name>``, with the calibration
    the onboard filter used as ``calibration.yaml`` beside ``mav0/``."""
    plan = plan_vision_flight(order.cfg, order.trajectory, order.preset)
    digest = hashlib.sha256(order.calibration).hexdigest()
    calibration = worker.scratch / "calibrations" / f"{digest}.yaml"
    write_bytes_atomic(calibration, order.calibration)
    root = worker.scratch / "flights" / order.name
    shutil.rmtree(root, ignore_errors=True)
    fly_vision(plan, root, calibration, "calibration.yaml", order.world, worker=worker,
               threads=worker.threads, progress=False)  # fmt: skip
    write_bytes_atomic(root / "calibration.yaml", order.calibration)
    return root


@dataclass(frozen=True)
class VisionLinkInputs:
    """What the closed loop is set up with."""

    model: EkfModel
    ready_steps: int
    preset_name: str
    calibration: str  # the calibration file, as fly.yaml names it
    intrinsics: CameraCalibration  # the calibration, read
    n_frames: int
    threads: int | None
    progress: bool
    stamp: dict[str, Any]  # what the frames depend on beyond config.yaml


def _fly_vision(
    cfg: Config, traj_name: str, run_dir: Path, work: Path, world: WorldFile,
    how: VisionLinkInputs, worker: RenderWorker | None,
) -> FlyResult:  # fmt: skip
    """The closed-loop flight in ``work``, moved onto ``run_dir`` when complete."""
    paths = rundir.RunPaths(work)
    preset_name, model, ready, n_frames = how.preset_name, how.model, how.ready_steps, how.n_frames
    own = worker is None
    if worker is None:
        worker = RenderWorker(how.threads or 0, RECYCLE_FRAMES)
    bar = tqdm(total=n_frames, desc=f"fly {traj_name} ({preset_name})", unit="frame",
               disable=not how.progress)  # fmt: skip
    try:
        camera = LoopCamera(cfg, work, run_dir.name, preset_name, how.intrinsics, worker, world,
                            bar, considered=model.considers)  # fmt: skip
        link = VisionLink(model, ready, camera)
        clock: dict[str, float] = {}
        t0 = time.perf_counter()
        flight = fly(cfg, traj_name, policy=flight_policy(cfg.controller), progress=False,
                     vision=link, clock=clock)  # fmt: skip
        wall_s = time.perf_counter() - t0
        for j in range(n_frames):  # the frames whose exposure ends after the flight
            if int(flight.camera_t_ns[j]) not in camera.costs:
                camera.render(j, flight)
    finally:
        bar.close()
        if own:
            worker.close()
    write_flight(paths, cfg, flight)
    if cfg.imaging.enabled:
        record_developed(paths, cfg, cfg.seed, [int(t) for t in flight.camera_t_ns])
    write_poses(paths.onboard.with_name("poses.csv"), camera.poses)
    _write_loop_records(paths, flight, camera, clock, wall_s, how)
    (work / STAMP).unlink()
    swap_directory(work, run_dir)
    n_resumed = sum(c.resumed for c in camera.costs.values())
    return FlyResult(run_dir, flight.n_steps, n_frames, sum(r.found for r in camera.poses),
                     n_resumed, flight.duration_s / wall_s)  # fmt: skip


def _read_or_none(path: Path) -> bytes | None:
    return path.read_bytes() if path.is_file() else None


#: the partial folder's record of what its frames depend on beyond config.yaml
STAMP = ".fly-stamp.yaml"


def _start_partial(work: Path, block: RunBlock, cfg: Config, stamp: dict[str, Any]) -> None:
    """The folder the flight is built in: an interrupted flight's of the same config, preset,
    calibration, world and code is kept, its frames reused (its temporaries deleted); anything
    else there is replaced."""
    new = run_config_text(block, cfg).encode()
    old = rundir.RunPaths(work).config
    same = _read_or_none(old) == new and rundir.read_record(work / STAMP) == stamp
    if work.exists() and not same:
        log.info("%s: from another config, preset, calibration or code: started again", work)
        shutil.rmtree(work)
    elif work.exists():
        log.info("%s: resuming an interrupted flight", work)
        for stale in work.rglob(".tmp-*"):  # a killed write's temporary
            if stale.is_file():
                stale.unlink()
    work.mkdir(parents=True, exist_ok=True)
    write_yaml_atomic(work / STAMP, stamp)
    write_bytes_atomic(old, new)


def _write_loop_records(
    paths: rundir.RunPaths, flight: Flight, camera: LoopCamera, clock: dict[str, float],
    wall_s: float, how: VisionLinkInputs,
) -> None:  # fmt: skip
    """``mav0/cam0/loop.csv`` (each frame's cost) and ``fly.yaml`` (the loop's record)."""
    t = np.array(sorted(camera.costs), dtype=np.int64)
    c = [camera.costs[int(x)] for x in t]
    values = np.array([[x.found, x.render_s, x.develop_io_s, x.detect_ms, x.pnp_ms,
                        x.covariance_ms, x.resumed] for x in c], dtype=float)  # fmt: skip
    rundir.write_csv_atomic(paths.cam.with_name("loop.csv"), LOOP_HEADER, t, values)
    n = len(c)
    fresh = [x for x in c if not x.resumed]

    def mean(xs: list[float], scale: float = 1.0) -> float | None:
        xs = [v for v in xs if np.isfinite(v)]
        return round(float(np.mean(xs)) * scale, 4) if xs else None

    counts = flight.onboard.counts if flight.onboard is not None else None
    write_yaml_atomic(paths.root / "fly.yaml", {
        "comment": "controller.feedback: vision: the frames were rendered as the vehicle flew",
        "inputs": how.stamp,
        "preset": how.preset_name,
        "calibration": how.calibration,
        "latency_steps": how.model.vision_latency_steps,
        "ready_steps": how.ready_steps,
        "frames": n,
        "frames_found": int(sum(x.found for x in c)),
        "frames_resumed": n - len(fresh),
        "filter_updates": None if counts is None else dataclasses.asdict(counts),
        "cost_per_frame": {
            "render_s": mean([x.render_s for x in fresh]),
            "develop_io_s": mean([x.develop_io_s for x in fresh]),
            "detect_ms": mean([x.detect_ms for x in c]),
            "pnp_ms": mean([x.pnp_ms for x in c]),
            "covariance_ms": mean([x.covariance_ms for x in c]),
            "filter_ms": round(1e3 * clock.get("filter_s", 0.0) / max(n, 1), 4),
            "controller_ms": round(1e3 * clock.get("controller_s", 0.0) / max(n, 1), 4),
        },
        "wall_s": round(wall_s, 3),
        "realtime_factor": round(flight.duration_s / wall_s, 5) if wall_s > 0 else None,
    })  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_flight_arguments(p)
    p.add_argument("--feedback", choices=("truth", "estimate", "vision"),
                   help="what the controller flies on (default: the config's "
                   "controller.feedback)")  # fmt: skip
    p.add_argument("--vision", choices=("frames", "synthetic"), default="frames",
                   help="vision feedback's poses: from the frames rendered as it flies "
                   "(default), or synthetic (truth + noise, nothing rendered)")  # fmt: skip
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (default: the config's render.preset)")  # fmt: skip
    p.add_argument("--calibration", type=Path,
                   help="calibration.yaml the onboard filter uses (default: the cached one, "
                   "rendered and fitted first if there is none)")  # fmt: skip
    p.add_argument("--calib-cache", type=Path, default=DEFAULT_CACHE, help="calibration cache")
    p.add_argument("--threads", type=int, help="Cycles threads (default: all usable CPUs)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    if args.threads is not None and args.threads < 0:
        raise InputError(f"--threads must be >= 0, got {args.threads}")
    overrides: dict[str, object] = {} if args.seed is None else {"seed": args.seed}
    if args.feedback is not None:
        overrides["controller"] = {"feedback": args.feedback}
    cfg = resolve_config(config_file=args.config, overrides=overrides or None).cfg
    if args.vision == "synthetic" and cfg.controller.feedback != "vision":
        raise ConfigError("--vision synthetic is a camera for controller.feedback: vision "
                          "(--feedback vision); other feedback flies without one")  # fmt: skip
    if args.vision == "synthetic":
        if args.calibration is not None:
            raise ConfigError(
                "--calibration with --vision synthetic: the synthetic camera draws its own "
                "calibration error (estimators.synthetic_vision)"
            )
        res = fly_synthetic(cfg, args.traj, args.run, duration_s=args.duration,
                            preset=args.preset, force=args.force)  # fmt: skip
    else:
        res = fly_run(
            cfg, args.traj, args.run, duration_s=args.duration, preset=args.preset,
            calibration=args.calibration, cache_dir=args.calib_cache, threads=args.threads,
            force=args.force, progress=not args.no_progress,
        )  # fmt: skip
    write_text_atomic(res.run_dir.parent / "LATEST", res.run_dir.name + "\n")
    if np.isfinite(res.realtime_factor):
        print(
            f"{res.run_dir}: {res.n_steps} steps, {res.n_frames} frames rendered in the "
            f"loop ({res.n_resumed} from an interrupted flight), the board's pose reached "
            f"the filter from {res.n_found}; {res.realtime_factor:.3g} s flown a second"
        )
    elif cfg.controller.feedback == "vision":
        print(f"{res.run_dir}: already flown with these inputs ({res.n_frames} frames): kept")
    else:
        print(f"{res.run_dir}: {res.n_steps} steps, {res.n_frames} frames rendered after the "
              "flight (its feedback does not see them)")  # fmt: skip
    return 0
