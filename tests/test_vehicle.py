"""The vehicle in its world (blender/vehicle.py): its propellers turn at the recorded rotor
speeds, it casts its shadow where the sun puts it, and the camera never sees it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.camera import T_B_C_mounted, project
from pipeline.config import load_config
from pipeline.dynamics import ROTOR_SPIN, rotor_speeds_rad_s
from pipeline.files.renderplan import plan_render
from pipeline.files.rundir import RunPaths, read_cam_index, read_csv, write_cam_index
from pipeline.stages.simulate import simulate
from tests.conftest import PAPER_CONFIG

HIGH_SUN = {"world": {"sun_elevation_deg": 85.0, "sun_azimuth_deg": 30.0},
            "sim": {"altitude_m": 2.5}}  # fmt: skip


def flown(tmp_path: Path, name: str, overrides: dict, frames: list[int]) -> Path:
    run = tmp_path / name
    simulate(load_config(overrides=overrides), "hover", run, 0.5, progress=False)
    cam = RunPaths(run).cam
    write_cam_index(cam, read_cam_index(cam)[0][frames])
    return run


def test_the_propellers_turn_at_the_recorded_rotor_speeds_across_the_exposure(tmp_path):
    run = flown(tmp_path, "run", {}, [3])
    plan = plan_render(run, "fast")  # fast: a 2 ms exposure, keyed every 1 ms
    (frame,) = plan.frames
    taus = [k[0] for k in frame.vehicle_keys]
    assert len(taus) == 3 and taus[-1] - taus[0] == pytest.approx(0.002)
    t, extra = read_csv(RunPaths(run).truth_extra, 20)
    j = int(np.searchsorted(t, frame.timestamp_ns))
    w = rotor_speeds_rad_s(plan.cfg.vehicle, extra[j, 6:10]) * np.asarray(ROTOR_SPIN)
    turned = frame.vehicle_keys[-1][2] - frame.vehicle_keys[0][2]
    assert np.allclose(turned, w * 0.002, rtol=0.02)  # about 0.8 rad at hover, 1 and 3 CCW
    assert np.all(np.sign(turned) == ROTOR_SPIN) and np.all(np.abs(w) > 300)
    T_W_B = frame.vehicle_keys[1][1]  # the centre key: the body at the frame's instant
    assert np.allclose(T_W_B @ T_B_C_mounted(plan.cfg.camera), frame.T_W_C, atol=1e-12)
    # the paper's world has no vehicle; a render-only run (no recorded forces) neither
    paper = tmp_path / "paper"
    simulate(load_config(PAPER_CONFIG), "hover", paper, 0.2, progress=False)
    assert not any(f.vehicle_keys for f in plan_render(paper, "fast").frames)
    RunPaths(run).truth_extra.unlink()
    assert not any(f.vehicle_keys for f in plan_render(run, "fast").frames)


#: the `test` preset with the 2 ms exposure of `fast`: the propellers blur over it
BLURRED = {"motion_blur": True, "shutter_s": 0.002}


def _rotor_shadows_px(plan, frame, sun: np.ndarray) -> list[tuple[float, float, float]]:
    """Where the sun throws each propeller disc's centre on z = 0 in the image (u, v) [px]
    and the disc's radius there [px]."""
    from pipeline.dynamics import ROTOR_AXES_B

    cfg = plan.cfg
    T_W_B = min(frame.vehicle_keys, key=lambda k: abs(k[0]))[1]
    a, arm = cfg.airframe, cfg.vehicle.arm_length_m
    hub_z = 0.25 * cfg.vehicle.arm_thickness_m + a.motor_height_m + 0.005
    out = []
    for ax, ay in ROTOR_AXES_B:
        p = (T_W_B @ np.array([arm * ax, arm * ay, hub_z, 1.0]))[:3]
        ground = p - p[2] / sun[2] * sun
        uv = project(plan.intrinsics.K, frame.T_W_C, ground[None, :])[0]
        depth = (np.linalg.inv(frame.T_W_C) @ np.append(ground, 1.0))[2]
        out.append((uv[0], uv[1], 0.5 * a.propeller_diameter_m * plan.intrinsics.K[0, 0] / depth))
    return out


