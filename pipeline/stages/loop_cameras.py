"""The cameras of a vision-feedback flight (``pipeline fly``), as
:class:`~pipeline.flight.VisionLink` measures: :class:`LoopCamera` renders, develops and detects
each frame as the vehicle flies; :class:`SyntheticCamera` draws its pose from the truth."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pipeline import seeds
from pipeline.camera import T_B_C, intrinsics, rig_size
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.common import GroundTruth
from pipeline.estimators.ekf import VisionMeasurement
from pipeline.estimators.ekf_model import considers
from pipeline.estimators.runner import pose_noise, synthetic_vision_covariances
from pipeline.estimators.vision_input import (
    consider_jacobians,
    synthesize_vision_poses,
    synthetic_intrinsics_std_px,
)
from pipeline.files import rundir
from pipeline.files.atomic import write_bytes_atomic, write_text_atomic
from pipeline.files.calibration_file import CameraCalibration
from pipeline.files.renderplan import format_render_log, frame_seed, read_render_log
from pipeline.files.visionfiles import PoseRow, rows_from_poses
from pipeline.flight import Flight
from pipeline.stages.common import RenderFailed
from pipeline.stages.detect import BoardTracker
from pipeline.stages.render_worker import RenderWorker, RunInputs, Shard, WorldFile
from pipeline.stages.simulate import groundtruth_values, truth_values


@dataclass
class FrameCost:
    """One frame's cost in the loop."""

    found: bool = False
    render_s: float = float("nan")
    develop_io_s: float = float("nan")
    detect_ms: float = float("nan")
    pnp_ms: float = float("nan")
    covariance_ms: float = float("nan")
    resumed: bool = False


class Rows:
    """The CSV lines of a growing table, formatted once each (the flight so far, per frame)."""

    def __init__(self, header: tuple[str, ...]) -> None:
        self.header, self.lines = header, [",".join(header)]

    def text(self, t_ns: np.ndarray, values: np.ndarray) -> bytes:
        have = len(self.lines) - 1
        if len(t_ns) > have:
            new = rundir.format_rows(self.header, t_ns[have:], values[have:])
            self.lines.extend(new.splitlines()[1:])
        return ("\n".join(self.lines[: len(t_ns) + 1]) + "\n").encode()


