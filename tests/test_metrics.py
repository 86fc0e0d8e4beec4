"""Scoring: closed-form values, the paper's metric, sign invariance, evo agreement, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline import metrics as M
from pipeline.errors import InputError
from pipeline.estimators.common import Estimate
from pipeline.files.tum import format_ns_as_s, read_tum, write_tum
from pipeline.geometry import euler321_to_quat, quat_from_rotvec, quat_mul, quat_normalize


def random_trajectory(
    n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n, dtype=np.int64) * 10_000_000
    p = np.cumsum(rng.normal(0, 0.01, (n, 3)), axis=0) + [0, 0, 3.0]
    q = quat_normalize(np.cumsum(rng.normal(0, 0.01, (n, 4)), axis=0) + [1.0, 0, 0, 0])
    return t, p, q


def test_paper_position_error_closed_form():
    p = np.zeros((5, 3))
    e = M.paper_position_error(p, p + [0.1, -0.2, 0.3])
    assert np.allclose(e, 0.2)
    s = M.summarize(e, 10.0, "1e-1 m")
    assert s.mean == pytest.approx(2.0) and s.var == pytest.approx(0.0, abs=1e-24)
    s = M.summarize(np.array([1.0, 3.0]), 10.0)
    assert (s.mean, s.var, s.std) == pytest.approx((20.0, 100.0, 10.0))


def test_paper_quaternion_error_closed_form_and_sign_invariant():
    a = 0.02
    q_true = np.array([[1.0, 0, 0, 0]])
    q_est = euler321_to_quat(0.0, 0.0, a)[None]
    expect = (abs(1 - np.cos(a / 2)) + abs(np.sin(a / 2))) / 4
    assert M.paper_quaternion_error(q_true, q_est)[0] == pytest.approx(expect)
    assert M.paper_quaternion_error(q_true, -q_est)[0] == pytest.approx(expect)
    rng = np.random.default_rng(0)
    qt = quat_normalize(rng.normal(size=(100, 4)))
    qe = quat_mul(qt, quat_from_rotvec(rng.normal(0, 0.01, (100, 3))))
    flips = np.where(rng.random(100) < 0.5, -1.0, 1.0)[:, None]
    assert np.allclose(M.paper_quaternion_error(qt, qe), M.paper_quaternion_error(qt, flips * qe))
    assert np.allclose(M.paper_quaternion_error(flips * qt, qe), M.paper_quaternion_error(qt, qe))


def test_ate_orientation_and_rpe_closed_form():
    n = 201
    t = np.arange(n, dtype=np.int64) * 10_000_000
    p = np.zeros((n, 3))
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    offset = np.array([0.3, 0.4, 0.0])
    assert M.ate_rmse(p, p + offset) == pytest.approx(0.5)
    # A constant offset has no relative error; a drift of 0.1 m/s gives 0.1 m over 1 s.
    assert M.relative_pose_error(t, p, q, p + offset, q, 1.0).trans_rmse_m == pytest.approx(0.0)
    drift = p + np.outer(t * 1e-9, [0.1, 0.0, 0.0])
    r = M.relative_pose_error(t, p, q, drift, q, 1.0)
    assert r.n_pairs == n - 100 and r.trans_rmse_m == pytest.approx(0.1)
    # A yaw of 2° everywhere: orientation error 2°, RPE rotation 0.
    q2 = np.tile(euler321_to_quat(0, 0, np.radians(2.0)), (n, 1))
    assert np.allclose(M.orientation_error_deg(q, q2), 2.0)
    assert M.relative_pose_error(t, p, q, p, q2, 1.0).rot_rmse_deg == pytest.approx(0.0, abs=1e-6)
    # A yaw rate error of 1°/s: RPE rotation 1° over 1 s.
    q3 = euler321_to_quat(0.0 * t, 0.0 * t, np.radians(1.0) * t * 1e-9)
    assert M.relative_pose_error(t, p, q, p, q3, 1.0).rot_rmse_deg == pytest.approx(1.0)


def test_matching_reports_counts_and_refuses_bad_clocks():
    m = M.match_timestamps(np.arange(10), np.arange(5, 15))
    assert (m.n_matched, m.n_ref, m.n_est) == (5, 10, 10)
    with pytest.raises(InputError, match="not sorted"):
        M.match_timestamps(np.arange(10), np.array([0, 2, 1]))
    with pytest.raises(InputError, match="duplicate"):
        M.match_timestamps(np.array([0, 1, 1, 2]), np.arange(3))
    with pytest.raises(InputError, match="no timestamp in common"):
        M.match_timestamps(np.arange(3), np.arange(10, 13))


def test_trajectory_metrics_counts_partial_overlap():
    rng = np.random.default_rng(1)
    t, p, q = random_trajectory(100, rng)
    m = M.trajectory_metrics(t, p, q, t[20:], p[20:] + 0.01, q[20:], 0.1)
    assert (m.n_matched, m.n_groundtruth, m.n_estimate) == (80, 100, 80)
    assert m.position_paper.mean == pytest.approx(0.1)  # 0.01 m = 0.1 × 10⁻¹ m


def test_nees_and_chi2_interval():
    P = np.tile(np.diag([4.0, 1.0, 0.25]), (2, 1, 1))
    e = np.array([[2.0, 1.0, 0.5], [0.0, 0.0, 0.0]])
    assert np.allclose(M.nees(e, P), [3.0, 0.0])
    lo, hi = M.chi2_interval(3, 1, 0.95)
    assert (lo, hi) == pytest.approx((0.2158, 9.3484), abs=1e-4)
    lo, hi = M.chi2_interval(6, 50, 0.95)
    assert lo < 6 < hi and hi - lo < 2.0
    s = M.nees_summary(np.array([3.0, 0.1, 20.0, 3.0]), 3, 0.95)
    assert s.frac_in_interval == pytest.approx(0.5)


def test_paired_rms_ratio_is_exact_seeded_and_covers_at_its_confidence():
    """The ratio of the two RMSs over the pairs, the same interval for the same input, and a
    90 % interval that holds the population's ratio in about 90 % of repeated experiments (a
    frame's shared part, the view, cancels: the pairs are drawn together)."""
    a, b = np.array([3.0, 4.0]), np.array([1.0, 1.0])
    r = M.paired_rms_ratio(a, b)
    assert r.n == 2 and r.ratio == pytest.approx(np.sqrt(12.5)) and r.rms_reference == 1.0
    assert r == M.paired_rms_ratio(a, b) and r.interval[0] <= r.ratio <= r.interval[1]
    with pytest.raises(ValueError, match="equal non-empty"):
        M.paired_rms_ratio(a, b[:1])
    rng = np.random.default_rng(5)
    true_ratio, covered, trials = 1.3, 0, 300
    for k in range(trials):
        view = rng.lognormal(0.0, 0.6, size=25)  # a frame's difficulty, shared by both
        ref = view * np.abs(rng.normal(1.0, 0.25, size=25))
        est = view * true_ratio * np.abs(rng.normal(1.0, 0.25, size=25))
        lo, hi = M.paired_rms_ratio(est, ref, resamples=400, seed=k).interval
        covered += lo <= true_ratio <= hi
    # a percentile interval under-covers a little at tens of pairs (0.79-0.84 at 6-25 here)
    assert 0.78 <= covered / trials <= 0.97, covered / trials