@pytest.mark.bpy
def test_the_vehicle_casts_its_shadow_where_the_sun_puts_it_and_is_never_seen(tmp_path):
    # A hover at 2.5 m under a sun at 85°, the propellers blurred over a 2 ms exposure: the
    # shadow of the body's centre falls 2.5 / tan 85° = 0.22 m from the nadir, away from the
    # sun; the shadowed pixels (the frame with the vehicle against the same frame without it)
    # centre there. The depth pass holds no pixel nearer than the ground: the camera, under
    # the body, sees none of the vehicle. The propellers' shadow (their discs' partly shaded
    # pixels) is their time average: as dark as the sampled blades at 12 samples a pixel, and
    # without the speckle the sampled blades make of it at one sample (a pixel noise of 0.29,
    # against the average's 0.06); each shadow a ratio to the frame without the vehicle at the
    # same samples, under a uniform sky, so the ground's texture and the sky's noise cancel.
    import cv2
    import OpenEXR

    from pipeline.stages.common import launch_renderer

    variants = {"with": ({}, {}), "without": ({"enabled": False}, {}),
                "reference": ({"propeller_shadow": "sampled"}, {"samples": 12}),
                "reference without": ({"enabled": False}, {"samples": 12})}  # fmt: skip
    runs = {}
    for name, (airframe, preset) in variants.items():
        over = {**HIGH_SUN, "imaging": {"enabled": False}, "airframe": airframe,
                "world": {**HIGH_SUN["world"], "sky_model": "uniform"},  # no sky noise
                "render": {"presets": {"test": {**BLURRED, **preset}}}}  # fmt: skip
        runs[name] = flown(tmp_path, name, over, [2])
        launch_renderer(runs[name], "test", threads=2, progress=False)
    paths = {k: RunPaths(r) for k, r in runs.items()}
    (t,) = read_cam_index(paths["with"].cam)[0]
    img = {k: cv2.imread(str(p.frame(int(t))), cv2.IMREAD_GRAYSCALE).astype(float) + 1.0
           for k, p in paths.items()}  # fmt: skip
    shadow = img["with"] / img["without"] < 0.6
    assert 500 < shadow.sum() < 0.3 * shadow.size  # the '+' of the frame, 0.52 m across
    v, u = np.nonzero(shadow)
    plan = plan_render(runs["with"], "test")
    (frame,) = plan.frames
    T_W_B = min(frame.vehicle_keys, key=lambda k: abs(k[0]))[1]
    el, az = math.radians(85.0), math.radians(30.0)
    sun = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    p = T_W_B[:3, 3]
    ground = p - p[2] / sun[2] * sun  # on the board's top, z = 0
    uv = project(plan.intrinsics.K, frame.T_W_C, ground[None, :])[0]
    assert np.hypot(u.mean() - uv[0], v.mean() - uv[1]) < 4.0, (u.mean(), v.mean(), uv)
    with OpenEXR.File(str(paths["with"].depth(int(t)))) as f:
        depth = np.asarray(f.channels()["Z"].pixels)
    assert depth.min() > p[2] - 0.1  # nothing nearer than the ground: the vehicle unseen
    # the propellers' partly shaded pixels: in their discs' shadows, shaded in the 12-sample
    # reference, 3 px or more from the arms' and motors' full shadow (whose penumbra of the
    # sun's disc is sampled alike in every variant)
    ratio = {"with": img["with"] / img["without"]}
    ratio["reference"] = img["reference"] / img["reference without"]  # the same 12 samples
    vv, uu = np.mgrid[0 : shadow.shape[0], 0 : shadow.shape[1]]
    discs = np.zeros(shadow.shape, bool)
    for cu, cv, radius in _rotor_shadows_px(plan, frame, sun):
        discs |= np.hypot(uu - cu, vv - cv) < 0.9 * radius
    solid = cv2.dilate((ratio["reference"] < 0.6).astype(np.uint8), np.ones((7, 7), np.uint8))
    partial = discs & (solid == 0) & (ratio["reference"] < 0.95)  # not the arms' penumbrae
    assert partial.sum() > 100
    ref = ratio["reference"][partial]
    assert abs(ratio["with"][partial].mean() - ref.mean()) < 0.02
    # the sampled blades at one sample: 0.29 (2026-12-25); the average 0.058, the sun's
    # penumbra at the discs' edges
    assert np.std(ratio["with"][partial] - ref) < 0.1
