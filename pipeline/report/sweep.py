"""A sweep's results: one row per setting × seed, as CSV, a Markdown table and PNG figures.

The rows are made by :mod:`pipeline.stages.sweep`; this module only formats them. Figures:
``accuracy.png`` (PnP and ``ekf`` position error and the detection rate per setting, the first
setting's value as a dashed reference) and ``cost.png`` (PnP position error against render
seconds per frame, one point per setting, the Pareto front of the Cycles settings joined; the
ideal reference image, not a render setting, drawn apart).
"""

from __future__ import annotations

import csv
import io
import math
import textwrap
from collections.abc import Sequence
from dataclasses import astuple, dataclass, fields
from pathlib import Path

import numpy as np
from matplotlib import ticker

from pipeline.metrics import RmsRatio
from pipeline.report.plots import plt, save_figure


@dataclass(frozen=True)
class SweepRow:
    """The results of one setting × seed (units in the names)."""

    setting: str
    seed: int
    render_key: str
    detection_rate: float  # frames with an accepted pose / frames
    reproj_rms_px: float  # PnP reprojection RMS, median over frames [px]
    corner_mean_px: float  # detected corners against the projected truth (vision.corner_error)
    corner_rms_px: float
    corner_p95_px: float
    scale_error_pct: float  # the detected pattern's scale against the truth, mean over frames
    scale_error_std_pct: float  # its spread over frames
    pnp_position_rms_mm: float  # vision pose against the true camera pose
    pnp_attitude_rms_mrad: float
    # the vision pose against the pose the same PnP gives on the true corners (the model's
    # floor): what the render and the detector cost, without what the planar model misses
    pnp_render_rms_mm: float
    pnp_floor_rms_mm: float  # that floor against the truth (the print's curl, the calibration)
    ekf_position_mm: float  # mean |p_est - p_true| over the flight
    ekf_attitude_deg: float  # mean attitude error angle
    ekf_nees_pose: float  # mean NEES of the 6-dof pose (consistent: 6)
    hybrid_position_mm: float
    hybrid_attitude_deg: float
    calib_rms_px: float  # the calibration fit used by detection: its reprojection RMS
    calib_fx_error_pct: float  # its fx against the true one
    render_s_per_frame: float  # Cycles seconds per frame (after the first frame)
    render_rss_mib: float  # the render process's peak resident memory
    renderer: str = "cycles"  # or "ideal" (the reference image: not a render setting)


COLUMNS = tuple(f.name for f in fields(SweepRow))


@dataclass(frozen=True)
class BaselineRatio:
    """A setting's PnP position errors against the sweep's baseline setting's, on the frames
    both found: against the truth, and against the model's floor (None: no frame in common)."""

    setting: str
    ratio: RmsRatio | None
    render_ratio: RmsRatio | None


def sweep_csv(rows: Sequence[SweepRow]) -> str:
    """The rows as CSV text (header: the field names; floats with 6 significant digits)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in astuple(r)])
    return buf.getvalue()


def _mean_by_setting(rows: Sequence[SweepRow], attr: str) -> dict[str, float]:
    out: dict[str, list[float]] = {}
    for r in rows:
        out.setdefault(r.setting, []).append(float(getattr(r, attr)))
    return {k: float(np.mean(v)) for k, v in out.items()}


def _f(x: float, nd: int) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{nd}f}"


def _ratio_cells(r: RmsRatio) -> str:
    return (f"{1e3 * r.rms:.2f} | {1e3 * r.rms_reference:.2f} | {_f(r.ratio, 2)} | "
            f"{_f(r.interval[0], 2)}-{_f(r.interval[1], 2)}")  # fmt: skip


def baseline_table(baseline: str, ratios: Sequence[BaselineRatio]) -> list[str]:
    """The report's section of :class:`BaselineRatio` rows (Markdown lines)."""
    conf = next((r.ratio.confidence for r in ratios if r.ratio is not None), 0.9)
    b, c = f"`{baseline}`", f"{100 * conf:.0f} %"
    lines = [
        f"## Against {b}", "",
        f"PnP position RMS over the frames of one flight that both settings found, {b}'s "
        "over the same frames and the ratio, with a paired percentile bootstrap interval over "
        f"the frames ({c}): against the truth, then against the model's floor (the pose the "
        "same PnP gives on the true corners: what the render and the detector cost, without "
        "what the planar model misses).", "",
        f"| setting | frames | PnP [mm] | {b} [mm] | × {b} | {c} interval | against its floor "
        f"[mm] | {b} [mm] | × {b} | {c} interval |",
        "|---" * 10 + "|",
    ]  # fmt: skip
    for r in ratios:
        if r.ratio is None or r.render_ratio is None:
            lines.append(f"| {r.setting} | 0 |" + " – |" * 8)
            continue
        lines.append(f"| {r.setting} | {r.ratio.n} | {_ratio_cells(r.ratio)} | "
                     f"{_ratio_cells(r.render_ratio)} |")  # fmt: skip
    return lines + [""]


