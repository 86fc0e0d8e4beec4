"""Rendering: seconds per frame of every preset, frames per hour, and the render process's memory.

Every preset renders a few frames of the hover set-point view (3 m above the board) at its own
resolution in one ``python -m blender.render`` process each, all in this run; the first frame of
a process also pays the scene synchronisation, so steady-state figures use the frames after it.
Memory: one process renders 200 tiny frames; its resident set size after frame 10 and after
frame 200 (from ``render.csv``) shows whether a long render loop grows.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import REPO_ROOT, Config, load_config
from pipeline.files.renderplan import read_render_log, write_pose_run
from pipeline.geometry import euler321_to_quat

#: Frames rendered per preset (the slow ones are kept to one or two).
FRAMES = {"test": 3, "fast": 3, "paper": 1, "high": 1}
MEMORY_FRAMES = 200
MEMORY_PRESET = {
    "width_px": 64, "height_px": 36, "samples": 1, "sampling_pattern": "sobol",
    "adaptive_threshold": 0.0, "denoiser": "none",
    "pixel_filter": "box", "pixel_filter_width_px": 1.0, "texture_interpolation": "Linear",
    "board_texels_per_square": 0, "max_bounces": 1, "motion_blur": False, "shutter_s": 0.0,
    "exposure_ev": 0.0, "view_transform": "Standard", "depth": True,
}  # fmt: skip


def _hover_run(run_dir: Path, cfg: Config, n: int) -> None:
    """``n`` poses near the hover set-point (small attitude wobble, so frames differ)."""
    k = np.arange(n)
    p_W = np.column_stack([0.02 * np.sin(k), 0.02 * np.cos(k), np.full(n, cfg.sim.altitude_m)])
    q_WB = euler321_to_quat(0.02 * np.sin(0.7 * k), 0.02 * np.cos(0.5 * k), 0.05 * k)
    shutil.rmtree(run_dir, ignore_errors=True)
    write_pose_run(run_dir, cfg, p_W, q_WB, cycles_seed=1)


def _render(run_dir: Path, preset: str) -> tuple[list[float], list[float], float]:
    """Render in a fresh process; (render seconds per frame, RSS per frame [MiB], wall [s])."""
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "blender.render", "--run", str(run_dir), "--preset", preset,
           "--no-progress"]  # fmt: skip
    subprocess.run(cmd, cwd=REPO_ROOT, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    rows = [read_render_log(run_dir / "mav0/cam0/render.csv")[t] for t in
            sorted(read_render_log(run_dir / "mav0/cam0/render.csv"))]  # fmt: skip
    seconds = [float(r.split(",")[1]) for r in rows]
    rss = [float(r.split(",")[5]) for r in rows]
    return seconds, rss, wall


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))


def main(out_dir: Path) -> str:
    out_dir = Path(out_dir)
    work = out_dir / "render-runs"
    cfg = load_config()
    result: dict[str, Any] = {"load_average_1min_before": os.getloadavg()[0]}

    mem_cfg = load_config(overrides={"render": {"presets": {"bench_tiny": MEMORY_PRESET}}})
    mem_run = work / "memory"
    _hover_run(mem_run, mem_cfg, MEMORY_FRAMES)
    mem_seconds, rss, mem_wall = _render(mem_run, "bench_tiny")
    memory = {
        "frames": MEMORY_FRAMES,
        "resolution": [MEMORY_PRESET["width_px"], MEMORY_PRESET["height_px"]],
        "rss_after_10_MiB": rss[9],
        "rss_after_200_MiB": rss[-1],
        "growth_MiB_per_100_frames": (rss[-1] - rss[9]) / (len(rss) - 10) * 100.0,
        "s_per_frame": float(np.mean(mem_seconds[1:])),
        "process_wall_s": mem_wall,
    }
    result["memory"] = memory
    print(f"  memory: {memory}", flush=True)

    presets: dict[str, Any] = {}
    result["presets"] = presets
    for name, preset in cfg.render.presets.items():
        n = FRAMES.get(name, 2)
        run = work / name
        _hover_run(run, cfg, n)
        seconds, _, wall = _render(run, name)
        steady = seconds[1:] if len(seconds) > 1 else seconds
        presets[name] = {
            "resolution": [preset.width_px, preset.height_px],
            "samples": preset.samples,
            "frames": n,
            "first_frame_s": seconds[0],
            "s_per_frame": float(np.mean(steady)),
            "frames_per_hour": 3600.0 / float(np.mean(steady)),
            "process_wall_s": wall,
        }
        print(f"  {name}: {presets[name]}", flush=True)
        _write_json(out_dir / "render.json", result)
    result["load_average_1min_after"] = os.getloadavg()[0]
    _write_json(out_dir / "render.json", result)
    base = presets["fast"]["s_per_frame"] if "fast" in presets else None

    lines = [
        "## Rendering (Cycles CPU)",
        "",
        "Hover view, 3 m above the board; steady state excludes each process's first frame "
        "(scene synchronisation) where a preset renders more than one frame. Ratios against "
        "the `fast` preset, measured in the same run; 1-minute load average "
        f"{result['load_average_1min_before']:.1f} before, {result['load_average_1min_after']:.1f} "
        f"after, on {os.cpu_count()} CPUs.",
        "",
        "| preset | resolution | samples | frames | 1st frame [s] | s/frame | frames/h | × fast |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, p in presets.items():
        ratio = f"{p['s_per_frame'] / base:.1f}" if base else "n/a"
        lines.append(
            f"| {name} | {p['resolution'][0]}×{p['resolution'][1]} | {p['samples']} "
            f"| {p['frames']} "
            f"| {p['first_frame_s']:.2f} | {p['s_per_frame']:.2f} | {p['frames_per_hour']:.0f} "
            f"| {ratio} |"
        )
    lines += [
        "",
        f"Memory of one render process over {MEMORY_FRAMES} frames at "
        f"{memory['resolution'][0]}×{memory['resolution'][1]}: "
        f"RSS {memory['rss_after_10_MiB']:.1f} MiB after 10 frames, "
        f"{memory['rss_after_200_MiB']:.1f} MiB after 200 "
        f"({memory['growth_MiB_per_100_frames']:+.2f} MiB per 100 frames).",
    ]
    return "\n".join(lines)
