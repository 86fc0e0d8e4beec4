"""A distorted lens through the whole chain: Cycles views, develop's lens and sensor noise, and
the calibration's free-distortion fit (moved here from the test suite: 32 views at 640 × 360
cost 100 CPU-s; the suite keeps the same fit on synthetic views).

32 rendered views of the mesh board at 4 samples, the sensor's noise without its look (no colour
filter, vignetting, fixed pattern, OLPF), the print matte and without fibres (the toner's sheen
moves p2 by 2.4e-4 — a glossy target's own bias, not the lens model's). The coefficients must
come back within k1 4e-3, p1 and p2 2e-4 (20 views put p1 2.3e-4 off, 2026-12-24), the image of
the central 60 % of the frame within 0.2 px, the free fit's RMS under 0.25 px and the
zero-distortion fit's at least 1.5 × it.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from pipeline.config import load_config
from pipeline.stages.calibrate import calibrate

TRUE_LENS = (-0.08, 0.02, 0.0006, -0.0004, 0.0)
W, H = 640, 360
PLAIN_SENSOR = {
    "color_filter": "rgb", "white_balance": "none", "vignetting_cos4": False,
    "vignetting_mechanical_depth": 0.0, "prnu_pct": 0.0, "dsnu_e": 0.0, "dark_current_e_s": 0.0,
    "hot_pixel_fraction": 0.0, "olpf_px": 0.0,
}  # fmt: skip


def measure(n_views: int = 32) -> dict[str, float]:
    cfg = load_config(overrides={
        "render": {"presets": {"test": {"width_px": W, "height_px": H, "samples": 4,
                                        "board_texels_per_square": 0,
                                        "texture_interpolation": "Linear"}}},
        "camera": {"distortion_k1_k2_p1_p2_k3": list(TRUE_LENS)},
        "vision": {"calibration": {"n_images": n_views}},
        "imaging": PLAIN_SENSOR,
        "board": {"fibre_pct": 0.0, "toner_specular_level": 0.25, "toner_roughness": 0.85},
    })  # fmt: skip
    t0 = time.monotonic()
    _, data = calibrate(cfg, "test", cache_dir=Path(tempfile.mkdtemp(prefix="bench-lens-")))
    seconds = time.monotonic() - t0
    free = np.array(data["free_distortion"]["dist"])
    K = np.array(data["free_distortion"]["K"])
    u, v = np.meshgrid(np.linspace(-0.3, 0.3, 9) * W, np.linspace(-0.3, 0.3, 9) * H)
    xy = np.stack([u.ravel() / K[0, 0], v.ravel() / K[1, 1], np.ones(u.size)], axis=1)

    def image(d: object) -> np.ndarray:
        uv, _ = cv2.projectPoints(xy, np.zeros(3), np.zeros(3), K, np.array(d))
        return uv.reshape(-1, 2)

    return {
        "views_used": int(data["n_used"]), "seconds": seconds,
        "k1_error": float(free[0] - TRUE_LENS[0]), "p1_error": float(free[2] - TRUE_LENS[2]),
        "p2_error": float(free[3] - TRUE_LENS[3]),
        "image_error_px": float(np.abs(image(free) - image(TRUE_LENS)).max()),
        "free_rms_px": float(data["free_distortion"]["rms_px"]),
        "zero_rms_px": float(data["fit"]["rms_px"]),
    }  # fmt: skip


def main(out: Path) -> str:
    m = measure()
    ok = (abs(m["k1_error"]) < 4e-3 and abs(m["p1_error"]) < 2e-4 and abs(m["p2_error"]) < 2e-4
          and m["image_error_px"] < 0.2 and m["free_rms_px"] < 0.25
          and m["zero_rms_px"] > 1.5 * m["free_rms_px"])  # fmt: skip
    m["within_bounds"] = ok
    out.mkdir(parents=True, exist_ok=True)
    (out / "lens.json").write_text(json.dumps(m, indent=1))
    rows = "\n".join(f"| {k} | {v:.3g} |" for k, v in m.items() if isinstance(v, float))
    return (
        f"## A rendered distorted lens calibrated back (bench_lens)\n\n"
        f"within bounds: **{ok}** ({m['views_used']} views)\n\n| figure | value |\n|---|---|\n"
        f"{rows}"
    )
