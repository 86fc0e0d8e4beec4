"""A render worker of the dataset stage: one long-lived ``blender.serve`` process, fed shards.

A :class:`RenderWorker` is a plain class; the dataset stage runs it as a Ray actor (one per
worker, each with its own bpy scene and a CPU reservation of its Cycles threads) or in its own
process (``--serial``). It needs no shared file system: the driver sends the flight's render
inputs (``config.yaml``, ground truth, ``cam0/data.csv``) and the world ``.blend`` as bytes, the
worker renders the shard's frames in a scratch copy of the run, develops them (the image sensor
model, with ``imaging.enabled``) and sends the files back as bytes; the driver writes them
atomically into the dataset. Every frame's Cycles seed depends
only on the run seed and its timestamp, so where and in which shard a frame is rendered does
not change a byte of it.

The render server is restarted after ``recycle_frames`` frames (Blender's memory stays flat)
and whenever it died; it is killed with its worker (``PR_SET_PDEATHSIG``), so a killed worker
leaves no orphan renderer behind.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from pipeline.camera import rig_size
from pipeline.files.provenance import provenance
from pipeline.files.runconfig import ResolvedConfig, resolve_config
from pipeline.files.rundir import RunPaths
from pipeline.stages.common import RenderFailed, bpy_env
from pipeline.stages.develop import develop_frame, exposure_time_s

#: the run files a render needs, relative to the run directory
RUN_INPUTS = ("config.yaml", "mav0/state_groundtruth_estimate0/data.csv", "mav0/cam0/data.csv")
#: and those it uses where the run has them: a flown run's motor forces turn the vehicle's
#: propellers (without them no vehicle is drawn, :func:`pipeline.files.renderplan.rotor_angles`)
RUN_INPUTS_IF_PRESENT = ("mav0/truth0/data.csv",)


@dataclass(frozen=True)
class RunInputs:
    """A flight's render inputs, as bytes (relative path -> content)."""

    name: str
    files: dict[str, bytes]

    @property
    def digest(self) -> str:
        h = hashlib.sha256()
        for rel in sorted(self.files):
            h.update(rel.encode() + b"\0" + self.files[rel])
        return h.hexdigest()[:16]

    @classmethod
    def read(cls, name: str, run_dir: Path) -> RunInputs:
        files = {rel: (run_dir / rel).read_bytes() for rel in RUN_INPUTS}
        for rel in RUN_INPUTS_IF_PRESENT:
            if (run_dir / rel).is_file():
                files[rel] = (run_dir / rel).read_bytes()
        return cls(name, files)


@dataclass(frozen=True)
class WorldFile:
    """A world ``.blend`` as bytes, named by the hash of the config it was built from."""

    key: str
    data: bytes


@dataclass(frozen=True)
class Shard:
    """Frames of one flight to render."""

    index: int
    flight: str
    preset: str  # the render preset's name
    timestamps: tuple[int, ...]


@dataclass
class ShardResult:
    """What a worker sends back: the files (relative to the flight), in the order to write them
    (records, then per frame its EXRs before its PNG), and one timing row per frame rendered."""

    shard: Shard
    files: list[tuple[str, bytes]]
    rows: list[list[float]]  # timestamp, seconds, samples, seed, threads, server RSS [MiB]
    worker: str  # host:pid
    server_rss_mib: float
    server_restarts: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FlightOrder:
    """A closed-loop flight (``controller.feedback: vision``) for a worker to fly: its frames
    are rendered by the worker's own server as it flies (:func:`pipeline.stages.fly.fly_order`).
    """

    name: str  # the flight's directory name
    cfg: Any  # its Config (the dataset's resolved flight), the duration applied
    trajectory: str
    preset: str  # the render preset's name
    calibration: bytes  # the calibration.yaml the onboard filter uses
    world: WorldFile


