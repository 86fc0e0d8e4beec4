"""Vision in the loop, the pure part: the onboard ekf with the camera's poses (pipeline/flight.py).

The camera here is a synthetic one: each frame's pose is the flight's true pose at the frame's
stamp plus noise drawn from the covariance it reports, measured only from the rows the frame's
exposure needs (``Flight.head``). The rendered camera is tests/test_fly.py's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.estimators.common import SensorLog
from pipeline.estimators.ekf import VisionMeasurement, run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.ekf_state import NominalState
from pipeline.files.policy import flight_policy
from pipeline.flight import Flight, VisionLink, fly, frame_ready_steps
from pipeline.geometry import quat_from_rotvec, quat_mul
from pipeline.sensors import Measurements
from pipeline.vision.poses import VisionPoses


def vision_cfg(cfg, duration_s: float = 4.0, latency_ms: float = 20.0):
    hover = dataclasses.replace(cfg.trajectories["hover"], duration_s=duration_s)
    random = dataclasses.replace(cfg.trajectories["random"], duration_s=duration_s)
    return dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, feedback="vision"),
        vision=dataclasses.replace(cfg.vision, latency_ms=latency_ms),
        trajectories={**cfg.trajectories, "hover": hover, "random": random},
    )  # fmt: skip


class TrueCamera:
    """Frame j's pose: the truth at its stamp plus N(0, cov), from the flight so far only."""

    COV = np.diag([0.004**2] * 3 + [0.002**2] * 3)

    def __init__(self, cfg, ready: int, blind: set[int] = frozenset()) -> None:
        self.cfg, self.ready, self.blind = cfg, ready, blind
        self.seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.rows_at_measure: dict[int, int] = {}

    def __call__(self, j: int, head: Flight) -> VisionMeasurement | None:
        every = self.cfg.sim.camera_every_n_steps
        s = j * every
        self.rows_at_measure[j] = len(head.t_ns)
        if j in self.blind:
            return None
        rng = np.random.default_rng(1000 + j)
        n = np.linalg.cholesky(self.COV) @ rng.standard_normal(6)
        p = head.X[s, 0:3] + n[0:3]
        q = quat_mul(head.X[s, 6:10], quat_from_rotvec(n[3:6]))
        self.seen[j] = (p, q)
        return VisionMeasurement(p, q, self.COV.copy())


def fly_on(c, traj: str = "hover", blind: set[int] = frozenset()):
    model = ekf_model(c, True)
    ready = frame_ready_steps(0.001, c.sim.dt_s)  # a 2 ms exposure centred on the stamp
    cam = TrueCamera(c, ready, blind)
    f = fly(c, traj, policy=flight_policy(c.controller), progress=False,
            vision=VisionLink(model, ready, cam))  # fmt: skip
    return f, cam, model


def test_a_frame_is_measured_from_the_rows_its_exposure_needs_only(cfg):
    c = vision_cfg(cfg, 1.0)
    f, cam, _ = fly_on(c)
    every = c.sim.camera_every_n_steps
    # the 2 ms exposure ends 1 ms after the stamp: the sample after it and its motor forces
    assert frame_ready_steps(0.001, c.sim.dt_s) == 2
    assert frame_ready_steps(0.0, c.sim.dt_s) == 1
    assert frame_ready_steps(0.010, c.sim.dt_s) == 2
    for j, rows in cam.rows_at_measure.items():
        assert rows == j * every + 2  # rows 0 … s+1 final, no more
    # every frame whose exposure ends inside the flight was measured, the last ones after it not
    n_frames = len(f.camera_t_ns)
    assert sorted(cam.rows_at_measure) == [j for j in range(n_frames) if j * every + 2 < f.n_steps]


