"""The ``dataset`` stage: N seeded flights rendered on Ray, exported for the tools people use.

``python -m pipeline dataset --config FILE --out DIR --flights N [--preset NAME] [--workers K]
[--duration S] [--address HOST:PORT] [--serial] [--no-progress]``

A dataset file (``configs/dataset.yaml`` is the example; its schema is
:class:`pipeline.specs.DatasetSpec`) has three blocks:

- ``dataset``: ``preset`` (the render preset), ``seed`` (every flight's run seed and variety
  draws derive from it and the flight's index, so flight k is the same in a dataset of 3 or of
  300), ``trajectories`` (cycled over the flights: flight k flies ``trajectories[k % n]``),
  optional ``duration_s``, ``shard_frames`` (frames per unit of work), ``recycle_frames``
  (a worker restarts its Blender after that many frames), ``threads_per_worker`` (Cycles threads
  = the CPUs each worker reserves), ``gps_origin_lat_lon_alt`` (the world origin on the Earth,
  for the ROS bag's NavSatFix), ``rosbag`` (write the ROS 2 bags) and ``calibration`` (the
  onboard calibration of closed-loop flights: ``rendered`` or ``synthetic``);
- ``base``: an overlay of ``configs/default.yaml`` shared by every flight;
- ``vary``: per-flight variety, each ``{key: dotted.config.key, uniform: [lo, hi]}`` (a number,
  or lists of numbers drawn component-wise) or ``{key: ..., choice: [a, b, ...]}``.

Each flight's config is default.yaml < base < its drawn values < its seed (the one precedence
rule) and is validated before anything is rendered. Layout of ``DIR`` (docs/datasets.md):
``dataset.yaml`` (the file, the resolved flights), ``flights/flight-NNNN/`` (a run directory as
``pipeline simulate`` + ``render`` write it, with ``kalibr/``, ``tum/``, ``annotations/`` and
``rosbag/`` beside ``mav0/``), ``logs/render.csv`` (per frame: time, worker, memory),
``manifest.yaml`` (provenance, every seed, every file with its size and SHA-256; written last:
:mod:`pipeline.files.manifest`).

Rendering runs on Ray (:class:`pipeline.stages.render_worker.RenderWorker` actors of a
:class:`pipeline.stages.render_pool.RayPool`; a local Ray instance unless ``--address`` or
``RAY_ADDRESS`` names a cluster) or, with ``--serial``, in this process (a ``SerialPool``).
Files are written atomically by the driver (a frame's EXRs before its PNG; a frame is done when
its PNG exists), so an interrupted job resumes where it stopped, and a shard whose worker died
is rendered again elsewhere with the same bytes. A closed-loop flight (``controller.feedback:
vision``) is one unit of work: a worker flies it as ``pipeline fly`` does, rendering through its
own server, and the driver pulls the finished run (docs/datasets.md "How the work is done").
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import logging
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from pipeline import seeds
from pipeline.config import Config, config_from_layers, config_to_dict
from pipeline.configio import load_yaml
from pipeline.errors import ConfigError, InputError, OutputError
from pipeline.files.atomic import (
    exclusive_lock,
    swap_directory,
    write_bytes_atomic,
    write_text_atomic,
    write_yaml_atomic,
)
from pipeline.files.exports import write_exports
from pipeline.files.manifest import write_manifest
from pipeline.files.renderplan import plan_render
from pipeline.files.rosbag import write_rosbag_atomic
from pipeline.files.rundir import RunPaths, read_cam_index, read_record
from pipeline.files.world import world_key
from pipeline.specs import DatasetBlock, DatasetSpec, load_dataset_spec
from pipeline.stages.calibrate import calibrate
from pipeline.stages.common import RenderFailed, world_scene
from pipeline.stages.develop import record_developed
from pipeline.stages.fly import plan_vision_flight, run_block
from pipeline.stages.render_pool import RayPool, SerialPool
from pipeline.stages.render_worker import (
    PULL_CHUNK_BYTES,
    FlightOrder,
    RunInputs,
    Shard,
    ShardResult,
    WorldFile,
)
from pipeline.stages.simulate import simulate, with_duration

log = logging.getLogger(__name__)

RENDER_LOG_HEADER = ("flight", "#timestamp [ns]", "render_time [s]", "samples []",
                     "cycles_seed []", "threads []", "server_rss [MiB]", "worker")  # fmt: skip


@dataclass(frozen=True)
class FlightJob:
    """One flight of a dataset, resolved."""

    index: int
    seed: int
    trajectory: str
    variety: dict[str, Any]
    cfg: Config

    @property
    def name(self) -> str:
        return f"flight-{self.index:04d}"

    @property
    def flown(self) -> bool:
        """Flown in the loop (``controller.feedback: vision``): rendered as it flies, by one
        worker, not simulated first and rendered in shards."""
        return self.cfg.controller.feedback == "vision"

    def record(self) -> dict[str, Any]:
        cfg_hash = hashlib.sha256(json.dumps(config_to_dict(self.cfg), sort_keys=True).encode())
        return {"name": self.name, "seed": self.seed, "trajectory": self.trajectory,
                "variety": self.variety, "config_sha256": cfg_hash.hexdigest()}  # fmt: skip


def _nested(key: str, value: Any) -> dict[str, Any]:
    out: Any = value
    for part in reversed(key.split(".")):
        out = {part: out}
    return dict(out)


def resolve_flights(
    spec: DatasetSpec, where: str, n_flights: int, preset: str, duration_s: float | None
) -> list[FlightJob]:
    """Every flight's seed, trajectory, variety and config (ConfigError names the key)."""
    b = spec.dataset
    jobs = []
    for k in range(n_flights):
        rng = seeds.dataset_variety_rng(b.seed, k)
        variety = {v.key: v.draw(rng) for v in spec.vary}
        seed = seeds.dataset_flight_seed(b.seed, k)
        layers = [(spec.base, f"{where}: base")]
        layers += [(_nested(key, val), f"{where}: vary {key}") for key, val in variety.items()]
        layers.append(({"seed": seed}, f"{where}: flight seed"))
        cfg = config_from_layers(layers)
        traj = b.trajectories[k % len(b.trajectories)]
        cfg.trajectory(traj)  # ConfigError naming the choices
        cfg.preset(preset)
        duration = duration_s if duration_s is not None else b.duration_s
        if duration is not None:
            cfg = with_duration(cfg, traj, duration)
        if cfg.controller.feedback == "vision":  # flown in the loop: checked before any render
            try:
                plan_vision_flight(cfg, traj, preset)
            except ConfigError as e:
                raise ConfigError(f"{where}: flight {k}: {e}") from None
        jobs.append(FlightJob(k, seed, traj, variety, cfg))
    return jobs