#: bytes a worker sends back in one reply of :meth:`RenderWorker.pull`
PULL_CHUNK_BYTES = 64 << 20


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class RenderWorker:
    """Renders shards through one ``python -m blender.serve`` process at a time.

    Parameters
    ----------
    threads : int
        Cycles threads of the server (the worker's CPU reservation).
    recycle_frames : int
        Restart the server after this many frames.
    """

    def __init__(self, threads: int, recycle_frames: int) -> None:
        self.threads = int(threads)
        self.recycle_frames = int(recycle_frames)
        self.scratch = Path(tempfile.mkdtemp(prefix="quadvision-worker-"))
        self.proc: subprocess.Popen[str] | None = None
        self.log: IO[str] | None = None
        self.frames_since_start = 0
        self.restarts = 0
        self.staged: dict[str, str] = {}  # flight -> digest of its staged inputs
        self.resolved: dict[str, ResolvedConfig] = {}  # flight -> its config (staged once)

    # -- identity ------------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """Host, process and provenance (the driver refuses workers with other code)."""
        return {"worker": f"{socket.gethostname()}:{os.getpid()}", "provenance": provenance()}

    def pids(self) -> dict[str, int | None]:
        """This worker's and its render server's process ids."""
        return {"worker": os.getpid(), "server": self.proc.pid if self.proc else None}

    # -- the server ----------------------------------------------------------------------------
    def _start(self) -> subprocess.Popen[str]:
        if self.proc is not None and self.proc.poll() is None:
            return self.proc
        self.log = open(self.scratch / "server.log", "a")  # noqa: SIM115 - lives with the proc
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "blender.serve"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self.log, text=True, env=bpy_env(),
            preexec_fn=_die_with_parent,
        )  # fmt: skip
        self.frames_since_start = 0
        return self.proc

    def stop(self) -> None:
        """End the render server (it exits at the end of its input)."""
        if self.proc is not None:
            if self.proc.stdin:
                self.proc.stdin.close()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None
        if self.log is not None:
            self.log.close()
            self.log = None

    def _ask(self, request: dict[str, Any]) -> dict[str, Any]:
        proc = self._start()
        assert proc.stdin is not None and proc.stdout is not None
        try:
            proc.stdin.write(json.dumps(request) + "\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:
            code = proc.wait()
            tail = (self.scratch / "server.log").read_text(errors="replace").strip().splitlines()
            self.proc = None
            self.restarts += 1
            raise RuntimeError(f"the render server died (exit {code}): {(tail or ['-'])[-1]}")
        reply: dict[str, Any] = json.loads(line)
        return reply

    # -- staging -------------------------------------------------------------------------------
    def stage_world(self, world: WorldFile) -> Path:
        """The world's ``.blend`` in the scratch directory (written once)."""
        path = self.scratch / "worlds" / f"{world.key}.blend"
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            tmp.write_bytes(world.data)
            tmp.replace(path)
        return path

    def _stage_run(self, run: RunInputs) -> Path:
        root = self.scratch / "runs" / run.name
        if self.staged.get(run.name) != run.digest:
            shutil.rmtree(root, ignore_errors=True)
            for rel, data in run.files.items():
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                (root / rel).write_bytes(data)
            self.staged[run.name] = run.digest
            self.resolved[run.name] = resolve_config(run_dir=root)
        return root

    # -- the work ------------------------------------------------------------------------------
    def render(self, shard: Shard, run: RunInputs, world: WorldFile) -> ShardResult:
        """Render ``shard`` and return its files.

        Raises
        ------
        RenderFailed
            The renderer refused the input (a user error: the driver stops with it).
        RuntimeError
            The render server died (the driver retries the shard).
        """
        root = self._stage_run(run)
        scene = self.stage_world(world)
        request = {"run": str(root), "preset": shard.preset, "scene": str(scene),
                   "timestamps": list(shard.timestamps), "threads": self.threads,
                   "revision": run.digest}  # fmt: skip
        reply = self._ask(request)
        if not reply.get("ok"):
            raise RenderFailed(f"{shard.flight}: {reply.get('error', 'render failed')}")
        paths = RunPaths(root)
        resolved = self.resolved[run.name]
        develop = resolved.cfg.imaging.enabled  # the sensor model, here rather than on the driver
        seed = int(resolved.run.get("seed", resolved.cfg.seed))
        files: list[tuple[str, bytes]] = []
        rig = paths.rig(rig_size(resolved.cfg.camera))[::-1]  # cam0 last
        for cam in rig:  # each camera's records: render.yaml, sensor.yaml (and its data.csv)
            records = [cam.render_log.with_name("render.yaml"), cam.cam_sensor,
                       *cam.pass_records, *([cam.cam] if cam.camera else [])]  # fmt: skip
            for record in records:
                if record.is_file():
                    files.append((record.relative_to(root).as_posix(), record.read_bytes()))
        exposure_s = exposure_time_s(paths, resolved.cfg) if develop else 0.0
        for t in shard.timestamps:
            for cam in rig:  # cam0's PNG last: a frame whose cam0 PNG exists is complete
                if develop:
                    png, _ = develop_frame(resolved.cfg, seed, t, cam.linear(t), exposure_s,
                                           camera=cam.camera)  # fmt: skip
                    cam.frame(t).write_bytes(png)
                for p in (cam.depth(t), cam.linear(t), *cam.pass_files(t), cam.frame(t)):
                    if p.is_file():  # the PNG last
                        files.append((p.relative_to(root).as_posix(), p.read_bytes()))
                        p.unlink()
        rows = reply.get("rows", [])
        self.frames_since_start += len(rows)
        result = ShardResult(shard, files, rows, self.info()["worker"],
                             float(reply.get("rss_mib", 0.0)), self.restarts)  # fmt: skip
        if self.frames_since_start >= self.recycle_frames:
            self.stop()
        return result

    def fly(self, order: FlightOrder) -> dict[str, Any]:
        """Fly ``order`` in the scratch directory; its files stay there for :meth:`pull`.

        Returns ``{"files": {relative path: size [B]}, "worker": host:pid}``. Raises a
        UserError as the fly stage does (RenderFailed if the render server died twice in a
        frame).
        """
        from pipeline.stages.fly import fly_order  # (the fly stage renders through this class)

        root = fly_order(self, order)
        files = {p.relative_to(root).as_posix(): p.stat().st_size
                 for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip
        return {"files": files, "worker": self.info()["worker"]}

    def pull(self, name: str, rels: list[str]) -> list[tuple[str, bytes]]:
        """The files ``rels`` of the flight ``name`` that :meth:`fly` flew, as bytes."""
        root = self.scratch / "flights" / name
        return [(rel, (root / rel).read_bytes()) for rel in rels]

    def drop(self, name: str) -> None:
        """Delete the flight ``name`` from the scratch directory."""
        shutil.rmtree(self.scratch / "flights" / name, ignore_errors=True)

    def close(self) -> None:
        """Stop the server and delete the scratch directory."""
        self.stop()
        shutil.rmtree(self.scratch, ignore_errors=True)