@pytest.mark.slow
def test_the_onboard_vision_ekf_is_the_offline_one_on_the_same_poses(cfg):
    """Bit for bit: the poses the vehicle flew on, replayed through run_ekf with the same start
    and latency, give the onboard estimate at every step (so the pose is applied at its stamp,
    L steps after it, never earlier)."""
    c = vision_cfg(cfg, 2.0)
    f, cam, model = fly_on(c, "random", blind={5, 6, 7})
    assert f.onboard is not None and f.onboard.counts is not None
    F = len(f.camera_t_ns)
    found = np.array([j in cam.seen for j in range(F)])
    p = np.full((F, 3), np.nan)
    q = np.full((F, 4), np.nan)
    for j, (pj, qj) in cam.seen.items():
        p[j], q[j] = pj, qj
    nan = np.full(F, np.nan)
    vis = VisionPoses(f.camera_t_ns, found, tuple("ok" if x else "no_board" for x in found),
                      nan, nan, np.full(F, 48), nan, p, q)  # fmt: skip
    cov = np.broadcast_to(TrueCamera.COV, (F, 6, 6)).copy()
    log = _sensor_log(f)
    x = f.onboard.x[0]
    x0 = NominalState(x[0:3], x[7:10], x[3:7], x[10:13], x[13:16], x[16:19], np.zeros(3))
    z3 = np.zeros(3)
    res = run_ekf(model, log, vis, z3, z3, z3, cov, initial=(x0, f.onboard.P0))
    assert np.array_equal(res.estimate.p_W, f.onboard.x[:, 0:3])
    assert np.array_equal(res.estimate.q_WB, f.onboard.x[:, 3:7])
    assert res.n_vision_used == f.onboard.counts.vision_used == found.sum()


def _sensor_log(f: Flight) -> SensorLog:
    s: Measurements = f.sensors
    return SensorLog(f.t_ns, s.gyro.measured, s.accel.measured, s.mag.measured,
                     f.t_ns[s.gps_index], s.gps_p_W, s.gps_v_W)  # fmt: skip


@pytest.mark.slow
def test_vision_feedback_holds_a_hover_as_the_truth_does_and_gps_cannot(cfg):
    """On the camera's poses the vehicle holds its set-point as well as on the true state (the
    LQR in the wind: centimetres); on GPS alone (feedback estimate) it holds the receiver's
    error, metres away; when the board is lost the filter goes on with IMU, compass and GPS
    and the vehicle keeps flying, its estimate's σ growing with its error."""
    c = vision_cfg(cfg, 5.0)
    f, _, _ = fly_on(c, blind=set(range(20, 35)))  # 1.5 s without the board, from t = 2 s
    t = f.t_ns * 1e-9
    ref = f.X[0, 0:3]

    def hold(g: Flight, when: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((g.X[when, 0:3] - ref) ** 2, axis=1))))

    def feedback(kind: str) -> Flight:
        ck = dataclasses.replace(c, controller=dataclasses.replace(c.controller, feedback=kind))
        return fly(ck, "hover", policy=flight_policy(ck.controller), progress=False)

    truth, gps = feedback("truth"), feedback("estimate")
    seen = (t > 1.0) & (t < 2.0)
    assert hold(f, seen) < 1.5 * hold(truth, seen) + 0.01
    assert hold(gps, t > 1.0) > 10 * hold(f, seen)  # metres against centimetres
    assert f.onboard is not None
    err = np.linalg.norm(f.onboard.x[:, 0:3] - f.X[:, 0:3], axis=1)
    sd = np.linalg.norm(f.onboard.std[:, 0:3], axis=1)
    blind = (t > 2.5) & (t < 3.5)
    assert np.sqrt(np.mean(err[seen] ** 2)) < 0.01
    assert err[blind].max() > 2 * err[seen].max() and sd[blind].max() > 4 * sd[seen].max()
    assert np.sqrt(np.mean(err[t > 4.0] ** 2)) < 0.01  # the board back: vision again
    assert hold(f, t > 0.5) < 0.3  # it kept flying


def test_a_latency_shorter_than_the_frame_needs_is_a_config_error(cfg):
    c = vision_cfg(cfg, 1.0, latency_ms=10.0)  # 1 step: the frame needs 2
    with pytest.raises(ConfigError, match="vision.latency_ms 10 is shorter"):
        fly_on(c)
    c = vision_cfg(cfg, 1.0)
    with pytest.raises(ConfigError, match="python -m pipeline fly"):  # no camera given
        fly(c, "hover", policy=flight_policy(c.controller), progress=False)