def test_tum_round_trip_exact(tmp_path):
    rng = np.random.default_rng(2)
    t, p, q = random_trajectory(50, rng)
    t = t + 123  # odd nanoseconds survive
    write_tum(tmp_path / "a.tum", Estimate(t, p, q, np.zeros_like(p)))
    t2, p2, q2 = read_tum(tmp_path / "a.tum")
    assert np.array_equal(t2, t) and np.array_equal(p2, p) and np.allclose(q2, q, atol=0)
    assert format_ns_as_s(1_500_000_123) == "1.500000123"
    (tmp_path / "bad.tum").write_text("0.0 0 0 0 0 0 0 1\n0.0 1 1 1 0 0 0 1\n")
    with pytest.raises(InputError, match="duplicate"):
        read_tum(tmp_path / "bad.tum")


def test_ate_equals_evo_ape_translation_rmse(tmp_path):
    """Our ATE (and orientation error, RPE) equals evo's on the same TUM files."""
    from evo.core import metrics as evo_metrics
    from evo.core import sync
    from evo.tools import file_interface

    rng = np.random.default_rng(3)
    t, p, q = random_trajectory(300, rng)
    pe = p + rng.normal(0, 0.05, p.shape) + np.linspace(0, 0.5, len(p))[:, None]
    qe = quat_mul(q, quat_from_rotvec(rng.normal(0, 0.02, (len(q), 3))))
    write_tum(tmp_path / "gt.tum", Estimate(t, p, q, np.zeros_like(p)))
    write_tum(tmp_path / "est.tum", Estimate(t[10:], pe[10:], qe[10:], np.zeros_like(p[10:])))
    ref = file_interface.read_tum_trajectory_file(str(tmp_path / "gt.tum"))
    est = file_interface.read_tum_trajectory_file(str(tmp_path / "est.tum"))
    ref, est = sync.associate_trajectories(ref, est, max_diff=1e-6)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    evo_rmse = ape.get_statistic(evo_metrics.StatisticsType.rmse)

    tg, pg, qg = read_tum(tmp_path / "gt.tum")
    te, pe2, qe2 = read_tum(tmp_path / "est.tum")
    ours = M.trajectory_metrics(tg, pg, qg, te, pe2, qe2, 1.0)
    assert ours.n_matched == ref.num_poses == 290
    assert ours.ate_rmse_m == pytest.approx(evo_rmse, rel=1e-9)

    ape_rot = evo_metrics.APE(evo_metrics.PoseRelation.rotation_angle_deg)
    ape_rot.process_data((ref, est))
    assert ours.orientation_deg.mean == pytest.approx(
        ape_rot.get_statistic(evo_metrics.StatisticsType.mean), rel=1e-6
    )
    rpe = evo_metrics.RPE(
        evo_metrics.PoseRelation.translation_part, delta=100, delta_unit=evo_metrics.Unit.frames,
        all_pairs=True,
    )  # fmt: skip
    rpe.process_data((ref, est))
    assert ours.rpe.trans_rmse_m == pytest.approx(
        rpe.get_statistic(evo_metrics.StatisticsType.rmse), rel=1e-9
    )
