"""Where the default world's `fast` frame goes: the preset's and the world's costly settings
taken away one at a time, against the default `fast` frame in the same run.

The default hover at 3 m, one process per variant, ``FRAMES`` frames after the first (which
pays the scene synchronisation). Two times a frame: Cycles' own (the render log's seconds) and
the whole frame's (between one frame's PNG and the next, its last file: Cycles, the passes, a
supersampled frame's reduction and every file written); the develop step of the sensor model
runs after and is timed apart. The variants run in turn ``ROUNDS`` times, and each round's
ratios are to that round's default: this VM's speed drifts by up to 2 x within minutes.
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

FRAMES = 6
ROUNDS = 2
VARIANTS: dict[str, dict[str, Any]] = {
    "the default `fast` (2 x 2 sub-pixels of one sample, the default world)": {},
    "the former `fast` (4 samples, OpenImageDenoise balanced)": {"render": {"presets": {"fast": {
        "samples": 4, "supersample": 1, "denoiser": "openimagedenoise",
        "denoiser_quality": "balanced", "denoiser_prefilter": "fast",
    }}}},
    "4 samples, no denoiser": {"render": {"presets": {"fast": {"samples": 4, "supersample": 1}}}},
    "no vehicle": {"airframe": {"enabled": False}},
    "uniform sky (the paper's light)": {"world": {"sky_model": "uniform"}},
    "a Lambertian print": {"board": {"specular_level": 0.0, "toner_specular_level": 0.0}},
    "the paper profile's `fast` settings": {"render": {"presets": {"fast": {
        "motion_blur": False, "shutter_s": 0.0, "samples": 1, "supersample": 1,
        "adaptive_threshold": 0.0, "board_texels_per_square": 16,
        "texture_interpolation": "Cubic", "denoiser": "none",
    }}}},
}  # fmt: skip


def _seconds(work: Path, i: int, overrides: dict[str, Any]) -> tuple[float, float, float]:
    """(render s/frame, whole frame s/frame, develop s/frame) of one variant."""
    cfg = load_config(overrides=overrides)
    run = work / f"v{i}"
    simulate(cfg, "hover", run, 0.1 * FRAMES + 0.05, progress=False)
    launch_renderer(run, "fast", progress=False)
    paths = RunPaths(run)
    log = read_render_log(paths.render_log)
    render = float(np.mean([float(row.split(",")[1]) for _, row in sorted(log.items())][1:]))
    # a frame's PNG is its last file: the times between them are whole frames
    done = sorted(p.stat().st_mtime_ns for p in paths.cam_frames.glob("*.png"))
    frame = float(np.mean(np.diff(done))) * 1e-9
    develop = float("nan")
    if cfg.imaging.enabled:
        t0 = time.perf_counter()
        develop_run(run, progress=False)
        develop = (time.perf_counter() - t0) / (FRAMES + 1)
    return render, frame, develop


def main(out_dir: Path) -> str:
    work = out_dir / "fast-cost-runs"
    shutil.rmtree(work, ignore_errors=True)
    t0 = time.perf_counter()
    # the variants in turn, ROUNDS times: a machine whose speed drifts slows a round's
    # variants alike, so each is compared with the default of its own round
    rounds = [{name: _seconds(work, k * len(VARIANTS) + i, o)
               for i, (name, o) in enumerate(VARIANTS.items())} for k in range(ROUNDS)]  # fmt: skip
    default = next(iter(VARIANTS))
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "fast_cost.json").write_text(json.dumps(rounds, indent=2))
    lines = [
        "## Where the default `fast` frame goes",
        f"The default hover at 3 m, {FRAMES} frames after the first, one process per variant, "
        f"the variants in turn {ROUNDS} times ({time.perf_counter() - t0:.0f} s in all); render "
        "= Cycles' own time, frame = the whole frame's (from one frame's PNG to the next: the "
        "passes, the sub-pixels' reduction, the files), each round's × default against the "
        "default of that round; develop = the sensor model after the render.",
        "",
        "| variant | render s/frame | × default | frame s/frame | × default | develop s/frame |",
        "|---|---|---|---|---|---|",
    ]
    for name in VARIANTS:
        cells = [" / ".join(f"{r[name][0]:.2f}" for r in rounds),
                 " / ".join(f"{r[name][0] / r[default][0]:.2f}" for r in rounds),
                 " / ".join(f"{r[name][1]:.2f}" for r in rounds),
                 " / ".join(f"{r[name][1] / r[default][1]:.2f}" for r in rounds),
                 " / ".join(f"{r[name][2]:.2f}" for r in rounds)]  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
