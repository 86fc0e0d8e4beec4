"""The vehicle's shadow: from which sun elevation it is in the downward camera's view.

A hover at the default 3 m over the board (the view about 2.4 × 1.35 m), the sun's azimuth
along the image's long side (+x_W, the body's x) and along its short side (+y_W), elevations
from 55° to 88°: each frame rendered with the vehicle and without it (the `test` preset,
320 × 180, no sensor model); the shadowed pixels are those the vehicle darkens below 0.6 of
their light. Geometry says the shadow's centre is 3 m / tan(elevation) from the nadir, so in
view above atan(3 / 1.2) = 68.2° along the long side and atan(3 / 0.675) = 77.3° along the
short side, and its tips (0.39 m from the centre: arm and propeller) from about 62° and 70.5°.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline.config import load_config
from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
from pipeline.stages.common import launch_renderer
from pipeline.stages.simulate import simulate

ELEVATIONS_DEG = (55.0, 60.0, 63.0, 66.0, 69.0, 72.0, 75.0, 78.0, 81.0, 85.0, 88.0)
AZIMUTHS_DEG = {"long side (+x)": 0.0, "short side (+y)": 90.0}
#: the arm's tip and the propeller's radius beyond the body's centre [m]
TIP_M = 0.26 + 0.127


def shadow_fraction(work: Path, elevation: float, azimuth: float) -> float:
    """The fraction of the frame the vehicle's shadow darkens (see the module docstring)."""
    frames = {}
    for on in (True, False):
        run = work / f"el{elevation:g}-az{azimuth:g}-{'on' if on else 'off'}"
        cfg = load_config(overrides={
            "world": {"sun_elevation_deg": elevation, "sun_azimuth_deg": azimuth},
            "airframe": {"enabled": on}, "imaging": {"enabled": False},
            "disturbances": {"wind": {"mean_W_m_s": [0.0, 0.0, 0.0], "turbulence": "none"}},
        })  # fmt: skip
        simulate(cfg, "hover", run, 0.3, progress=False)
        cam = RunPaths(run).cam
        (t, *_) = read_cam_index(cam)[0]
        write_cam_index(cam, np.array([t]))
        launch_renderer(run, "test", progress=False)
        png = RunPaths(run).frame(int(t))
        frames[on] = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).astype(float) + 1.0
    return float(np.mean(frames[True] / frames[False] < 0.6))


def main(out_dir: Path) -> str:
    work = out_dir / "shadow-runs"
    shutil.rmtree(work, ignore_errors=True)
    rows: dict[str, dict[str, float]] = {}
    for side, az in AZIMUTHS_DEG.items():
        rows[side] = {f"{el:g}": shadow_fraction(work, el, az) for el in ELEVATIONS_DEG}
    cfg = load_config()
    altitude = cfg.sim.altitude_m
    half_long = altitude * 0.5 * cfg.camera.sensor_width_mm / cfg.camera.focal_length_mm
    out: dict[str, Any] = {"altitude_m": altitude, "shadow_fraction": rows}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "shadow.json").write_text(json.dumps(out, indent=2))
    head = "| sun elevation | " + " | ".join(f"{el:g}°" for el in ELEVATIONS_DEG) + " |"
    lines = [
        "## The vehicle's shadow in view",
        f"Hover at {altitude:g} m, `test` preset: the percentage of the frame in the "
        "vehicle's shadow (its pixels below 0.6 of their light without the vehicle).",
        "",
        head,
        "|---" * (len(ELEVATIONS_DEG) + 1) + "|",
    ]
    for side, r in rows.items():
        lines.append(f"| sun along the {side} | " + " | ".join(f"{100 * v:.1f}" for v in r.values())
                     + " |")  # fmt: skip
    for side, half in (("long", half_long), ("short", half_long * 9 / 16)):
        centre = math.degrees(math.atan(altitude / half))
        tips = math.degrees(math.atan(altitude / (half + TIP_M)))
        lines.append(f"\nGeometry, {side} side: the tips from {tips:.1f}°, the centre from "
                     f"{centre:.1f}°.")  # fmt: skip
    return "\n".join(lines)