def test_a_synthetic_vision_flight_from_the_command_line_is_a_run_and_reproducible(tmp_path):
    """``fly --feedback vision --vision synthetic``: no frame rendered, the poses the vehicle
    flew on in ``onboard0/poses.csv``, its filter on them, the same bytes from the same seed."""
    from pipeline.cli import main as cli_main
    from pipeline.files.rundir import RunPaths, read_csv
    from pipeline.files.visionfiles import read_poses

    runs = []
    for name in ("a", "b"):
        run = tmp_path / name
        argv = ["fly", "--traj", "hover", "--run", str(run), "--duration", "3", "--feedback",
                "vision", "--vision", "synthetic", "--seed", "3"]  # fmt: skip
        assert cli_main(argv) == 0
        runs.append(run)
    paths = RunPaths(runs[0])
    assert not paths.cam_frames.exists()  # nothing rendered
    poses = read_poses(paths.onboard.with_name("poses.csv"))
    assert poses.found.all() and len(poses.found) == 30  # the last frame ends after the flight
    _, ob = read_csv(paths.onboard, 28)
    _, gt = read_csv(paths.groundtruth, 16)
    assert np.linalg.norm(ob[-100:, 0:3] - gt[-100:, 0:3], axis=1).max() < 0.02
    for rel in ("mav0/onboard0/data.csv", "mav0/onboard0/poses.csv", "fly.yaml"):
        assert (runs[0] / rel).read_bytes() == (runs[1] / rel).read_bytes()


def test_an_interrupted_flights_folder_is_reused_only_for_the_same_inputs(cfg, tmp_path):
    """``DIR.partial`` keeps its frames for the same config and stamp (preset, calibration,
    world, code), loses a killed write's temporaries, and is started again for anything else."""
    from pipeline.files.runconfig import RunBlock
    from pipeline.stages.fly import _start_partial

    work = tmp_path / "r.partial"
    block = RunBlock("hover", 1.0, 0, 101, 11)
    stamp = {"preset": {"name": "fast"}, "calibration_sha256": "a", "world": "w"}
    _start_partial(work, block, cfg, stamp)
    frame = work / "mav0" / "cam0" / "data" / "0.png"
    frame.parent.mkdir(parents=True)
    frame.write_bytes(b"png")
    (frame.parent / ".tmp-10000000.png-1").write_bytes(b"half")
    _start_partial(work, block, cfg, stamp)  # the same: resumed
    assert frame.is_file() and not list(frame.parent.glob(".tmp-*"))
    _start_partial(work, block, cfg, {**stamp, "calibration_sha256": "b"})  # another K
    assert not frame.exists()
    frame.parent.mkdir(parents=True)
    frame.write_bytes(b"png")
    _start_partial(
        work, block, dataclasses.replace(cfg, seed=1), {**stamp, "calibration_sha256": "b"}
    )
    assert not frame.exists()  # another config


def test_vision_feedback_refuses_a_flow_pass_before_anything_is_rendered(cfg, tmp_path):
    from pipeline.config import config_from_layers, config_to_dict
    from pipeline.stages.fly import fly_run

    flow = {"render": {"presets": {"test": {"flow": True}}}}
    c = config_from_layers([(config_to_dict(vision_cfg(cfg, 1.0)), "vision"), (flow, "flow")])
    with pytest.raises(ConfigError, match="flow with controller.feedback: vision"):
        fly_run(c, "hover", tmp_path / "r", preset="test", progress=False)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["dataset.yaml", "dataset-stereo.yaml", "dataset-loop.yaml"])
def test_the_dataset_files_resolve_and_the_loop_one_flies_on_vision(name: str) -> None:
    from pipeline.specs import load_dataset_spec
    from pipeline.stages.dataset import resolve_flights

    path = Path(__file__).resolve().parents[1] / "configs" / name
    spec = load_dataset_spec(path)
    flights = resolve_flights(spec, name, 4, spec.dataset.preset, None)
    assert all(f.flown == (name == "dataset-loop.yaml") for f in flights)


