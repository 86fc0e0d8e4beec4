"""The ``sweep`` stage: one flight under a list of settings, each render made once and cached.

``python -m pipeline sweep --config SWEEP.yaml [--out DIR] [--no-progress]``

A sweep file has three blocks (``configs/sweep-camera.yaml`` is an example; its schema is
:class:`pipeline.specs.SweepSpec`):

- ``sweep``: the flight (``trajectory``, optional ``duration_s``), the ``seeds``, the render
  ``preset`` and the ``calibration`` (``synthetic``: exact board views drawn at the
  preset's resolution, through the same lens; ``rendered``: the 70 views rendered with Cycles);
- ``base``: an overlay of ``configs/default.yaml`` that every setting shares;
- ``settings``: a list of ``{name, set}``, each ``set`` an overlay of the base (``{}``: the
  base itself). One axis at a time around the base, or any combination, is a list of these.

Every setting × seed resolves its own config (default.yaml < base < set < seed: the one
precedence rule, :func:`pipeline.config.config_from_layers`). Its **render key** hashes what the
frames depend on (the flight, the camera as rendered, board, world, the preset, whether the
linear frames are kept); settings that differ only in what comes after the render (the image
sensor model, the lens distortion applied by ``develop``, detection, estimators, latency) share
one render. Renders live in ``DIR/renders/<key>-seed<N>/`` (a run directory, resumed frame by
frame); each setting gets ``DIR/settings/<name>-seed<N>/``, hard links to its render with its
own ``config.yaml``, developed (``imaging.enabled``) and evaluated there. A setting whose
``sweep-setting.yaml`` records the same config, render and calibration hashes is not redone, so
growing a sweep renders and evaluates only what is new, and an interrupted sweep resumes.

Outputs: ``DIR/results.csv`` (one row per setting × seed: detection rate, PnP, ``ekf`` and
``hybrid`` errors, NEES, calibration error, render seconds per frame and memory), ``DIR/
report.md``, ``DIR/plots/``, and ``DIR/sweep.yaml`` (the sweep file, provenance, and per setting
its render key and config hash).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import shutil
import threading
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm import tqdm

from pipeline.board import board_corners_true_W, board_corners_W
from pipeline.camera import T_B_C
from pipeline.config import Config, config_from_layers, config_to_dict
from pipeline.configio import load_yaml, to_plain
from pipeline.errors import ConfigError, InputError
from pipeline.estimators.runner import vision_errors
from pipeline.files.atomic import atomic_dir, write_text_atomic, write_yaml_atomic
from pipeline.files.calibration_file import read_calibration
from pipeline.files.provenance import code_revision, provenance
from pipeline.files.renderplan import RenderPlan, plan_render, read_render_log
from pipeline.files.rundir import (
    RunPaths,
    frames_complete,
    read_cam_index,
    read_groundtruth,
    read_record,
)
from pipeline.files.visionfiles import corners_path, read_corners
from pipeline.files.world import content_key
from pipeline.geometry import FloatArray
from pipeline.metrics import paired_rms_ratio
from pipeline.report.sweep import (
    BaselineRatio,
    SweepRow,
    render_sweep_report,
    sweep_csv,
    write_sweep_plots,
)
from pipeline.specs import SweepSetting, SweepSpec, load_sweep_spec, slug
from pipeline.stages.calibrate import calibrate
from pipeline.stages.common import launch_renderer, scene_for
from pipeline.stages.develop import develop_run
from pipeline.stages.evaluate import evaluate
from pipeline.stages.ideal_render import render_ideal
from pipeline.stages.simulate import simulate
from pipeline.vision.corner_error import CornerErrors, corner_errors, project_corners
from pipeline.vision.pnp import floor_pose
from pipeline.vision.poses import VisionPoses

log = logging.getLogger(__name__)

#: a setting's record: each found frame's PnP position errors [m] by timestamp [ns]
#: (:func:`pnp_frame_errors`: against the truth, against the model's floor, the floor's own)
ERRORS_KEY = "pnp_position_error_m"

#: timestamp [ns] → (error against the truth, against the model's floor, the floor's) [m]
FrameErrors = dict[int, tuple[float, float, float]]

#: config sections that do not change a single rendered pixel (they act after the render)
AFTER_RENDER_SECTIONS = ("vision", "estimators", "ppo")
#: keys of ``camera`` / ``imaging`` applied after the render (by develop), besides imaging.enabled
AFTER_RENDER_CAMERA_KEYS = ("distortion_k1_k2_p1_p2_k3",)


@dataclass(frozen=True)
class Job:
    """One setting × seed, resolved."""

    setting: SweepSetting
    seed: int
    cfg: Config
    render_key: str
    config_hash: str

    @property
    def name(self) -> str:
        return f"{slug(self.setting.name)}-seed{self.seed}"

    @property
    def render_name(self) -> str:
        return f"{self.render_key}-seed{self.seed}"


def render_inputs(cfg: Config, trajectory: str, preset: str) -> dict[str, Any]:
    """What the frames of ``trajectory`` at preset ``preset`` depend on (the render key's content).

    The flight (seed, vehicle, disturbances, sensors, controller, the trajectory), the camera
    as rendered (no lens distortion: develop applies it), board, world, the preset, and whether
    the linear frames are kept (``imaging.enabled``); not the sensor model, detection,
    estimators or the other presets and trajectories.
    """
    d = config_to_dict(cfg)
    for section in AFTER_RENDER_SECTIONS:
        d.pop(section)
    for key in AFTER_RENDER_CAMERA_KEYS:
        d["camera"].pop(key)
    d["imaging"] = {"enabled": d["imaging"]["enabled"]}
    d["render"] = {"preset": d["render"]["presets"][preset]}
    d["trajectories"] = {trajectory: d["trajectories"][trajectory]}
    return d


def resolve_jobs(spec: SweepSpec, where: str) -> list[Job]:
    """Every setting × seed with its config, render key and config hash (errors name the key)."""
    jobs = []
    for i, s in enumerate(spec.settings):
        for seed in spec.sweep.seeds:
            cfg = config_from_layers([
                (spec.base, f"{where}: base"),
                (s.set, f"{where}: settings[{i}] ({s.name})"),
                ({"seed": seed}, f"{where}: sweep.seeds"),
            ])  # fmt: skip
            cfg.trajectory(spec.sweep.trajectory)
            cfg.preset(spec.sweep.preset)
            if spec.sweep.duration_s is not None:
                traj = {spec.sweep.trajectory: {"duration_s": spec.sweep.duration_s}}
                cfg = config_from_layers(
                    [(config_to_dict(cfg), where), ({"trajectories": traj}, f"{where}: sweep")]
                )
            inputs = render_inputs(cfg, spec.sweep.trajectory, spec.sweep.preset)
            if s.renderer == "ideal":
                inputs = {**inputs, "renderer": "ideal", "samples": spec.sweep.ideal_samples}
            key = content_key(inputs)
            jobs.append(Job(s, seed, cfg, key, content_key(config_to_dict(cfg))))
    return jobs


class FrameProgress:
    """One progress bar over the frames of every render of the sweep (polls ``render.csv``)."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.bar = tqdm(total=total, initial=done, desc="sweep frames", unit="frame",
                        disable=not enabled)  # fmt: skip

    @contextmanager
    def watching(self, render_csv: Path, before: int) -> Iterator[None]:
        stop = threading.Event()
        seen = [before]

        def poll() -> None:
            while not stop.wait(1.0):
                n = _n_rendered(render_csv)
                if n > seen[0]:
                    self.bar.update(n - seen[0])
                    seen[0] = n

        t = threading.Thread(target=poll, daemon=True)
        t.start()
        try:
            yield
        finally:
            stop.set()
            t.join()
            n = _n_rendered(render_csv)
            self.bar.update(max(n - seen[0], 0))

    def close(self) -> None:
        self.bar.close()


