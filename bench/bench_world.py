"""The world's elements: what each costs a `fast` frame, against the bare world in the same run.

The default hover at 3 m (its first ``FRAMES`` frames after the first, which also pays the
scene synchronisation), rendered at `fast` (640 × 360, one sample, denoised) in one process per
world: the bare world (a flat print, no vehicle, a clear sky, a clean asphalt with nothing on
it), then each element added alone, each other ground bare, then all of them (the default
world). The sensor model is off (it is not the renderer's
cost). Figures are seconds a frame and the ratio to the bare world of this run.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import load_config
from pipeline.files.renderplan import read_render_log
from pipeline.files.rundir import RunPaths
from pipeline.stages.common import launch_renderer
from pipeline.stages.simulate import simulate

FRAMES = 6
CLEAN = {
    "cloud_cover": 0.0,
    "ground_wear": 0.0,
    "ground_marking_offset_m": 0.0,
    "clutter_density_m2": 0.0,
    "curb_distance_m": 0.0,
}
BARE = {"board": {"curl_m": 0.0, "sag_m": 0.0, "waviness_m": 0.0},
        "airframe": {"enabled": False}, "world": CLEAN}  # fmt: skip
WORLDS: dict[str, dict[str, Any]] = {
    "bare (flat print, no vehicle, clear, clean asphalt)": BARE,
    "+ the vehicle": {**BARE, "airframe": {"enabled": True}},
    "+ the curled print (3, 1, 0.5 mm)": {**BARE, "board": {}},
    "+ clouds (cover 0.4)": {**BARE, "world": {**CLEAN, "cloud_cover": 0.4}},
    "+ wear and a line": {**BARE, "world": {**CLEAN, "ground_wear": 0.5,
                                             "ground_marking_offset_m": 1.6}},
    "+ clutter (0.8 /m²) and a kerb": {**BARE, "world": {**CLEAN, "clutter_density_m2": 0.8,
                                                          "curb_distance_m": 2.2}},
    "concrete slabs (bare)": {**BARE, "world": {**CLEAN, "ground_texture": "concrete"}},
    "a lawn of tufts (bare)": {**BARE, "world": {**CLEAN, "ground_texture": "grass"}},
    "gravel (bare)": {**BARE, "world": {**CLEAN, "ground_texture": "gravel"}},
    "a tiled floor (bare)": {**BARE, "world": {**CLEAN, "ground_texture": "floor"}},
    "all (the default world + clouds 0.4)": {"world": {"cloud_cover": 0.4}},
}  # fmt: skip


def seconds_per_frame(work: Path, name: str, overrides: dict[str, Any]) -> float:
    """Mean render seconds of the frames after the first of one world (module docstring)."""
    run = work / name.split(" (")[0].replace(" ", "-").replace("+", "plus")
    cfg = load_config(overrides={**overrides, "imaging": {"enabled": False}})
    simulate(cfg, "hover", run, 0.1 * FRAMES + 0.05, progress=False)
    launch_renderer(run, "fast", progress=False)
    log = read_render_log(RunPaths(run).render_log)
    seconds = [float(row.split(",")[1]) for _, row in sorted(log.items())]
    return float(np.mean(seconds[1:]))


def main(out_dir: Path) -> str:
    work = out_dir / "world-runs"
    shutil.rmtree(work, ignore_errors=True)
    t0 = time.perf_counter()
    rows = {name: seconds_per_frame(work, name, o) for name, o in WORLDS.items()}
    base = rows[next(iter(WORLDS))]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "world.json").write_text(json.dumps({"s_per_frame": rows}, indent=2))
    lines = [
        "## The world's elements at `fast`",
        f"The default hover at 3 m, {FRAMES} frames after the first, one process per world "
        f"({time.perf_counter() - t0:.0f} s in all).",
        "",
        "| world | s/frame | × bare |",
        "|---|---|---|",
    ]
    lines += [f"| {name} | {s:.2f} | {s / base:.2f} |" for name, s in rows.items()]
    return "\n".join(lines)