def render_sweep_report(
    title: str, spec_name: str, rows: Sequence[SweepRow], plots: Sequence[str],
    ratios: Sequence[BaselineRatio] | None = None, baseline: str | None = None,
) -> str:  # fmt: skip
    """The sweep's ``report.md``: the table (seed means per setting), each setting against the
    ``baseline`` setting (``ratios``, if the sweep names one) and the figures."""
    settings = list(dict.fromkeys(r.setting for r in rows))
    seeds = sorted({r.seed for r in rows})
    cols = [
        ("detection rate", "detection_rate", 3), ("reproj. RMS [px]", "reproj_rms_px", 3),
        ("corner RMS [px]", "corner_rms_px", 3), ("corner p95 [px]", "corner_p95_px", 3),
        ("scale error [%]", "scale_error_pct", 4),
        ("PnP position RMS [mm]", "pnp_position_rms_mm", 2),
        ("PnP attitude RMS [mrad]", "pnp_attitude_rms_mrad", 2),
        ("PnP against its floor [mm]", "pnp_render_rms_mm", 2),
        ("PnP floor [mm]", "pnp_floor_rms_mm", 2),
        ("ekf position [mm]", "ekf_position_mm", 2),
        ("ekf attitude [deg]", "ekf_attitude_deg", 3), ("ekf pose NEES (6)", "ekf_nees_pose", 2),
        ("hybrid position [mm]", "hybrid_position_mm", 2),
        ("calib. RMS [px]", "calib_rms_px", 3), ("calib. fx error [%]", "calib_fx_error_pct", 3),
        ("render [s/frame]", "render_s_per_frame", 2), ("render RSS [MiB]", "render_rss_mib", 0),
    ]  # fmt: skip
    means = {attr: _mean_by_setting(rows, attr) for _, attr, _ in cols}
    lines = [
        f"# {title}", "",
        f"Sweep file `{spec_name}`; seeds {seeds}; values are means over the seeds. "
        "Columns: `pipeline/report/sweep.py` (SweepRow); every row's settings are in "
        "`sweep.yaml` and each run's `config.yaml`.", "",
        "| setting | " + " | ".join(c for c, _, _ in cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]  # fmt: skip
    for s in settings:
        cells = [_f(means[attr][s], nd) for _, attr, nd in cols]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines.append("")
    if ratios is not None and baseline is not None:
        lines += baseline_table(baseline, ratios)
    lines += [f"![{p}](plots/{p})" for p in plots]
    return "\n".join(lines) + "\n"


def _pareto(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both x and y (lower is better), by x."""
    order = np.lexsort((y, x))
    front, best = [], math.inf
    for i in order:
        if y[i] < best:
            front.append(i)
            best = y[i]
    return np.array(front, dtype=int)


def write_sweep_plots(
    out_dir: Path, rows: Sequence[SweepRow], title: str, conditions: str = ""
) -> list[str]:
    """``accuracy.png`` and ``cost.png`` in ``out_dir`` (module docstring); their names.

    ``conditions`` (preset, flight, seeds, code revision) is printed under both titles.
    """
    settings = list(dict.fromkeys(r.setting for r in rows))
    subtitle = f"\n{conditions}" if conditions else ""
    pnp = _mean_by_setting(rows, "pnp_position_rms_mm")
    ekf = _mean_by_setting(rows, "ekf_position_mm")
    det = _mean_by_setting(rows, "detection_rate")
    cost = _mean_by_setting(rows, "render_s_per_frame")
    y = np.arange(len(settings))
    fig, axes = plt.subplots(1, 3, figsize=(13, 1.2 + 0.38 * len(settings)), sharey=True)
    labels = ("PnP position RMS [mm]", "ekf position error [mm]", "detection rate")
    for ax, data, label in zip(axes, (pnp, ekf, det), labels):
        vals = np.array([data[s] for s in settings])
        ax.barh(y, np.nan_to_num(vals), color="tab:blue" if ax is not axes[1] else "tab:green")
        ax.axvline(vals[0], color="k", ls="--", lw=0.8)
        pos = vals[np.isfinite(vals) & (vals > 0)]
        if label != "detection rate" and len(pos) and pos.max() > 20 * pos.min():
            ax.set_xscale("log")  # effects spanning decades: every bar readable
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, settings)
    axes[0].invert_yaxis()
    fig.suptitle(title + " (dashed: the first setting)" + subtitle)
    fig.tight_layout()
    save_figure(fig, out_dir / "accuracy.png")
    x = np.array([cost[s] for s in settings])
    v = np.array([pnp[s] for s in settings])
    ideal = {r.setting for r in rows if r.renderer == "ideal"}
    is_ideal = np.array([s in ideal for s in settings])
    fig, (ax, key) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [3, 2]})
    ax.scatter(x[~is_ideal], v[~is_ideal], color="tab:blue", label="Cycles")
    if is_ideal.any():
        ax.scatter(x[is_ideal], v[is_ideal], color="tab:gray", marker="s", label="ideal image")
    finite = np.isfinite(v) & np.isfinite(x)
    ok = finite & ~is_ideal
    for i in np.flatnonzero(finite):  # numbered points, the names in the key beside
        ax.annotate(str(i + 1), (x[i], v[i]), fontsize=8, xytext=(4, 3),
                    textcoords="offset points")  # fmt: skip
    if ok.any():
        idx = np.flatnonzero(ok)[_pareto(x[ok], v[ok])]
        ax.plot(x[idx], v[idx], color="tab:orange", lw=1, label="Pareto front (Cycles)")
    for vals, set_scale, axis in ((x, ax.set_xscale, ax.xaxis), (v, ax.set_yscale, ax.yaxis)):
        pos = vals[np.isfinite(vals) & (vals > 0)]
        if len(pos) and pos.max() > 10 * pos.min():
            set_scale("log")  # costs and errors spanning decades
            axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            axis.set_minor_formatter(ticker.NullFormatter())
    ax.legend(fontsize=8)
    ax.set_xlabel("render time [s / frame]")
    ax.set_ylabel("PnP position RMS [mm]")
    ax.grid(alpha=0.3, which="both")
    key.axis("off")
    names = "\n".join(f"{i + 1}. {textwrap.shorten(s, 60)}" for i, s in enumerate(settings))
    key.text(0.0, 1.0, names, va="top", fontsize=8, transform=key.transAxes)
    fig.suptitle(title + subtitle, fontsize=10)
    fig.tight_layout()
    save_figure(fig, out_dir / "cost.png")
    return ["accuracy.png", "cost.png"]
