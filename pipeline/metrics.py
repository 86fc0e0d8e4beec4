"""Scoring estimated trajectories against ground truth: pure functions, no file IO, no plots.

All metrics are computed in the world frame W without any alignment: the estimators and the
ground truth share W (the board defines it), so aligning would hide real errors (evo's ``ape``
without ``--align`` gives the same ATE). Samples are matched by exact integer timestamps; the
number matched out of how many is always reported, and unsorted or duplicate timestamps are
refused (InputError), never silently dropped.

The paper's metric (Tables III-IV)
----------------------------------
The paper defines the error as "the absolute difference between the true and the observed
state", averaged over 10,000 samples, and prints "mean ± variance". We read it literally,
component-wise: for sample k,

    e_p[k] = (1/3) Σ_i |p_true,i[k] - p_est,i[k]|                 [m]   (reported in 10⁻¹ m)
    e_q[k] = (1/4) Σ_i |q_true,i[k] - s_k q_est,i[k]|             []    (reported in 10⁻³)

with ``s_k = ±1`` chosen so that ``s_k q_est · q_true ≥ 0`` (q and -q are the same rotation).
The table's mean is ``mean_k e[k]`` and its variance ``var_k e[k]`` (in the table's scaled units,
squared); the std is reported too. The norm ``|p_true - p_est|`` is reported separately as ATE.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.special import gammaincinv

from pipeline.errors import InputError
from pipeline.geometry import (
    FloatArray,
    quat_angle_rad,
    quat_conj,
    quat_mul,
    quat_sign_align,
    quat_to_rotmat,
    quat_to_rotvec,
)
from pipeline.timestamps import check_timestamps


@dataclass(frozen=True)
class Match:
    """Which samples of a reference and an estimate share a timestamp."""

    ref_index: np.ndarray  # (M,) int
    est_index: np.ndarray  # (M,) int
    n_ref: int
    n_est: int

    @property
    def n_matched(self) -> int:
        return len(self.ref_index)


def chi2_ppf(p: float, dof: float) -> float:
    """Quantile ``p`` of the χ² distribution with ``dof`` degrees of freedom.

    The value of ``scipy.stats.chi2.ppf`` to the bit (its own formula, ``2 P⁻¹(dof/2, p)``
    with ``P`` the regularised lower incomplete gamma function): importing ``scipy.stats``
    costs a stage's process about 1 s, ``scipy.special`` a tenth of it.
    """
    return float(2.0 * gammaincinv(dof / 2.0, p))


def match_timestamps(ref_ns: np.ndarray, est_ns: np.ndarray, what: str = "estimate") -> Match:
    """Match two integer-nanosecond clocks exactly.

    Raises
    ------
    InputError
        If either clock is unsorted or has duplicates, or nothing matches.
    """
    ref = np.asarray(ref_ns, dtype=np.int64)
    est = np.asarray(est_ns, dtype=np.int64)
    check_timestamps(ref, "ground truth")
    check_timestamps(est, what)
    common, i_ref, i_est = np.intersect1d(ref, est, assume_unique=True, return_indices=True)
    if len(common) == 0:
        raise InputError(f"{what}: no timestamp in common with the ground truth")
    return Match(i_ref, i_est, len(ref), len(est))


def paper_position_error(p_true_W: FloatArray, p_est_W: FloatArray) -> FloatArray:
    """Per-sample paper error ``e_p[k] = mean_i |Δp_i|`` [m], shape (N,)."""
    return np.mean(np.abs(np.asarray(p_true_W) - np.asarray(p_est_W)), axis=-1)


def paper_quaternion_error(q_true_WB: FloatArray, q_est_WB: FloatArray) -> FloatArray:
    """Per-sample paper error ``e_q[k] = mean_i |q_true,i - s q_est,i|`` [], sign-aligned, (N,)."""
    q_true = np.asarray(q_true_WB, dtype=np.float64)
    q_est = quat_sign_align(q_est_WB, q_true)
    return np.mean(np.abs(q_true - q_est), axis=-1)


@dataclass(frozen=True)
class Summary:
    """Mean, variance and standard deviation of a sample, in the stated unit."""

    mean: float
    var: float
    std: float
    unit: str


def summarize(x: FloatArray, scale: float = 1.0, unit: str = "") -> Summary:
    """Summary of ``x * scale`` (e.g. ``scale=10`` for metres → 10⁻¹ m)."""
    y = np.asarray(x, dtype=np.float64) * scale
    return Summary(float(np.mean(y)), float(np.var(y)), float(np.std(y)), unit)


def ate_rmse(p_true_W: FloatArray, p_est_W: FloatArray) -> float:
    """Absolute trajectory error: ``sqrt(mean_k |p_true - p_est|²)`` [m], no alignment."""
    d = np.asarray(p_true_W) - np.asarray(p_est_W)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))


def orientation_error_deg(q_true_WB: FloatArray, q_est_WB: FloatArray) -> FloatArray:
    """Geodesic angle between true and estimated attitude [deg], shape (N,)."""
    return np.degrees(quat_angle_rad(q_true_WB, q_est_WB))


@dataclass(frozen=True)
class Rpe:
    """Relative pose error over a fixed interval (translation [m], rotation [deg])."""

    delta_s: float
    n_pairs: int
    trans_rmse_m: float
    trans_mean_m: float
    rot_rmse_deg: float
    rot_mean_deg: float


def relative_pose_error(
    timestamps_ns: np.ndarray,
    p_true_W: FloatArray,
    q_true_WB: FloatArray,
    p_est_W: FloatArray,
    q_est_WB: FloatArray,
    delta_s: float,
) -> Rpe:
    """RPE over ``delta_s``: for every pair (i, j) with ``t_j - t_i = delta_s`` exactly,
    ``E = (T_true,i⁻¹ T_true,j)⁻¹ (T_est,i⁻¹ T_est,j)``; translation = ``|t(E)|``, rotation =
    ``angle(R(E))``. Pairs are found on the samples' own (matched) clock, so gaps never pair
    samples further apart than ``delta_s``.
    """
    t = np.asarray(timestamps_ns, dtype=np.int64)
    d_ns = int(round(delta_s * 1e9))
    j = np.searchsorted(t, t + d_ns)
    ok = j < len(t)
    ok[ok] = t[j[ok]] == t[ok] + d_ns
    i = np.flatnonzero(ok)
    j = j[ok]
    if len(i) == 0:
        nan = float("nan")
        return Rpe(delta_s, 0, nan, nan, nan, nan)

    def rel(p: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        Ri = quat_to_rotmat(q[i])
        dp = np.einsum("nji,nj->ni", Ri, p[j] - p[i])  # R_i^T (p_j - p_i)
        dq = quat_mul(quat_conj(q[i]), q[j])
        return dp, dq

    dp_t, dq_t = rel(np.asarray(p_true_W), np.asarray(q_true_WB))
    dp_e, dq_e = rel(np.asarray(p_est_W), np.asarray(q_est_WB))
    # E = rel_true^-1 rel_est: translation R_rel_true^T (dp_e - dp_t), rotation dq_t^-1 dq_e.
    R_t = quat_to_rotmat(dq_t)
    e_t = np.linalg.norm(np.einsum("nji,nj->ni", R_t, dp_e - dp_t), axis=-1)
    e_r = np.degrees(np.linalg.norm(quat_to_rotvec(quat_mul(quat_conj(dq_t), dq_e)), axis=-1))
    return Rpe(
        delta_s, len(i),
        float(np.sqrt(np.mean(e_t**2))), float(np.mean(e_t)),
        float(np.sqrt(np.mean(e_r**2))), float(np.mean(e_r)),
    )  # fmt: skip


def nees(error: FloatArray, covariance: FloatArray) -> FloatArray:
    """Normalised estimation error squared ``eᵀ P⁻¹ e`` per sample.

    Parameters
    ----------
    error : (N, d)
        True minus estimated state, in the filter's error coordinates.
    covariance : (N, d, d)
        The filter's covariance of that error.
    """
    e = np.asarray(error, dtype=np.float64)
    sol = np.linalg.solve(np.asarray(covariance, dtype=np.float64), e[..., None])[..., 0]
    return np.einsum("ni,ni->n", e, sol)


def chi2_interval(dof: int, n_averaged: int, confidence: float) -> tuple[float, float]:
    """Two-sided interval for the mean of ``n_averaged`` independent χ²(dof) values.

    For one sample (``n_averaged=1``) it is the interval a single NEES value of a consistent
    filter falls in with probability ``confidence``; for a mean over M independent Monte-Carlo
    runs it is ``χ²_{M·dof}(α/2, 1-α/2) / M`` (Bar-Shalom, Li, Kirubarajan 2001, §5.4).
    """
    a = 1.0 - confidence
    m = dof * n_averaged
    return chi2_ppf(a / 2, m) / n_averaged, chi2_ppf(1 - a / 2, m) / n_averaged


@dataclass(frozen=True)
class NeesSummary:
    """How honest a covariance is: NEES statistics over one run."""

    dof: int
    mean: float  # time average; a consistent filter gives ≈ dof
    median: float
    frac_in_interval: float  # share of samples inside the per-sample χ² interval (≈ confidence)
    interval: tuple[float, float]  # per-sample two-sided χ²(dof) interval
    confidence: float


def nees_summary(values: FloatArray, dof: int, confidence: float) -> NeesSummary:
    """Summarise per-sample NEES values of one run (consecutive samples are correlated, so the
    time average is compared with ``dof`` and the per-sample interval, not a tighter bound)."""
    v = np.asarray(values, dtype=np.float64)
    lo, hi = chi2_interval(dof, 1, confidence)
    inside = float(np.mean((v >= lo) & (v <= hi)))
    return NeesSummary(dof, float(np.mean(v)), float(np.median(v)), inside, (lo, hi), confidence)


@dataclass(frozen=True)
class TrajectoryMetrics:
    """Every score of one estimated trajectory."""

    n_matched: int
    n_groundtruth: int
    n_estimate: int
    position_paper: Summary  # 10⁻¹ m, paper Tables III-IV
    quaternion_paper: Summary  # 10⁻³
    position_norm: Summary  # |Δp| [m]
    ate_rmse_m: float
    orientation_deg: Summary
    rpe: Rpe

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def trajectory_metrics(
    gt_timestamps_ns: np.ndarray,
    p_true_W: FloatArray,
    q_true_WB: FloatArray,
    est_timestamps_ns: np.ndarray,
    p_est_W: FloatArray,
    q_est_WB: FloatArray,
    rpe_delta_s: float,
    what: str = "estimate",
) -> TrajectoryMetrics:
    """Match an estimate to the ground truth and compute all its metrics."""
    m = match_timestamps(gt_timestamps_ns, est_timestamps_ns, what)
    pt, qt = np.asarray(p_true_W)[m.ref_index], np.asarray(q_true_WB)[m.ref_index]
    pe, qe = np.asarray(p_est_W)[m.est_index], np.asarray(q_est_WB)[m.est_index]
    if not (np.all(np.isfinite(pe)) and np.all(np.isfinite(qe))):
        raise InputError(f"{what}: non-finite values in the estimate")
    t = np.asarray(gt_timestamps_ns)[m.ref_index]
    return TrajectoryMetrics(
        n_matched=m.n_matched,
        n_groundtruth=m.n_ref,
        n_estimate=m.n_est,
        position_paper=summarize(paper_position_error(pt, pe), 10.0, "1e-1 m"),
        quaternion_paper=summarize(paper_quaternion_error(qt, qe), 1e3, "1e-3"),
        position_norm=summarize(np.linalg.norm(pt - pe, axis=-1), 1.0, "m"),
        ate_rmse_m=ate_rmse(pt, pe),
        orientation_deg=summarize(orientation_error_deg(qt, qe), 1.0, "deg"),
        rpe=relative_pose_error(t, pt, qt, pe, qe, rpe_delta_s),
    )


def navigation_nees_values(
    e_p_W: FloatArray, e_v_W: FloatArray, e_theta_B: FloatArray, P: FloatArray
) -> dict[str, FloatArray]:
    """Per-sample NEES of the position, attitude, pose (p, θ) and navigation (p, v, θ) blocks.

    ``P`` is (N, ≥9, ≥9) with the error-state order ``δp, δv, δθ`` in rows 0-8 (the EKF's);
    the errors are truth minus estimate, ``e_theta_B`` the body-frame rotation vector
    ``Log(q_estᵀ ⊗ q_true)``.
    """
    blocks = {
        "position": (e_p_W, [0, 1, 2]),
        "attitude": (e_theta_B, [6, 7, 8]),
        "pose": (np.hstack([e_p_W, e_theta_B]), [0, 1, 2, 6, 7, 8]),
        "navigation": (np.hstack([e_p_W, e_v_W, e_theta_B]), list(range(9))),
    }
    return {name: nees(e, P[:, idx][:, :, idx]) for name, (e, idx) in blocks.items()}


def navigation_nees(
    e_p_W: FloatArray, e_v_W: FloatArray, e_theta_B: FloatArray, P: FloatArray, confidence: float
) -> dict[str, NeesSummary]:
    """:func:`navigation_nees_values` summarised (:func:`nees_summary`) per block."""
    values = navigation_nees_values(e_p_W, e_v_W, e_theta_B, P)
    dof = {"position": 3, "attitude": 3, "pose": 6, "navigation": 9}
    return {name: nees_summary(v, dof[name], confidence) for name, v in values.items()}


def time_to_converge(t_ns: np.ndarray, err: FloatArray, t_start_ns: int, threshold: float) -> float:
    """Time [s] from ``t_start_ns`` to the first sample after which ``err`` stays below
    ``threshold`` for good (the first sample at or after the start if it is never above it
    there; NaN if the last sample is not below it or no sample follows the start).
    """
    after = np.flatnonzero(np.asarray(t_ns) >= t_start_ns)
    if len(after) == 0 or not err[after[-1]] < threshold:
        return math.nan
    above = after[~(err[after] < threshold)]
    k = after[0] if len(above) == 0 else above[-1] + 1
    return float(int(t_ns[k]) - int(t_start_ns)) * 1e-9


@dataclass(frozen=True)
class RmsRatio:
    """One error's RMS over paired samples as a ratio to another's, with a bootstrap interval."""

    n: int  # the pairs
    rms: float  # RMS of the errors of interest over the pairs [their unit]
    rms_reference: float  # RMS of the reference's errors over the same pairs
    ratio: float  # rms / rms_reference
    interval: tuple[float, float]  # the ratio's two-sided bootstrap percentile interval
    confidence: float


def paired_rms_ratio(
    errors: FloatArray,
    errors_reference: FloatArray,
    confidence: float = 0.9,
    resamples: int = 4000,
    seed: int = 0,
) -> RmsRatio:
    """``RMS(errors) / RMS(errors_reference)`` over paired samples (the same frame in both) and
    its percentile bootstrap interval: ``resamples`` draws of the pairs with replacement, the
    same draw for both, so what the pairs share (the view, the frame's noise) cancels in the
    ratio. Seeded: the same input gives the same interval. At tens of pairs a percentile
    interval is a little narrow: a 90 % one held the true ratio in 79-84 % of simulated
    sweeps of 6-25 frames (tests/test_metrics.py).

    Parameters
    ----------
    errors, errors_reference : (N,)
        The two error magnitudes of each pair (e.g. a PnP position error's norm [m]).
    """
    a = np.asarray(errors, dtype=np.float64)
    b = np.asarray(errors_reference, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError(f"paired errors: two equal non-empty 1-D arrays, not {a.shape}, {b.shape}")
    rms, rms_ref = float(np.sqrt(np.mean(a**2))), float(np.sqrt(np.mean(b**2)))
    draws = np.random.default_rng(seed).integers(0, len(a), size=(resamples, len(a)))
    with np.errstate(divide="ignore", invalid="ignore"):
        boot = np.sqrt(np.mean(a[draws] ** 2, axis=1) / np.mean(b[draws] ** 2, axis=1))
        ratio = rms / rms_ref if rms_ref > 0 else math.inf
    tail = 50.0 * (1.0 - confidence)
    lo, hi = np.percentile(boot, [tail, 100.0 - tail])
    return RmsRatio(len(a), rms, rms_ref, float(ratio), (float(lo), float(hi)), confidence)