def _n_rendered(render_csv: Path) -> int:
    try:
        return len(read_render_log(render_csv))
    except (OSError, InputError):
        return 0


def ensure_simulated(job: Job, spec: SweepSpec, out: Path) -> RunPaths:
    """The run directory of ``job``'s render, simulated if missing."""
    paths = RunPaths(out / "renders" / job.render_name)
    if not paths.config.is_file():
        simulate(job.cfg, spec.sweep.trajectory, paths.root, force=True, progress=False)
    return paths


def ensure_render(
    job: Job, spec: SweepSpec, out: Path, paths: RunPaths, bar: FrameProgress
) -> RunPaths:
    """The cached render of ``job`` in its simulated run ``paths``: rendered if missing,
    resumed if partial."""
    done = paths.root / "sweep-render.yaml"
    if done.is_file():
        return paths
    with bar.watching(paths.render_log, _n_rendered(paths.render_log)):
        if job.setting.renderer == "ideal":
            render_ideal(paths.root, spec.sweep.preset, spec.sweep.ideal_samples, progress=False)
        else:
            scene = scene_for(job.cfg, out / "scenes")
            launch_renderer(paths.root, spec.sweep.preset, scene=scene, progress=False)
    if not frames_complete(paths):
        raise InputError(f"{paths.root}: the render ended with frames missing; rerun the sweep")
    write_yaml_atomic(done, {"render_key": job.render_key, "inputs": render_inputs(
        job.cfg, spec.sweep.trajectory, spec.sweep.preset)})  # fmt: skip
    return paths


