"""Where the default world's `fast` frame goes: the preset's and the world's costly settings
taken away one at a time, against the default `fast` frame in the same run.

The default hover at 3 m, ``FRAMES`` frames after the first (which pays the scene
synchronisation), one process per variant; the render log's seconds a frame (the renderer's
own time: the develop step of the sensor model runs after and is timed apart, in Python).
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
from pipeline.stages.develop import develop_run
from pipeline.stages.simulate import simulate

FRAMES = 4
VARIANTS: dict[str, dict[str, Any]] = {
    "the default `fast` (one denoised sample, the default world)": {},
    "no denoiser": {"render": {"presets": {"fast": {"denoiser": "none"}}}},
    "no vehicle": {"airframe": {"enabled": False}},
    "uniform sky (the paper's light)": {"world": {"sky_model": "uniform"}},
    "a Lambertian print": {"board": {"specular_level": 0.0, "toner_specular_level": 0.0}},
    "the paper profile's `fast` settings": {"render": {"presets": {"fast": {
        "motion_blur": False, "shutter_s": 0.0, "samples": 1, "adaptive_threshold": 0.0,
        "board_texels_per_square": 16, "texture_interpolation": "Cubic", "denoiser": "none",
    }}}},
}  # fmt: skip


def _seconds(work: Path, i: int, overrides: dict[str, Any]) -> tuple[float, float]:
    """(render s/frame, develop s/frame) of one variant."""
    run = work / f"v{i}"
    cfg = load_config(overrides=overrides)
    simulate(cfg, "hover", run, 0.1 * FRAMES + 0.05, progress=False)
    launch_renderer(run, "fast", progress=False)
    log = read_render_log(RunPaths(run).render_log)
    render = float(np.mean([float(row.split(",")[1]) for _, row in sorted(log.items())][1:]))
    develop = float("nan")
    if cfg.imaging.enabled:
        t0 = time.perf_counter()
        develop_run(run, progress=False)
        develop = (time.perf_counter() - t0) / (FRAMES + 1)
    return render, develop


def main(out_dir: Path) -> str:
    work = out_dir / "fast-cost-runs"
    shutil.rmtree(work, ignore_errors=True)
    t0 = time.perf_counter()
    rows = {name: _seconds(work, i, o) for i, (name, o) in enumerate(VARIANTS.items())}
    base = rows[next(iter(VARIANTS))][0]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "fast_cost.json").write_text(json.dumps(rows, indent=2))
    lines = [
        "## Where the default `fast` frame goes",
        f"The default hover at 3 m, {FRAMES} frames after the first, one process per variant "
        f"({time.perf_counter() - t0:.0f} s in all); develop = the sensor model after the render.",
        "",
        "| variant | render s/frame | × default | develop s/frame |",
        "|---|---|---|---|",
    ]
    lines += [f"| {n} | {r:.2f} | {r / base:.2f} | {d:.2f} |" for n, (r, d) in rows.items()]
    return "\n".join(lines)
