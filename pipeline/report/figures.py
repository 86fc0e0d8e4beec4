"""The figures of one evaluated run (``RUN/plots/``), written as one directory swap.

Every figure's title is :func:`run_title`: the run, its flight, seed and vision source, and the
conditions it was flown and scored under.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pipeline import metrics as M
from pipeline.board import board_corners_true_W, board_corners_W, board_outline_W
from pipeline.camera import T_B_C, camera_pose, intrinsics, project
from pipeline.config import Config
from pipeline.estimators.common import GroundTruth
from pipeline.estimators.runner import Evaluation
from pipeline.files import rundir
from pipeline.files.atomic import atomic_dir
from pipeline.files.rundir import RunPaths
from pipeline.files.visionfiles import corners_path, read_corners
from pipeline.geometry import FloatArray
from pipeline.report import plots
from pipeline.vision.poses import VisionPoses

#: how each ``estimators.ekf.initialisation`` reads in a title
STARTS = {"truth": "estimators start on the true state", "sensors": "cold start"}


def run_title(ev: Evaluation, duration_s: float) -> str:
    """The title of every figure of ``ev``: the run and its conditions (two lines).

    The run's name, trajectory, ``duration_s`` [s], seed and vision source; under it the wind,
    what the controller flies on and how the estimators start (``Config.conditions()``; the
    report lists the rest). It names no estimator: each figure labels its own curves.
    """
    seed = "seed ?" if ev.seed is None else f"seed {ev.seed}"
    head = (
        f"run {ev.run_name}: {ev.trajectory} flight, {duration_s:g} s, {seed}, "
        f"vision: {ev.vision.source}"
    )
    c = ev.conditions
    if not c:
        return head
    start = STARTS.get(str(c["start"]), f"start: {c['start']}")
    return f"{head}\n{c['wind']}; controller on the {c['feedback']}; {start}"


def write_plots(paths: RunPaths, cfg: Config, gt: GroundTruth, ev: Evaluation) -> list[str]:
    """Render every figure of ``ev`` into a temporary directory, then swap it onto ``RUN/plots``.

    Returns the PNG file names written.
    """
    final = paths.root / "plots"
    with atomic_dir(final) as tmp:
        make_plots(tmp, paths, cfg, gt, ev)
        names = sorted(p.name for p in tmp.glob("*.png"))
    return names


def make_plots(
    plot_dir: Path, paths: RunPaths, cfg: Config, gt: GroundTruth, ev: Evaluation
) -> None:
    """Write the figures of ``ev`` into ``plot_dir`` (a fresh directory), titled by run_title."""
    title = run_title(ev, float(gt.t_s[-1] - gt.t_s[0]) if len(gt.t_s) else 0.0)
    ests: dict[str, FloatArray] = {}
    for method, r in ev.methods.items():
        idx = M.match_timestamps(gt.timestamps_ns, r.estimate.timestamps_ns, method)
        if r.metrics.n_matched == len(gt.timestamps_ns):
            ests[method] = r.estimate.p_W[idx.est_index]
    plots.plot_axis_errors(plot_dir / "position_error_xyz.png", gt.t_s, gt.p_W, ests, title)
    plots.plot_top_view(plot_dir / "top_view.png", gt.p_W, ests, board_outline_W(cfg.board), title)
    poses = ev.vision.poses
    if poses is not None and rundir.frames_present(paths):
        sheet = contact_frames(
            paths, cfg, gt, poses, cfg.estimators.evaluation.contact_sheet_frames
        )
        if sheet:
            plots.contact_sheet(plot_dir / "contact_sheet.png", sheet, title)


def contact_frames(
    paths: RunPaths, cfg: Config, gt: GroundTruth, poses: VisionPoses, n: int
) -> list[plots.SheetFrame]:
    """Tiles of the contact sheet: ``n`` frames spread over the run, found ones first."""
    order = np.concatenate([np.flatnonzero(poses.found), np.flatnonzero(~poses.found)])
    pick = (
        sorted(order[np.linspace(0, len(order) - 1, min(n, len(order))).astype(int)])
        if len(order)
        else []
    )
    corners_W = board_corners_W(cfg.board)  # the plane PnP fits
    true_W = board_corners_true_W(cfg.board)  # the print's surface
    T_BC = T_B_C(cfg.camera)
    detected = read_corners(corners_path(paths))
    tiles: list[plots.SheetFrame] = []
    for j in pick:
        t = int(poses.timestamps_ns[j])
        img = cv2.imread(str(paths.frame(t)), cv2.IMREAD_COLOR)
        if img is None:
            continue  # a missing/corrupt frame is already recorded in poses.csv's reason
        h, w = img.shape[:2]
        K = intrinsics(cfg.camera, w, h).K
        k = int(np.searchsorted(gt.timestamps_ns, t))
        uv_true = project(K, camera_pose(gt.p_W[k], gt.q_WB[k], T_BC), true_W)
        found = bool(poses.found[j])
        uv_vis = None
        if found:
            uv_vis = project(K, camera_pose(poses.p_WB[j], poses.q_WB[j], T_BC), corners_W)
        label = f"{t * 1e-9:.1f} s: {poses.reason[j]}"
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        tiles.append(plots.SheetFrame(rgb, label, uv_true, uv_vis, detected.get(t), found))
    return tiles