def _link_tree(src: Path, dst: Path) -> None:
    """``dst`` as hard links to every file of ``src`` (copies where links are not possible)."""
    for root, _dirs, files in os.walk(src):
        rel = Path(root).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for f in files:
            try:
                os.link(Path(root) / f, dst / rel / f)
            except OSError:
                shutil.copy2(Path(root) / f, dst / rel / f)


def _render_stats(paths: RunPaths) -> tuple[float, float]:
    """(mean render seconds per frame after the first, peak RSS [MiB]) of a render."""
    rows = [r.split(",") for _, r in sorted(read_render_log(paths.render_log).items())]
    seconds = [float(r[1]) for r in rows]
    rss = [float(r[5]) for r in rows]
    steady = seconds[1:] or seconds
    return float(np.mean(steady)), float(max(rss))


@dataclass(frozen=True)
class SettingResult:
    """One evaluated setting × seed."""

    row: SweepRow
    errors: FrameErrors  # its found frames' PnP errors (:func:`pnp_frame_errors`)
    flight: str  # the hash of its ground truth: the frames of one flight pair with each other


def run_setting(job: Job, spec: SweepSpec, out: Path, render: RunPaths, code: str) -> SettingResult:
    """Develop (if the sensor model is on) and evaluate ``job`` in its own run directory
    (``code``: the code revision, part of the stamp that lets a rerun skip it)."""
    calib_path, calib = calibrate(job.cfg, spec.sweep.preset, cache_dir=out / "calib",
                                  synthetic=spec.sweep.calibration == "synthetic")  # fmt: skip
    stamp = {"config_hash": job.config_hash, "render_key": job.render_key,
             "calibration": calib.get("key"), "code": code}  # fmt: skip
    run_dir = out / "settings" / job.name
    record = run_dir / "sweep-setting.yaml"
    old = read_record(record)
    flight = hashlib.sha256(render.groundtruth.read_bytes()).hexdigest()[:16]
    if old is not None and old.get("stamp") == stamp and "row" in old and ERRORS_KEY in old:
        kept = {int(t): (float(a), float(b), float(c)) for t, (a, b, c) in old[ERRORS_KEY].items()}
        return SettingResult(SweepRow(**old["row"]), kept, flight)
    with atomic_dir(run_dir) as tmp:
        _link_tree(render.root, tmp)
        tmp_paths = RunPaths(tmp)
        stored = yaml.safe_load(render.config.read_text())
        stored["config"] = config_to_dict(job.cfg)
        (tmp / "sweep-render.yaml").unlink(missing_ok=True)
        write_yaml_atomic(tmp_paths.config, stored)
        if job.cfg.imaging.enabled:
            develop_run(tmp, progress=False)
        res = evaluate(tmp, vision="frames", progress=False, plots=False, name=job.name,
                       calibration=calib_path, calib_cache=out / "calib")  # fmt: skip
        plan = plan_render(tmp, spec.sweep.preset)
        truth = true_corners_px(plan, job.cfg)
        corners = corner_errors(read_corners(corners_path(tmp_paths)), truth)
        poses = res.evaluation.vision.poses
        errors = {} if poses is None else pnp_frame_errors(
            tmp_paths, job.cfg, plan, truth, calib_path, poses)  # fmt: skip
        row = make_row(job, res.metrics_path, calib, corners, _render_stats(render), errors)
        write_yaml_atomic(tmp / "sweep-setting.yaml", {"stamp": stamp, "row": to_plain(row),
                          ERRORS_KEY: {t: list(e) for t, e in errors.items()}})  # fmt: skip
    return SettingResult(row, errors, flight)