def test_a_plan_of_some_frames_is_those_frames_of_the_whole_plan(hover_run) -> None:
    """``plan_render(only=...)`` (the render server's plan of the frame asked for) plans just
    those frames, each exactly as the whole run's plan does; a stamp that is no frame of the
    run is an error. (With the flow pass every frame is planned: the dataset's shards.)"""
    from pipeline.errors import InputError
    from pipeline.files.renderplan import plan_render

    run = hover_run(1.0)
    whole = plan_render(run, "test")
    t = [f.timestamp_ns for f in whole.frames]
    some = plan_render(run, "test", only={t[3], t[7]})
    assert [f.timestamp_ns for f in some.frames] == [t[3], t[7]]
    assert some.timestamps_ns == whole.timestamps_ns == tuple(t)
    for f in some.frames:
        g = whole.frames[t.index(f.timestamp_ns)]
        assert np.array_equal(f.T_W_C, g.T_W_C) and f.cycles_seed == g.cycles_seed
        assert all(a[0] == b[0] and np.array_equal(a[1], b[1])
                   for a, b in zip(f.exposure_keys, g.exposure_keys, strict=True))  # fmt: skip
        assert all(a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
                   for a, b in zip(f.vehicle_keys, g.vehicle_keys, strict=True))  # fmt: skip
        assert f.vehicle_keys  # a flown run: the vehicle is drawn
    with pytest.raises(InputError, match="123 is not a frame of the run"):
        plan_render(run, "test", only={123})


def test_the_search_spirals_out_at_its_speed_with_turns_its_spacing_apart() -> None:
    from pipeline.trajectories import search_offset_W

    spacing, speed, radius, climb = 1.6, 1.2, 4.0, 3.0
    t = np.arange(0.0, 40.0, 0.01)
    o = np.array([search_offset_W(x, spacing, speed, radius, climb) for x in t])
    assert np.all(o[0] == 0.0) and np.all(search_offset_W(-1.0, spacing, speed, radius) == 0.0)
    r = np.hypot(o[:, 0], o[:, 1])
    assert r.max() == pytest.approx(radius) and np.all(r <= radius + 1e-12)
    assert o[:, 2].max() == climb and o[50, 2] == pytest.approx(speed * t[50])  # climbs first
    theta = np.unwrap(np.arctan2(o[:, 1], o[:, 0]))
    out = r < radius - 1e-9
    for th in (np.pi, 2 * np.pi, 2.9 * np.pi):  # a turn later, spacing further out
        i, j = np.searchsorted(theta[out], [th, th + 2 * np.pi])
        assert r[out][j] - r[out][i] == pytest.approx(spacing, rel=0.02)
    v = np.linalg.norm(np.diff(o[:, 0:2], axis=0), axis=1) / 0.01
    assert v[t[1:] > 5.0] == pytest.approx(speed, rel=0.03)  # past its first turns
    assert np.all(search_offset_W(10.0, 0.0, speed, radius, climb) == 0.0)  # spacing 0: off


@pytest.mark.slow
def test_a_random_start_whose_gps_hides_the_board_finds_it_by_searching(cfg) -> None:
    """Random start 2's GPS error keeps the board out of view: without the search the vehicle
    hovers on GPS and never sees it; with it, it climbs 3 m, spirals out, takes the board's
    pose (synthetic camera) and flies back over it on vision."""
    from pipeline.files.renderplan import exposure_end_s, render_preset
    from pipeline.stages.loop_cameras import SyntheticCamera

    def flight(spacing_m: float) -> tuple[Flight, SyntheticCamera]:
        c = vision_cfg(dataclasses.replace(cfg, seed=2), 14.0)
        c = dataclasses.replace(c, controller=dataclasses.replace(
            c.controller, search_spacing_m=spacing_m))  # fmt: skip
        _, settings = render_preset(c)
        ready = frame_ready_steps(exposure_end_s(c, settings), c.sim.dt_s)
        cam = SyntheticCamera(c)
        f = fly(c, "random", policy=flight_policy(c.controller), progress=False,
                vision=VisionLink(ekf_model(c, True, None, cam.k_cov), ready, cam))  # fmt: skip
        return f, cam

    blind, cam0 = flight(0.0)
    assert not any(r.found for r in cam0.poses) and blind.onboard.counts.vision_used == 0
    found, cam = flight(cfg.controller.search_spacing_m)
    assert found.onboard.counts.vision_used > 20
    first = next(r.timestamp_ns for r in cam.poses if r.found) * 1e-9
    assert 2.0 < first < 12.0
    assert found.X[:, 2].max() > cfg.sim.altitude_m + 2.0  # it climbed to search
    err = np.linalg.norm(found.onboard.x[-100:, 0:3] - found.X[-100:, 0:3], axis=1)
    assert err.max() < 0.05  # on vision: centimetres, not the receiver's metres
