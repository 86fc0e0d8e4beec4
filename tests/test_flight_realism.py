"""The realistic flight: Dryden wind, motor lag, onboard feedback, cold start, the paper profile."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import trapezoid
from scipy.signal import welch

from pipeline.config import (
    MotorConfig,
    VibrationConfig,
    WindConfig,
    config_from_layers,
    load_config,
)
from pipeline.configio import deep_merge, load_yaml
from pipeline.dynamics import make_vehicle
from pipeline.estimators.ekf import run_ekf
from pipeline.estimators.ekf_model import ekf_model
from pipeline.estimators.ekf_state import NominalState
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import ONBOARD_HEADER, TRUTH_HEADER, RunPaths, read_csv
from pipeline.files.sensorlog import read_sensor_log
from pipeline.motors import motor_step
from pipeline.stages.evaluate import evaluate
from pipeline.stages.paper import reproduce
from pipeline.stages.simulate import simulate
from pipeline.wind import (
    dryden_parameters,
    dryden_psd,
    turbulence_series,
    w20_from_wind,
    wind_series,
)
from tests.conftest import PAPER_CONFIG, fly, noise_free
from tests.paper_reference import QUICK, is_ekf, only, snapshot

REFERENCE = Path(__file__).parent / "data" / "paper_quick_reference.json"
EKF_REFERENCE = Path(__file__).parent / "data" / "paper_quick_ekf_reference.json"


def test_dryden_parameters_follow_mil_f_8785c_low_altitude():
    p = dryden_parameters("light", 5.0, 5.0)
    h = 5.0 / 0.3048
    k = 0.177 + 0.000823 * h
    assert p.sigma_m_s[2] == pytest.approx(0.1 * 15 * 0.514444)
    assert p.sigma_m_s[0] == p.sigma_m_s[1] == pytest.approx(p.sigma_m_s[2] / k**0.4)
    assert p.length_m[2] == pytest.approx(h * 0.3048)
    assert p.length_m[0] == pytest.approx(h / k**1.2 * 0.3048)
    assert dryden_parameters("light", 1.0, 5.0).length_m[2] == pytest.approx(3.048)  # 10 ft floor
    assert dryden_parameters("moderate", 3.0, 5.0).sigma_m_s[2] == pytest.approx(2 * 0.77166, 1e-4)
    # the one-sided PSDs integrate to σ²
    f = np.linspace(0.0, 2000.0, 2_000_001)
    for c in range(3):
        assert trapezoid(dryden_psd(c, f, p), f) == pytest.approx(p.sigma_m_s[c] ** 2, rel=0.01)


@pytest.mark.slow
def test_dryden_turbulence_matches_its_power_spectral_density():
    # 2^18 samples at 50 Hz (87 min) of moderate turbulence advected at 10 m/s.
    dt, n = 0.02, 2**18
    p = dryden_parameters("moderate", 3.0, 10.0)
    x = turbulence_series(p, n, dt, np.random.default_rng(11))
    for c in range(3):
        assert np.var(x[:, c]) == pytest.approx(p.sigma_m_s[c] ** 2, rel=0.1)
        f, pxx = welch(x[:, c], fs=1 / dt, nperseg=4096)
        edges = np.geomspace(0.06, 5.0, 9)  # log bands from below the corner to Nyquist / 5
        for lo, hi in zip(edges[:-1], edges[1:]):
            band = (f >= lo) & (f < hi)
            ratio = np.mean(pxx[band]) / np.mean(dryden_psd(c, f[band], p))
            assert abs(ratio - 1.0) < 0.1, (c, lo, hi, ratio)
    # the components are independent
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.05


def test_mean_wind_intensity_follows_the_standards_log_profile():
    # W(h) = W20 ln(h / z0) / ln(20 / z0), z0 = 0.15 ft: at 20 ft the mean wind is W20
    assert w20_from_wind(5.0, 20 * 0.3048) == pytest.approx(5.0)
    w20 = w20_from_wind(2.0, 3.0)
    assert w20 == pytest.approx(2.0 * math.log(20 / 0.15) / math.log(10.0 / 0.15))
    p = dryden_parameters("mean_wind", 3.0, 2.0, w20)
    assert p.sigma_m_s[2] == pytest.approx(0.1 * w20)
    with pytest.raises(ValueError):
        dryden_parameters("mean_wind", 3.0, 2.0)


def test_a_run_stored_before_the_realistic_flight_resolves_to_the_paper_profile(
    paper_cfg, tmp_path, hover_run
):
    shutil.copytree(hover_run(0.5, "paper"), tmp_path / "old")
    paths = RunPaths(tmp_path / "old")
    doc = yaml.safe_load(paths.config.read_text())
    c = doc["config"]  # remove what the run predates
    del c["disturbances"], c["controller"]["feedback"]
    del c["controller"]["estimate_init_attitude_std_rad"]
    for s in ("accel", "gyro", "mag"):
        del c["sensors"][s]["turn_on_bias_std"]
    del c["estimators"]["conventional"]["accel_sample"]
    del (
        c["estimators"]["ekf"]["triad_attitude_std_rad"],
        c["estimators"]["ekf"]["converged_position_m"],
    )
    paths.config.write_text(yaml.safe_dump(doc))
    cfg = resolve_config(run_dir=paths.root).cfg
    assert cfg.disturbances == paper_cfg.disturbances and cfg.sensors == paper_cfg.sensors
    assert cfg.estimators.conventional.accel_sample == "current"
    assert cfg.controller.feedback == "truth"
    # a run of today keeps its own stored values
    assert resolve_config(run_dir=hover_run(0.5)).cfg.disturbances == load_config().disturbances


def test_wind_series_rotates_turbulence_into_the_mean_wind():
    cfg = WindConfig((3.0, 3.0, 0.0), "light", 1.0)
    w = wind_series(cfg, 3.0, 20_000, 0.01, np.random.default_rng(1))
    d = w - [3.0, 3.0, 0.0]
    along = d @ np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    p = dryden_parameters("light", 3.0, math.hypot(3, 3))
    assert np.std(d[:, 2]) < np.std(along)  # σ_w < σ_u at 3 m
    assert np.all(w == [3.0, 3.0, 0.0]) is np.False_
    calm = wind_series(WindConfig((0.0, 0.0, 0.0), "none", 1.0), 3.0, 10, 0.01, None)  # type: ignore[arg-type]
    assert np.all(calm == 0.0) and p.airspeed_m_s > 4


def test_motor_lag_step_response_is_first_order():
    tau, dt = 0.03, 0.01
    cfg = MotorConfig(tau, 0.0)
    f, u = np.zeros(4), np.full(4, 2.0)
    impulse = 0.0
    for k in range(1, 31):
        mean, f = motor_step(cfg, f, u, dt, np.zeros(4))
        impulse += mean[0] * dt
        t = k * dt
        assert f[0] == pytest.approx(2.0 * (1 - math.exp(-t / tau)), abs=1e-12)
        exact = 2.0 * (t - tau * (1 - math.exp(-t / tau)))  # ∫ 2 (1 - e^{-t/τ}) dt
        assert impulse == pytest.approx(exact, abs=1e-12)
    # τ = 0 and no noise: the paper's instantaneous motor
    mean, end = motor_step(MotorConfig(0.0, 0.0), f, np.full(4, 1.5), dt, np.ones(4))
    assert np.all(mean == 1.5) and np.all(end == 1.5)


def test_default_hover_moves_and_records_the_wind(cfg, tmp_path):
    simulate(cfg, "hover", tmp_path / "h", 10.0, progress=False)
    paths = RunPaths(tmp_path / "h")
    t, truth = read_csv(paths.truth_extra, len(TRUTH_HEADER) - 1)
    f = fly(dataclasses.replace(cfg, trajectories={
        "hover": dataclasses.replace(cfg.trajectories["hover"], duration_s=10.0)}),
        "hover", progress=False)  # fmt: skip
    assert np.array_equal(truth[:, 13:16], f.wind_W)  # the ground truth records the wind
    assert np.std(truth[:, 13]) > 0.05  # turbulence
    std = np.std(f.X[:, 0:3], axis=0)
    assert np.all(std > 1e-3) and np.all(std < 0.3), std  # it moves, by centimetres
    lag = truth[:, 6:10] - truth[:, 16:20]  # applied minus commanded force
    assert np.abs(lag).max() > 1e-3
    # consecutive frames see different poses
    cams = f.X[:: cfg.sim.camera_every_n_steps, 0:3]
    assert np.all(np.linalg.norm(np.diff(cams, axis=0), axis=1) > 1e-5)


@pytest.mark.slow
def test_online_gps_ekf_equals_the_offline_one_on_the_recorded_data(cfg, tmp_path):
    c = dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, feedback="estimate")
    )
    simulate(c, "random", tmp_path / "r", 3.0, progress=False)
    paths = RunPaths(tmp_path / "r")
    t, onboard = read_csv(paths.onboard, len(ONBOARD_HEADER) - 1)
    P0 = np.array(yaml.safe_load(paths.onboard_sensor.read_text())["initial_covariance"])
    x = onboard[0]
    x0 = NominalState(x[0:3], x[7:10], x[3:7], x[10:13], x[13:16], x[16:19], np.zeros(3))
    log = read_sensor_log(paths)
    z3 = np.zeros(3)
    res = run_ekf(ekf_model(c, use_vision=False), log, None, z3, z3, z3, initial=(x0, P0))
    assert np.array_equal(res.estimate.p_W, onboard[:, 0:3])
    assert np.array_equal(res.estimate.q_WB, onboard[:, 3:7])
    assert np.array_equal(res.estimate.v_W, onboard[:, 7:10])
    assert np.array_equal(np.sqrt(np.diagonal(res.P, axis1=1, axis2=2)[:, :9]), onboard[:, 19:28])


@pytest.mark.slow
def test_feedback_estimate_flies_on_the_onboard_estimate(cfg):
    # a white GPS: one 30 s run of a Gauss-Markov receiver (τ = 60 s) is one draw of its error,
    # whose NEES over time is not an average (the consistency stage averages over seeds)
    # (and the filter told so: tuned on the simulator's figures)
    white = dataclasses.replace(cfg.sensors.gps, correlation_time_s=0.0)
    ekf = dataclasses.replace(cfg.estimators.ekf, tuning="simulator")
    c = dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, feedback="estimate"),
        sensors=dataclasses.replace(cfg.sensors, gps=white),
        estimators=dataclasses.replace(cfg.estimators, ekf=ekf),
    )  # fmt: skip
    f = fly(c, "hover", progress=False)
    assert f.onboard is not None
    err = f.onboard.x[:, 0:3] - f.X[:, 0:3]
    nees = np.einsum("ni,ni->n", err, err / f.onboard.std[:, 0:3] ** 2)  # per-axis NEES
    assert 1.5 < np.mean(nees) < 6.0  # 3 dof: the onboard filter's covariance is honest
    # the vehicle follows its estimate's error: it wanders by decimetres around the set-point
    assert np.all(np.std(f.X[:, 0:2], axis=0) > 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cold_start_converges_on_random_starts(cfg, tmp_path, seed):
    c = dataclasses.replace(cfg, seed=seed)
    simulate(c, "random", tmp_path / "r", 10.0, progress=False)
    res = evaluate(tmp_path / "r", vision="synthetic", progress=False, plots=False)
    doc = json.loads(res.metrics_path.read_text())
    ekf = doc["methods"]["ekf"]
    assert c.estimators.ekf.initialisation == "sensors"
    assert math.isfinite(ekf["time_to_converge_s"]) and ekf["time_to_converge_s"] < 5.0
    assert ekf["nees"]["position"]["mean"] < 3 * 3  # the P0 covered the cold start's error


@pytest.mark.slow
def test_paper_profile_reproduces_the_quick_reproduction_to_the_digit(tmp_path):
    data = deep_merge(load_yaml(PAPER_CONFIG), QUICK)
    cfg = config_from_layers([(data, "paper.yaml + quick")])
    reproduce(tmp_path / "paper", cfg, "fast", "synthetic", progress=False)
    new = snapshot(tmp_path / "paper")
    for ref in (
        only(json.loads(REFERENCE.read_text()), lambda k: not is_ekf(k)),  # 924e0e6's
        only(json.loads(EKF_REFERENCE.read_text()), is_ekf),  # the honest filter's ekf
    ):
        _compare(ref, new)


def _compare(ref: dict, new: dict) -> None:
    for name, ep in ref["episodes"].items():
        # The flights to the byte. imu0 is left to the metrics below, which integrate it: its
        # last printed digit can differ between CPUs (numpy's SIMD paths; seen on the random
        # start, whose ground truth stays identical).
        files = {f: h for f, h in new["episodes"][name]["files"].items() if f != "imu0"}
        assert files == {f: h for f, h in ep["files"].items() if f != "imu0"}, name
        got = new["episodes"][name]["methods"]
        diff = {k: (v, got.get(k)) for k, v in ep["methods"].items() if not _same(got.get(k), v)}
        assert not diff, diff
    diff = {k: (v, new["tables"].get(k)) for k, v in ref["tables"].items()
            if not _same(new["tables"].get(k), v)}  # fmt: skip
    assert not diff, diff


def _same(got: object, ref: object) -> bool:
    """Equal, floats to 1e-12 relative: the estimators' sums differ in the last bit between
    CPUs (numpy's and OpenBLAS's SIMD paths), far below any printed digit."""
    if isinstance(got, float) and isinstance(ref, float):
        return math.isclose(got, ref, rel_tol=1e-12, abs_tol=1e-15)
    return got == ref


def test_default_and_paper_profiles_differ_where_documented(cfg, paper_cfg):
    assert cfg.controller.feedback == "truth" == paper_cfg.controller.feedback
    assert cfg.disturbances.wind.turbulence == "mean_wind"
    assert paper_cfg.disturbances.wind.turbulence == "none"
    assert paper_cfg.disturbances.motors.time_constant_s == 0.0
    assert paper_cfg.estimators.ekf.initialisation == "truth"
    assert cfg.estimators.ekf.initialisation == "sensors"
    assert paper_cfg.estimators.conventional.accel_sample == "current"
    assert load_config(PAPER_CONFIG) == paper_cfg


@pytest.mark.slow
def test_vibration_adds_the_rotor_frequency_aliased_into_the_imu(paper_cfg):
    quiet = noise_free(paper_cfg)
    shaking = dataclasses.replace(quiet, disturbances=dataclasses.replace(
        quiet.disturbances, vibration=VibrationConfig(2.0, 0.05)))  # fmt: skip
    a = fly(quiet, "hover", progress=False).sensors
    b = fly(shaking, "hover", progress=False).sensors
    dx = b.accel.measured[:, 0] - a.accel.measured[:, 0]
    assert np.abs(dx).max() <= 2.0 + 1e-9 and np.std(dx) > 0.01
    assert np.abs(b.gyro.measured - a.gyro.measured).max() <= 0.05 + 1e-12
    w = math.sqrt(make_vehicle(quiet.vehicle).hover_force_N / quiet.vehicle.thrust_coeff_N_s2)
    fs = quiet.sim.rate_hz
    f_rot = w / (2 * math.pi)
    alias = abs(f_rot - round(f_rot / fs) * fs)
    spectrum = np.abs(np.fft.rfft(dx * np.hanning(len(dx))))
    f = np.fft.rfftfreq(len(dx), 1 / fs)
    assert abs(f[np.argmax(spectrum)] - alias) < 0.1, (f[np.argmax(spectrum)], alias)


@pytest.mark.slow
def test_the_onboard_start_carries_the_receivers_wander(cfg):
    """The onboard filter starts as one that has tracked the fixes: its position error is drawn
    with the receiver's true wander at t = 0, so the first fix's residual has the covariance
    the filter expects (position NEES 3 over 400 starts); drawn without it, 30 × too large."""
    from pipeline.dynamics import State
    from pipeline.estimators.ekf_model import ekf_model
    from pipeline.flight import onboard_covariance, onboard_draw

    model = ekf_model(cfg, use_vision=False)
    truth = State(np.array([0.0, 0.0, 3.0]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3))
    z3 = np.zeros(3)
    rng = np.random.default_rng(7)
    P0 = onboard_covariance(cfg, truth)
    H = np.zeros((3, P0.shape[0]))
    H[:, 0:3] = H[:, 18:21] = np.eye(3)
    S = H @ P0 @ H.T + np.eye(3) * model.gps_white_std_m**2
    nees, plain = [], []
    for i in range(400):
        b = rng.standard_normal(3) * cfg.sensors.gps.position_std_m
        fix = truth.p_W + b + rng.standard_normal(3) * cfg.sensors.gps.white_position_std_m
        for wander, out in ((b, nees), (None, plain)):
            x0 = onboard_draw(P0, truth, (z3, z3, z3), np.random.default_rng(i), wander)
            r = fix - x0.p_W - x0.b_gps_W
            out.append(r @ np.linalg.solve(S, r))
    assert abs(np.mean(nees) - 3.0) < 4 * np.sqrt(6 / 400), np.mean(nees)
    assert np.mean(plain) > 30 * 3.0


@pytest.mark.slow
def test_the_onboard_start_carries_the_accelerometers_scale_in_its_bias(cfg):
    """In a hover the accelerometer's vertical bias and scale factor read the same (``b_z + g
    s_z``): a filter that has flown on GPS since before take-off knows their sum, not each. Its
    start is drawn conditioned on the true scale factors, so that sum's error has the variance
    P0 gives it (NEES 1 over 400 starts); drawn without them, many times too large."""
    from pipeline.dynamics import State
    from pipeline.estimators.ekf_state import BA, SA
    from pipeline.flight import onboard_covariance, onboard_draw

    truth = State(np.array([0.0, 0.0, 3.0]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3))
    z3 = np.zeros(3)
    P0 = onboard_covariance(cfg, truth)
    g = cfg.vehicle.gravity_m_s2
    h = np.zeros(P0.shape[0])
    h[BA.start + 2], h[SA.start + 2] = 1.0, g
    var = h @ P0 @ h
    sigma_s = cfg.estimators.ekf.datasheet.accel.scale_factor_std
    assert var < 0.1 * (g * sigma_s) ** 2  # the sum is known far better than the scale
    rng = np.random.default_rng(3)
    nees, plain = [], []
    for i in range(400):
        s_true = rng.standard_normal(3) * sigma_s
        for scale, out in ((s_true, nees), (None, plain)):
            x0 = onboard_draw(P0, truth, (z3, z3, z3), np.random.default_rng(i), None, scale)
            c = (0.0 - x0.b_a[2]) + g * (s_true[2] - x0.s_a[2])
            out.append(c * c / var)
    assert abs(np.mean(nees) - 1.0) < 4 * np.sqrt(2 / 400), np.mean(nees)
    assert np.mean(plain) > 10.0, np.mean(plain)


def test_the_steady_state_is_the_filters_own_recursion_bit_for_bit(cfg):
    """steady_state_covariance runs P alone (the state cannot move on zero residuals): the
    covariance Ekf.step gives on those measurements, to the bit, at a heading too."""
    from pipeline.estimators.ekf import Ekf, StepMeasurements, UpdateCounts
    from pipeline.estimators.ekf_model import ekf_model, initial_covariance
    from pipeline.estimators.ekf_state import GP, N_ERR, P_, V_, NominalState
    from pipeline.estimators.ekf_steady import steady_state_covariance

    model = ekf_model(cfg, use_vision=False)
    yaw, every = 0.7, 10
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    heading = dataclasses.replace(model, mag_field_W_mG=Rz.T @ model.mag_field_W_mG)
    z3 = np.zeros(3)
    x = NominalState(z3, z3, np.array([1.0, 0.0, 0.0, 0.0]), z3, z3, z3, z3)
    nav = np.concatenate([np.full(3, model.gps_fix_std_m), np.full(3, model.gps_velocity_std_m_s),
                          np.full(3, model.triad_attitude_std_rad)])  # fmt: skip
    P = initial_covariance(heading, nav, True)
    ekf = Ekf(dataclasses.replace(heading, use_vision=False, gate_probability=1.0))
    f = np.array([0.0, 0.0, model.gravity_m_s2])
    for k in range(1, 201):  # 2 s of the full filter
        gps = (z3, z3) if k % every == 0 else None
        z = StepMeasurements(z3, z3, f, heading.mag_field_W_mG, gps)
        x, P = ekf.step(x, P, z, UpdateCounts())
    T = np.eye(N_ERR)
    for block in (P_, V_, GP):
        T[block, block] = Rz
    assert np.array_equal(T @ P @ T.T, steady_state_covariance(model, every, yaw, 2.0))