def pnp_frame_errors(
    paths: RunPaths, cfg: Config, plan: RenderPlan, truth: Mapping[int, FloatArray],
    calibration: Path, poses: VisionPoses,
) -> FrameErrors:  # fmt: skip
    """Each found frame's PnP body position errors [m]: (against the truth, against the
    **model's floor**, the floor against the truth).

    The floor (:func:`pipeline.vision.pnp.floor_pose`) is the pose the same PnP (the
    calibration's K and distortion, the planar board, the nominal mount) gives on the true
    corners ``truth`` (:func:`true_corners_px`): what the planar model misses (the print's
    curl, sag and lift) and the calibration's error, with no render or detector error. The
    vision pose against it is what the render and the detector cost.
    """
    cal = read_calibration(calibration, cfg.vision.calibration.distortion)
    corners_W, T_BC = board_corners_W(cfg.board), T_B_C(cfg.camera)
    e = vision_errors(poses, read_groundtruth(paths))
    T_W_C = {f.timestamp_ns: f.T_W_C for f in plan.frames}
    out: FrameErrors = {}
    for t, i, dp in zip(e.timestamps_ns, e.frames, e.dp_W_m):
        floor = floor_pose(truth[int(t)], T_W_C[int(t)], corners_W, cal.K, cal.dist, T_BC,
                           cfg.vision.pnp_method)  # fmt: skip
        p_true = poses.p_WB[i] - dp
        out[int(t)] = (float(np.linalg.norm(dp)), float(np.linalg.norm(poses.p_WB[i] - floor.p_WB)),
                       float(np.linalg.norm(floor.p_WB - p_true)))  # fmt: skip
    return out


def true_corners_px(plan: RenderPlan, cfg: Config) -> dict[int, FloatArray]:
    """Each frame's true corners (the curled print's) [px] by timestamp [ns], projected through
    the true camera (the pose each frame was rendered from, the true K and lens)."""
    dist = np.asarray(cfg.camera.distortion_k1_k2_p1_p2_k3, float)
    corners_W = board_corners_true_W(cfg.board)
    return {f.timestamp_ns: project_corners(plan.intrinsics.K, dist, f.T_W_C, corners_W)
            for f in plan.frames}  # fmt: skip


def make_row(
    job: Job, metrics_json: Path, calib: Mapping[str, Any], corners: CornerErrors,
    render: tuple[float, float], errors: FrameErrors,
) -> SweepRow:  # fmt: skip
    """The sweep's row of one evaluated setting (``errors``: :func:`pnp_frame_errors`)."""
    e = np.array(list(errors.values()), dtype=float).reshape(-1, 3)
    rms_mm = 1e3 * np.sqrt(np.mean(e**2, axis=0)) if len(e) else np.full(3, np.nan)
    doc = json.loads(metrics_json.read_text())
    vis, ekf, hyb = doc["vision"], doc["methods"]["ekf"], doc["methods"]["hybrid"]
    acc = vis.get("accuracy") or {}
    fit = (
        calib["fit"]
        if job.cfg.vision.calibration.distortion == "fixed_zero"
        else calib["free_distortion"]
    )
    fx_true = float(calib["truth"]["K"][0][0])
    nan = float("nan")
    return SweepRow(
        setting=job.setting.name, seed=job.seed, render_key=job.render_key,
        detection_rate=float(vis["detection_rate"]),
        reproj_rms_px=float((vis.get("reproj_rms_px") or {}).get("p50", nan)),
        corner_mean_px=corners.mean_px, corner_rms_px=corners.rms_px, corner_p95_px=corners.p95_px,
        scale_error_pct=corners.scale_error_pct, scale_error_std_pct=corners.scale_error_std_pct,
        pnp_position_rms_mm=1e3 * float(acc.get("position_rms_m", nan)),
        pnp_attitude_rms_mrad=1e3 * float(acc.get("attitude_rms_rad", nan)),
        pnp_render_rms_mm=float(rms_mm[1]), pnp_floor_rms_mm=float(rms_mm[2]),
        ekf_position_mm=1e3 * float(ekf["position_norm"]["mean"]),
        ekf_attitude_deg=float(ekf["orientation_deg"]["mean"]),
        ekf_nees_pose=float(ekf["nees"]["pose"]["mean"]),
        hybrid_position_mm=1e3 * float(hyb["position_norm"]["mean"]),
        hybrid_attitude_deg=float(hyb["orientation_deg"]["mean"]),
        calib_rms_px=float(fit["rms_px"]),
        calib_fx_error_pct=100.0 * (float(fit["K"][0][0]) / fx_true - 1.0),
        render_s_per_frame=render[0], render_rss_mib=render[1], renderer=job.setting.renderer,
    )  # fmt: skip


