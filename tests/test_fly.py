"""Vision in the loop, rendered: ``python -m pipeline fly`` with ``controller.feedback: vision``.

One 0.4 s hover of the default (realistic) profile at the ``test`` preset with a 2 ms blur and a
5 ms rolling read-out, flown on a calibration fitted to synthetic views: every frame Cycles
renders in the loop is the bytes ``pipeline render`` gives the recorded flight, the poses the
vehicle flew on are the detect stage's on the finished run, and a SIGKILL mid-flight and a rerun
give the same bytes.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.config import config_from_layers, config_to_dict, load_config
from pipeline.errors import ConfigError
from pipeline.files.rundir import RunPaths, read_cam_index, read_csv
from pipeline.files.visionfiles import read_poses
from pipeline.stages.calibrate import calibrate
from pipeline.stages.common import launch_renderer
from pipeline.stages.detect import detect_run
from pipeline.stages.develop import develop_run
from pipeline.stages.fly import fly_run

pytestmark = [pytest.mark.bpy, pytest.mark.xdist_group("fly")]

DURATION_S = 0.4  # 5 frames
OVERLAY = {
    "controller": {"feedback": "vision"},
    "camera": {"readout_ms": 5.0},
    "render": {"presets": {"test": {"motion_blur": True, "shutter_s": 0.002}}},
    "vision": {"calibration": {"n_images": 20}},  # (not the paper's 70: a tiny camera)
}


def loop_cfg():
    return config_from_layers([(config_to_dict(load_config()), "default"), (OVERLAY, "test")])


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(the run flown on vision, its calibration, the config file it was flown with)."""
    base = tmp_path_factory.mktemp("fly")
    cfg = loop_cfg()
    cal, _ = calibrate(cfg, "test", cache_dir=base / "cal", synthetic=True)
    cfg_file = base / "loop.yaml"
    cfg_file.write_text(yaml.safe_dump(OVERLAY))
    run = base / "hover"
    fly_run(cfg, "hover", run, duration_s=DURATION_S, preset="test", calibration=cal,
            progress=False)  # fmt: skip
    return run, cal, cfg_file


def frame_bytes(run: Path) -> dict[str, bytes]:
    paths = RunPaths(run)
    out = {}
    t, _ = read_cam_index(paths.cam)
    for x in t:
        for f in (paths.frame(int(x)), paths.linear(int(x)), paths.depth(int(x))):
            out[str(f.relative_to(run))] = f.read_bytes()
    return out


def test_the_loops_frames_are_the_offline_render_of_the_recorded_flight(flown, tmp_path):
    run, cal, _ = flown
    paths = RunPaths(run)
    record = yaml.safe_load((run / "fly.yaml").read_text())
    assert record["frames"] == 5 and record["ready_steps"] == 2 and record["latency_steps"] == 2
    # the recorded flight, rendered after the fact as `make render` renders any run
    offline = tmp_path / "offline"
    offline.mkdir()
    for rel in ("config.yaml", "mav0/state_groundtruth_estimate0/data.csv", "mav0/cam0/data.csv",
                "mav0/truth0/data.csv", "mav0/imu0/data.csv"):  # fmt: skip
        (offline / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run / rel, offline / rel)
    launch_renderer(offline, "test", progress=False)
    develop_run(offline, progress=False)
    a, b = frame_bytes(run), frame_bytes(offline)
    assert a.keys() == b.keys() and len(a) == 15
    assert all(a[k] == b[k] for k in a), [k for k in a if a[k] != b[k]]
    for rel in ("mav0/cam0/render.yaml", "mav0/cam0/sensor.yaml"):  # the records too
        assert (run / rel).read_bytes() == (offline / rel).read_bytes(), rel
    assert yaml.safe_load((paths.cam.parent / "render.yaml").read_text())["preset_name"] == "test"
    # the poses the vehicle flew on are the detect stage's on the finished run
    detect_run(offline, calibration=cal, progress=False)
    loop = read_poses(paths.onboard.with_name("poses.csv"))
    after = read_poses(RunPaths(offline))
    measured = len(loop.timestamps_ns)
    assert measured == record["frames"] - 1  # the last frame's exposure ends after the flight
    assert np.array_equal(loop.found, after.found[:measured]) and loop.found.all()
    assert np.array_equal(loop.p_WB, after.p_WB[:measured])
    assert np.array_equal(loop.q_WB, after.q_WB[:measured])
    assert record["filter_updates"]["vision_used"] == measured  # each applied L steps late


def test_the_vehicle_flew_on_its_vision_estimate(flown):
    run, _, _ = flown
    paths = RunPaths(run)
    t, onboard = read_csv(paths.onboard, 28)
    _, gt = read_csv(paths.groundtruth, 16)
    err = np.linalg.norm(onboard[:, 0:3] - gt[:, 0:3], axis=1)
    sd = np.linalg.norm(onboard[:, 19:22], axis=1)
    # the filter starts on GPS (metres off) and is on the board's poses after the first ones
    assert err[0] > 0.1 and sd[0] > 1.0
    assert err[-5:].max() < 0.05 and sd[-1] < 0.02, (err[-5:], sd[-1])
    costs = yaml.safe_load((run / "fly.yaml").read_text())["cost_per_frame"]
    assert costs["render_s"] > 0 and costs["detect_ms"] > 0 and costs["filter_ms"] > 0


def test_a_killed_flight_resumes_to_the_same_bytes(flown, tmp_path):
    run, cal, cfg_file = flown
    again = tmp_path / "hover"
    cmd = [sys.executable, "-m", "pipeline", "fly", "--traj", "hover", "--run", str(again),
           "--config", str(cfg_file), "--duration", str(DURATION_S), "--preset", "test",
           "--calibration", str(cal), "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.DEVNULL)
    frames = again.with_name("hover.partial") / "mav0" / "cam0" / "data"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if frames.is_dir() and len(list(frames.glob("*.png"))) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the flight ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not again.exists()  # nothing half-written where the run goes
    res = fly_run(loop_cfg(), "hover", again, duration_s=DURATION_S, preset="test",
                  calibration=cal, progress=False)  # fmt: skip
    assert res.n_resumed >= 2
    assert frame_bytes(again) == frame_bytes(run)
    for rel in ("mav0/onboard0/data.csv", "mav0/state_groundtruth_estimate0/data.csv",
                "mav0/onboard0/poses.csv"):  # fmt: skip
        assert (again / rel).read_bytes() == (run / rel).read_bytes()
    # flown again with the same inputs (make fly passes --force): kept, nothing rendered
    before = {p: p.stat().st_mtime_ns for p in again.rglob("*") if p.is_file()}
    res = fly_run(loop_cfg(), "hover", again, duration_s=DURATION_S, preset="test",
                  calibration=cal, force=True, progress=False)  # fmt: skip
    assert res.n_resumed == 5 and not again.with_name("hover.partial").exists()
    assert {p: p.stat().st_mtime_ns for p in again.rglob("*") if p.is_file()} == before


def test_a_latency_the_frames_cannot_meet_is_refused_before_anything_is_rendered(tmp_path):
    cfg = config_from_layers([(config_to_dict(loop_cfg()), "loop"),
                              ({"vision": {"latency_ms": 10.0}}, "test")])  # fmt: skip
    cal, _ = calibrate(cfg, "test", cache_dir=tmp_path / "cal", synthetic=True)
    with pytest.raises(ConfigError, match="shorter than a frame needs"):
        fly_run(cfg, "hover", tmp_path / "r", duration_s=0.3, preset="test", calibration=cal,
                progress=False)  # fmt: skip
    assert not (tmp_path / "r").exists()