@dataclass(frozen=True)
class DatasetResult:
    out: Path
    manifest: Path
    n_flights: int
    n_frames: int
    n_rendered: int  # by this call
    frames_per_hour: float  # of this call's rendering (NaN if nothing was rendered)
    n_workers: int


@contextlib.contextmanager
def _dataset_lock(out: Path) -> Iterator[None]:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{out}: cannot write: {e.strerror}") from None
    with exclusive_lock(out / ".dataset.lock", f"{out}: another dataset job is writing here"):
        yield


def _check_dataset_record(out: Path, record: dict[str, Any]) -> None:
    """Refuse a directory holding another dataset (flights common to both must agree)."""
    path = out / "dataset.yaml"
    old = read_record(path, strict=True, what="dataset record")
    if old is None:
        return
    old_flights = {f.get("name"): f for f in old.get("flights") or [] if isinstance(f, dict)}
    for f in record["flights"]:
        if f["name"] in old_flights and old_flights[f["name"]] != f:
            raise InputError(
                f"{out} holds another dataset ({f['name']} differs: {path}); "
                "use another --out, or delete it to start over"
            )
    if (old.get("preset"), old.get("dataset_file")) != (record["preset"], record["dataset_file"]):
        raise InputError(f"{out} holds another dataset (its file or preset differ: {path})")


def _frames_todo(paths: RunPaths) -> list[int]:
    t, _ = read_cam_index(paths.cam)
    return [int(x) for x in t if not paths.frame(int(x)).is_file()]


def _read_render_log(path: Path, commas: int = 7) -> list[str]:
    if not path.is_file():
        return []
    return [ln for ln in path.read_text().splitlines()[1:] if ln.count(",") == commas]


def _flight_orders(flights: list[FlightJob], flights_dir: Path, preset: str, b: DatasetBlock,
                   worlds: dict[str, WorldFile], cache: Path) -> list[FlightOrder]:  # fmt: skip
    """The closed-loop flights not flown yet (a flown one's ``fly.yaml`` is written last), each
    with the calibration its onboard filter uses (the calibrate stage's, cached per camera in
    ``.cache/calib``; ``dataset.calibration: synthetic`` fits drawn views, for tiny frames)."""
    orders = []
    for f in flights:
        root = flights_dir / f.name
        if not f.flown or (root / "fly.yaml").is_file():
            continue
        cal, _ = calibrate(f.cfg, preset, cache_dir=cache / "calib",
                           synthetic=b.calibration == "synthetic")  # fmt: skip
        orders.append(FlightOrder(f.name, f.cfg, f.trajectory, preset, cal.read_bytes(),
                                  worlds[world_key(f.cfg)]))  # fmt: skip
    return orders