def baseline_ratios(
    jobs: Sequence[Job], results: Sequence[SettingResult], baseline: str
) -> list[BaselineRatio]:
    """Each setting's PnP position errors against the ``baseline`` setting's
    (:func:`pipeline.metrics.paired_rms_ratio`) over the frames that both found of the same
    flight (the same ground truth: a setting that changes the flight, another height say,
    pairs with none): against the truth and against the model's floor
    (:func:`pnp_frame_errors`)."""
    ref = {(r.flight, t): err for j, r in zip(jobs, results) if j.setting.name == baseline
           for t, err in r.errors.items()}  # fmt: skip
    pairs: dict[str, list[tuple[float, float, float, float]]] = {}
    for j, r in zip(jobs, results):
        if j.setting.name != baseline:
            got = pairs.setdefault(j.setting.name, [])
            got += [(err[0], ref[(r.flight, t)][0], err[1], ref[(r.flight, t)][1])
                    for t, err in r.errors.items() if (r.flight, t) in ref]  # fmt: skip
    out = []
    for name, p in pairs.items():
        a = np.array(p, dtype=float).reshape(-1, 4)
        if len(a) == 0:
            out.append(BaselineRatio(name, None, None))
            continue
        out.append(BaselineRatio(name, paired_rms_ratio(a[:, 0], a[:, 1]),
                                 paired_rms_ratio(a[:, 2], a[:, 3])))  # fmt: skip
    return out


def run_sweep(spec_path: Path, out: Path | None = None, *, progress: bool = True) -> Path:
    """Run the sweep of ``spec_path`` into ``out`` (default ``runs/sweeps/<file stem>``).

    Returns the results CSV. Raises UserError on a bad sweep file or a failed stage.
    """
    spec = load_sweep_spec(spec_path)
    jobs = resolve_jobs(spec, str(spec_path))
    out = Path(out) if out is not None else Path("runs/sweeps") / Path(spec_path).stem
    renders: dict[str, Job] = {}
    for job in jobs:
        renders.setdefault(job.render_name, job)
    runs = {name: ensure_simulated(job, spec, out) for name, job in renders.items()}
    total = sum(len(read_cam_index(paths.cam)[0]) for paths in runs.values())
    done = sum(_n_rendered(paths.render_log) for paths in runs.values())
    log.info(
        "%s: %d settings × %d seeds, %d distinct renders, %d frames (%d done)",
        spec_path, len(spec.settings), len(spec.sweep.seeds), len(renders), total, done,
    )  # fmt: skip
    bar = FrameProgress(total, done, progress)
    try:
        rendered = {
            name: ensure_render(job, spec, out, runs[name], bar) for name, job in renders.items()
        }
    finally:
        bar.close()
    code = code_revision()
    results = [
        run_setting(job, spec, out, rendered[job.render_name], code)
        for job in tqdm(jobs, desc="sweep settings", unit="setting", disable=not progress)
    ]
    rows = [r.row for r in results]
    ratios = None if spec.sweep.baseline is None else baseline_ratios(
        jobs, results, spec.sweep.baseline)  # fmt: skip
    title = f"Sweep {Path(spec_path).name}"
    b = spec.sweep
    conditions = (f"`{b.preset}` preset, {b.trajectory} {b.duration_s:g} s, seeds "
                  f"{', '.join(map(str, b.seeds))}, code {code}")  # fmt: skip
    with atomic_dir(out / "plots") as tmp:  # the folder whole: a killed sweep leaves no half
        plots = write_sweep_plots(tmp, rows, title, conditions)
    write_yaml_atomic(out / "sweep.yaml", {
        "sweep_file": load_yaml(spec_path), "provenance": provenance(),
        "jobs": [{"setting": j.setting.name, "seed": j.seed, "run": f"settings/{j.name}",
                  "render": f"renders/{j.render_name}", "config_hash": j.config_hash}
                 for j in jobs],
    })  # fmt: skip
    write_text_atomic(out / "results.csv", sweep_csv(rows))
    write_text_atomic(out / "report.md",
                      render_sweep_report(title, spec_path.name, rows, plots, ratios,
                                          spec.sweep.baseline))  # fmt: skip
    return out / "results.csv"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", required=True, type=Path, help="sweep file (configs/sweep-*.yaml)")
    p.add_argument("--out", type=Path, help="output directory (default runs/sweeps/<file stem>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run_cli(args: argparse.Namespace) -> int:
    if not args.config.is_file():
        raise ConfigError(f"{args.config}: sweep file not found")
    csv = run_sweep(args.config, args.out, progress=not args.no_progress)
    print(f"wrote {csv}, {csv.with_name('report.md')} and {csv.with_name('plots')}/")
    return 0