class LoopCamera:
    """The vehicle's camera in the loop: renders, develops and detects frame j of the flight so
    far (:class:`~pipeline.flight.VisionLink`'s ``measure``)."""

    def __init__(self, cfg: Config, work: Path, name: str, preset_name: str,
                 cal: CameraCalibration, worker: RenderWorker, world: WorldFile,
                 bar: tqdm | None, considered: bool) -> None:  # fmt: skip
        self.cfg, self.paths, self.name = cfg, rundir.RunPaths(work), name
        self.preset_name = preset_name
        self.size = (cal.width_px, cal.height_px)
        self.considered = considered  # the filter carries consider states: each ∂pose/∂(δk, β)
        self.tracker = BoardTracker(cfg, cal.K, cal.dist)
        self.worker, self.world, self.bar = worker, world, bar
        self.config_bytes = self.paths.config.read_bytes()
        self.gt_rows = Rows(rundir.GROUNDTRUTH_HEADER)
        self.truth_rows = Rows(rundir.TRUTH_HEADER)
        self.rig = self.paths.rig(rig_size(cfg.camera))
        self.log_rows = [read_render_log(cam.render_log) for cam in self.rig]
        run = rundir.read_record(self.paths.config) or {}
        self.cycles_seed = int(run["run"]["cycles_seed"])
        self.costs: dict[int, FrameCost] = {}
        self.poses: list[PoseRow] = []

    def inputs(self, head: Flight) -> RunInputs:
        """The flight so far as a run's render inputs."""
        files = {
            "config.yaml": self.config_bytes,
            "mav0/state_groundtruth_estimate0/data.csv":
                self.gt_rows.text(head.t_ns, groundtruth_values(head)),
            "mav0/cam0/data.csv": rundir.format_cam_index(head.camera_t_ns).encode(),
            "mav0/truth0/data.csv": self.truth_rows.text(head.t_ns, truth_values(head)),
        }  # fmt: skip
        return RunInputs(self.name, files)

    def render(self, j: int, head: Flight) -> bytes:
        """Frame j's cam0 PNG, rendered and developed (or taken from an interrupted flight)."""
        t = int(head.camera_t_ns[j])
        cost = self.costs.setdefault(t, FrameCost())
        png = self.paths.frame(t)
        if png.is_file():  # cam0's PNG is written last: the frame is complete
            cost.resumed = True
            return png.read_bytes()
        t0 = time.perf_counter()
        shard = Shard(j, self.name, self.preset_name, (t,))
        try:
            res = self.worker.render(shard, self.inputs(head), self.world)
        except RuntimeError:  # the render server died: once more, with a new one
            try:
                res = self.worker.render(shard, self.inputs(head), self.world)
            except RuntimeError as e:
                raise RenderFailed(f"{self.paths.root}: frame {t}: {e}; rerun to resume") from None
        last = png.relative_to(self.paths.root).as_posix()
        for rel, data in res.files:  # records, then each camera's frame files, cam0's PNG last
            target = self.paths.root / rel
            if rel != last and (not target.is_file() or target.read_bytes() != data):
                write_bytes_atomic(target, data)
        for k, cam in enumerate(self.rig):  # each camera's row (its own seed), before the PNG
            for r in res.rows:  # [ns, seconds (the rig's), samples, seed, threads, rss]
                seed = frame_seed(self.cycles_seed, int(r[0]), k)
                row = [r[0], r[1], r[2], seed, *r[4:]]
                self.log_rows[k][int(r[0])] = ",".join(str(v) for v in row)
            write_text_atomic(cam.render_log, format_render_log(self.log_rows[k]))
        data = dict(res.files)[last]
        write_bytes_atomic(png, data)  # the frame is complete
        cost.render_s = float(sum(r[1] for r in res.rows))
        cost.develop_io_s = time.perf_counter() - t0 - cost.render_s
        if self.bar is not None:
            self.bar.update(1)
        return data

    def __call__(self, j: int, head: Flight) -> VisionMeasurement | None:
        t = int(head.camera_t_ns[j])
        data = self.render(j, head)
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
        cost = self.costs[t]
        if img is None or (img.shape[1], img.shape[0]) != self.size:
            raise InputError(f"{self.paths.frame(t)}: not a {self.size[0]}x{self.size[1]} frame")
        row, _ = self.tracker(t, img)
        self.poses.append(row)
        cost.detect_ms, cost.pnp_ms, cost.found = row.detect_ms, row.pnp_ms, row.found
        if not row.found:
            return None
        t0 = time.perf_counter()
        p, q = np.array(row.p_WB), np.array(row.q_WB)
        cov, G = pose_noise(self.cfg, self.size, p, q, row.reproj_rms_px, row.n_corners)
        cost.covariance_ms = (time.perf_counter() - t0) * 1e3
        return VisionMeasurement(p, q, cov, G if self.considered else None)


class SyntheticCamera:
    """A camera that renders nothing (``--vision synthetic``): frame j's pose is the flight's
    truth at its stamp plus the noise of ``estimators.synthetic_vision`` (on the frame's own
    ``synthetic_vision`` stream) and one calibration error for the flight (stream
    ``calibration_error``, σ :func:`synthetic_intrinsics_std_px`), found when the board is in
    view, with the covariance it was drawn with — the evaluate stage's synthetic vision, as the
    vehicle flies. For studies over many seeds and controllers in seconds; not a rendered
    camera."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.k_std = synthetic_intrinsics_std_px(cfg)
        self.k_cov = np.diag(np.square(self.k_std))  # (drawn independently)
        draw = seeds.rng(cfg.seed, "calibration_error").standard_normal(4)
        self.dk = draw * np.asarray(self.k_std)
        self.poses: list[PoseRow] = []

    def __call__(self, j: int, head: Flight) -> VisionMeasurement | None:
        t = int(head.camera_t_ns[j])
        X = head.X
        gt = GroundTruth(head.t_ns, X[:, 0:3], X[:, 6:10], X[:, 3:6], head.sensors.gyro.bias,
                         head.sensors.accel.bias)  # fmt: skip
        rng = seeds.frame_rng(self.cfg.seed, "synthetic_vision", t)
        vis = synthesize_vision_poses(self.cfg, gt, np.array([t]), rng, self.dk)
        self.poses.extend(rows_from_poses(vis))
        if not vis.found[0]:
            return None
        cov = synthetic_vision_covariances(self.cfg, vis)[0]
        G = None
        if considers(self.k_cov, self.cfg.estimators.ekf.board_shape_std_m):
            p = self.cfg.preset()
            K = intrinsics(self.cfg.camera, p.width_px, p.height_px).K
            G = consider_jacobians(K, T_B_C(self.cfg.camera), self.cfg.board, vis)[0]
        return VisionMeasurement(vis.p_WB[0], vis.q_WB[0], cov, G)