def _write_flown(root: Path, files: dict[str, int],
                 pull: Callable[[list[str]], list[tuple[str, bytes]]]) -> None:  # fmt: skip
    """A flown flight's files, pulled in chunks, into ``root.partial``, moved onto ``root``
    when whole (so a flight with a ``fly.yaml`` is complete)."""
    work = root.with_name(root.name + ".partial")  # (a killed job's: written again)
    shutil.rmtree(work, ignore_errors=True)
    rels = sorted(files)
    chunk: list[str] = []
    size = 0
    for k, rel in enumerate(rels):
        chunk.append(rel)
        size += files[rel]
        if size >= PULL_CHUNK_BYTES or k == len(rels) - 1:
            for name, data in pull(chunk):
                write_bytes_atomic(work / name, data)
            chunk, size = [], 0
    swap_directory(work, root)


def run_dataset(
    spec_path: Path, out: Path, n_flights: int, *, preset: str | None = None,
    workers: int | None = None, duration_s: float | None = None, address: str | None = None,
    serial: bool = False, progress: bool = True,
) -> DatasetResult:  # fmt: skip
    """Simulate, render and export ``n_flights`` flights of the dataset file ``spec_path``.

    Raises
    ------
    UserError
        A bad dataset file or option (before anything is written), another dataset in ``out``,
        a Ray cluster that cannot be reached or is too small, a failed render.
    """
    spec = load_dataset_spec(spec_path)
    if n_flights < 1:
        raise ConfigError(f"--flights must be >= 1, got {n_flights}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    b = spec.dataset
    preset = preset or b.preset
    flights = resolve_flights(spec, str(spec_path), n_flights, preset, duration_s)
    record = {"dataset_file": load_yaml(spec_path), "preset": preset,
              "flights": [f.record() for f in flights]}  # fmt: skip
    out = Path(out)
    with _dataset_lock(out):
        _check_dataset_record(out, record)
        for stale in [*out.glob("flights/*/**/.tmp-*"), *out.glob("logs/.tmp-*")]:
            if stale.is_file():  # a killed job's temporaries (we hold the dataset's lock)
                stale.unlink()
        write_yaml_atomic(out / "dataset.yaml", record)
        flights_dir = out / "flights"
        simulated = [f for f in flights if not f.flown]
        for f in tqdm(simulated, desc="simulate", unit="flight", disable=not progress):
            if not RunPaths(flights_dir / f.name).config.is_file():
                simulate(f.cfg, f.trajectory, flights_dir / f.name, force=True, progress=False)
        worlds = _build_worlds(flights, out / ".cache" / "worlds", progress)
        shards: list[Shard] = []
        for f in simulated:
            todo = _frames_todo(RunPaths(flights_dir / f.name))
            for i in range(0, len(todo), b.shard_frames):
                chunk = tuple(todo[i : i + b.shard_frames])
                shards.append(Shard(len(shards), f.name, preset, chunk))
        orders = _flight_orders(flights, flights_dir, preset, b, worlds, out / ".cache")
        n_frames = {f.name: run_block(f.cfg, f.trajectory).n_frames for f in flights if f.flown}
        n_total = sum(len(read_cam_index(RunPaths(flights_dir / f.name).cam)[0])
                      for f in simulated) + sum(n_frames.values())  # fmt: skip
        n_todo = sum(len(s.timestamps) for s in shards) + sum(n_frames[o.name] for o in orders)
        by_name = {f.name: f for f in flights}
        inputs_cache: dict[str, RunInputs] = {}

        def inputs(shard: Shard) -> tuple[RunInputs, WorldFile]:
            if shard.flight not in inputs_cache:
                inputs_cache[shard.flight] = RunInputs.read(
                    shard.flight, flights_dir / shard.flight
                )
            return inputs_cache[shard.flight], worlds[world_key(by_name[shard.flight].cfg)]

        log_path = out / "logs" / "render.csv"
        log_rows = _read_render_log(log_path)
        bar = tqdm(total=n_total, initial=n_total - n_todo, desc=f"render {preset}", unit="frame",
                   disable=not progress, smoothing=0.05)  # fmt: skip
        t0, n_rendered = time.monotonic(), [0]

        def done(res: ShardResult) -> None:
            root = flights_dir / res.shard.flight
            for rel, data in res.files:  # records, then each frame's EXRs before its PNG
                target = root / rel
                if rel.endswith(".png") or not target.is_file() or target.read_bytes() != data:
                    write_bytes_atomic(target, data)
            for r in res.rows:
                log_rows.append(",".join([res.shard.flight, *(str(v) for v in r), res.worker]))
            write_text_atomic(log_path, "\n".join([",".join(RENDER_LOG_HEADER), *log_rows]) + "\n")
            n = len(res.shard.timestamps)
            n_rendered[0] += n
            bar.update(n)
            hours = (time.monotonic() - t0) / 3600.0
            bar.set_postfix_str(
                f"{n_rendered[0] / hours:.0f} frames/h, RSS {res.server_rss_mib:.0f} MiB"
            )

        def flown(order: FlightOrder, listing: dict[str, Any],
                  pull: Callable[[list[str]], list[tuple[str, bytes]]]) -> None:  # fmt: skip
            root = flights_dir / order.name
            _write_flown(root, listing["files"], pull)
            cam0 = RunPaths(root).cam.with_name("render.csv")
            for ln in _read_render_log(cam0, 5):
                log_rows.append(",".join([order.name, ln, listing["worker"]]))
            write_text_atomic(log_path, "\n".join([",".join(RENDER_LOG_HEADER), *log_rows]) + "\n")
            n_rendered[0] += n_frames[order.name]
            bar.update(n_frames[order.name])

        n_workers = 0
        if shards or orders:
            pool: SerialPool | RayPool = (
                SerialPool(b.threads_per_worker, b.recycle_frames) if serial
                else RayPool(workers, b.threads_per_worker, b.recycle_frames, address)
            )  # fmt: skip
            n_workers = pool.n_workers
            try:
                if orders:
                    pool.fly(orders, flown)
                if shards:
                    pool.run(shards, inputs, done)
            finally:
                pool.close()
        bar.close()
        seconds = time.monotonic() - t0
        for f in tqdm(flights, desc="export", unit="flight", disable=not progress):
            _finish_flight(f, flights_dir / f.name, preset, b, out / ".cache" / "done")
        manifest = write_manifest(out, record)
    fph = n_todo / (seconds / 3600.0) if n_todo else float("nan")
    return DatasetResult(out, manifest, len(flights), n_total, n_todo, fph, n_workers)


def _build_worlds(flights: list[FlightJob], cache: Path, progress: bool) -> dict[str, WorldFile]:
    """Every distinct world of the flights, built once (``.cache/worlds/<key>.blend``)."""
    worlds: dict[str, WorldFile] = {}
    distinct = {world_key(f.cfg): f.cfg for f in flights}
    for key, cfg in tqdm(distinct.items(), desc="worlds", unit="world", disable=not progress):
        worlds[key] = WorldFile(key, world_scene(cfg, cache).read_bytes())
    return worlds


def _finish_flight(f: FlightJob, root: Path, preset: str, b: DatasetBlock, state: Path) -> None:
    """Develop (with the sensor model on) and write every export of a rendered flight, once."""
    marker = state / f"{f.name}.yaml"
    stamp = {"flight": f.record(), "preset": preset, "rosbag": b.rosbag,
             "gps_origin": list(b.gps_origin_lat_lon_alt)}  # fmt: skip
    if read_record(marker, strict=True, what="export stamp") == stamp:
        return
    paths = RunPaths(root)
    if _frames_todo(paths):
        raise RenderFailed(f"{root}: the render ended with frames missing; rerun to resume")
    plan = plan_render(root, preset)
    if f.cfg.imaging.enabled and not f.flown:  # the workers developed the frames (a flown
        # flight's worker wrote this record): the record of it, per camera
        record_developed(paths, f.cfg, f.seed, [fr.timestamp_ns for fr in plan.frames])
    write_exports(plan, root)
    if b.rosbag:
        write_rosbag_atomic(plan, root / "rosbag", b.gps_origin_lat_lon_alt)
    write_yaml_atomic(marker, stamp)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, type=Path, help="dataset file (configs/dataset.yaml)")
    p.add_argument("--out", required=True, type=Path, help="dataset directory (resumed if present)")
    p.add_argument("--flights", required=True, type=int, help="number of flights")
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (default: the dataset file's)")  # fmt: skip
    p.add_argument("--workers", type=int, help="render workers (default: the cluster's CPUs / "
                   "threads_per_worker)")  # fmt: skip
    p.add_argument("--duration", type=float, help="every flight's duration [s]")
    p.add_argument("--address", help="Ray cluster address (default: RAY_ADDRESS, else local)")
    p.add_argument("--serial", action="store_true", help="render in this process, without Ray")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run_cli(args: argparse.Namespace) -> int:
    if not args.config.is_file():
        raise ConfigError(f"{args.config}: dataset file not found")
    if args.serial and (args.address or args.workers):
        raise ConfigError("--serial renders in this process: it takes no --address or --workers")
    res = run_dataset(args.config, args.out, args.flights, preset=args.preset,
                      workers=args.workers, duration_s=args.duration, address=args.address,
                      serial=args.serial, progress=not args.no_progress)  # fmt: skip
    rate = (
        f", {res.frames_per_hour:.0f} frames/h on {res.n_workers} workers" if res.n_rendered else ""
    )
    print(f"{res.out}: {res.n_flights} flights, {res.n_frames} frames ({res.n_rendered} rendered"
          f"{rate}); {res.manifest}")  # fmt: skip
    return 0
