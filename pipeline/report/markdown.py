"""``report.md`` of one run and of the paper reproduction: our tables beside the paper's."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from pipeline.estimators.runner import Evaluation
from pipeline.report.paper_reference import (
    PAPER_MACHINE,
    PAPER_TABLES,
    PAPER_TIMING,
    TABLE_OF,
    paper_cells,
)


def _fmt(x: float | None, nd: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def render_report(res: Evaluation, doc: dict[str, Any], plot_files: Sequence[str] = ()) -> str:
    """``report.md``: our tables beside the paper's Tables III-V.

    ``doc`` is the run's ``metrics.json`` content; ``plot_files`` the PNG names in ``plots/``.
    """
    kind = (
        "hover" if res.trajectory == "hover" else "random" if res.trajectory == "random" else None
    )
    lines = [f"# Evaluation of run `{res.run_name}` (trajectory `{res.trajectory}`)", ""]
    lines += [f"- Vision: {res.vision.message}."]
    v = doc["vision"]
    if "n_frames" in v:
        lines.append(
            f"- Frames: {v['n_frames']}, board found in {v['n_found']} "
            f"(detection rate {100 * (v['detection_rate'] or 0):.1f} %)."
        )
    acc = res.vision_accuracy
    if acc:
        sp, sa = acc["position_std_xyz_m"], acc["attitude_std_xyz_rad"]
        lines.append(
            f"- Vision pose error vs truth ({acc['n']} found frames): position RMS "
            f"{1e3 * acc['position_rms_m']:.2f} mm (std x/y/z "
            f"{', '.join(f'{1e3 * v:.2f}' for v in sp)} mm), attitude RMS "
            f"{1e3 * acc['attitude_rms_rad']:.2f} mrad "
            f"(std {', '.join(f'{1e3 * v:.2f}' for v in sa)} mrad)"
            + (f"; NEES of the covariance the ekf is given {acc['nees_pose']['mean']:.2f} "
               f"(6 dof)." if "nees_pose" in acc else ".")
        )  # fmt: skip
    for note in res.notes:
        lines.append(f"- {note}")
    if res.conditions:
        c = res.conditions
        lines.append(
            f"- Conditions: {c['wind']}; motors {c['motors']}; IMU vibration {c['vibration']}; "
            f"controller on the {c['feedback']}; estimators start from {c['start']}; "
            f"accelerometer sample {c['accel_sample']}; seed {c['seed']}."
        )
    conv = {n: r.extra["time_to_converge_s"] for n, r in res.methods.items()
            if "time_to_converge_s" in r.extra}  # fmt: skip
    if conv and res.conditions:
        lines.append(
            "- Time to converge (first board sighting → position error under "
            f"{100 * res.conditions['converged_position_m']:g} cm for good): "
            + ", ".join(f"{n} {_fmt(v, 2)} s" for n, v in conv.items())
            + "."
        )
    table = TABLE_OF.get(kind or "", None)
    lines += ["", "## Paper metric (mean ± variance; std in brackets)", ""]
    head = "| method | position (10⁻¹ m) | quaternion (10⁻³) | matched samples |"
    if table:
        head += f" paper Table {table} position | paper quaternion |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for name, r in res.methods.items():
        pp, qq = r.metrics.position_paper, r.metrics.quaternion_paper
        row = (
            f"| {name} | {pp.mean:.4f} ± {pp.var:.4f} ({pp.std:.4f}) "
            f"| {qq.mean:.4f} ± {qq.var:.4f} ({qq.std:.4f}) "
            f"| {r.metrics.n_matched}/{r.metrics.n_groundtruth} |"
        )
        if table and kind:
            row += f" {paper_cells(kind, name)} |"
        lines.append(row)
    lines += [
        "",
        "## Other metrics",
        "",
        "| method | ATE RMSE [m] | mean |Δp| [m] | orientation mean [deg] "
        f"| RPE {res.methods['conventional'].metrics.rpe.delta_s:g} s trans RMSE [m] "
        "| RPE rot RMSE [deg] |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in res.methods.items():
        m = r.metrics
        lines.append(
            f"| {name} | {m.ate_rmse_m:.5f} | {m.position_norm.mean:.5f} | "
            f"{m.orientation_deg.mean:.4f} | {_fmt(m.rpe.trans_rmse_m, 5)} | "
            f"{_fmt(m.rpe.rot_rmse_deg, 4)} |"
        )
    nees_rows = [(n, r) for n, r in res.methods.items() if r.nees]
    if nees_rows:
        conf = next(iter(nees_rows[0][1].nees.values())).confidence
        lines += [
            "",
            f"## Covariance honesty (NEES; a consistent filter has mean ≈ dof and "
            f"≈ {100 * conf:.0f} % of samples inside the per-sample χ² interval)",
            "",
            "| method | block | dof | mean NEES | median | share inside χ² interval | interval |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r in nees_rows:
            for block, s in r.nees.items():
                lines.append(
                    f"| {name} | {block} | {s.dof} | {s.mean:.2f} | {s.median:.2f} | "
                    f"{100 * s.frac_in_interval:.1f} % | "
                    f"[{s.interval[0]:.2f}, {s.interval[1]:.2f}] |"
                )
    t = res.timing_ms
    lines += ["", "## Compute time per iteration (paper Table V)", ""]
    lines += [
        "| | image detection (per frame) | MEMS | hybrid | ekf | gps_ekf |",
        "|---|---|---|---|---|---|",
    ]

    def cell(name: str) -> str:
        if f"{name}_ms" not in t:
            return "—"
        total = t[f"{name}_ms"]
        if math.isfinite(total):
            return f"{total:.3f} ms"
        return f"{t[f'{name}_compute_only_ms']:.3f} ms + vision n/a"

    det = t["image_detection_ms"]
    lines.append(
        f"| ours (this machine) | {_fmt(det) + ' ms' if math.isfinite(det) else 'n/a'} | "
        f"{t['mems_ms']:.3f} ms | {cell('hybrid')} | {cell('ekf')} | {t['gps_ekf_ms']:.3f} ms |"
    )
    if kind:
        pt = PAPER_TIMING[kind]
        lines.append(
            f"| paper ({kind}, {PAPER_MACHINE}) | {pt.detection_ms} ms | {pt.mems_ms} ms | "
            f"{pt.hybrid_ms} ms | — | — |"
        )
    lines += [
        "",
        "Hybrid and ekf include the vision time amortised over all steps (n/a when the detection",
        "time is unknown). Estimator times are whole-run wall time / steps, pure Python.",
        "",
        "## Plots",
        "",
    ]
    for name in sorted(plot_files):
        lines.append(f"![{name.removesuffix('.png')}](plots/{name})")
    return "\n".join(lines) + "\n"


def checks(tables: dict[str, Any]) -> list[tuple[str, bool]]:
    """The issue's claims, evaluated on the hover table."""
    out: list[tuple[str, bool]] = []
    hv = tables.get("hover", {}).get("methods", {})
    if "ekf" in hv:
        p = hv["ekf"]["position_paper"]["mean"]
        q = hv["ekf"]["quaternion_paper"]["mean"]
        out.append((f"hover ekf position error {p / 10 * 1e3:.2f} mm <= 5 mm", p <= 0.05))
        out.append((f"hover ekf quaternion error {q / 1e3:.2e} <= 1e-3", q <= 1.0))
        ref = PAPER_TABLES["hover"]["hybrid"]
        ph, qh = ref.position[0], ref.quaternion[0]
        out.append(
            (f"ekf 10x better than the paper's hybrid ({ph / p:.1f}x position, {qh / q:.1f}x "
             "quaternion)", ph / p >= 10 and qh / q >= 10)
        )  # fmt: skip
    if "hybrid" in hv and "conventional" in hv:
        r = hv["conventional"]["position_paper"]["mean"] / hv["hybrid"]["position_paper"]["mean"]
        out.append(
            (f"hover hybrid position error {r:.1f}x lower than conventional (>= 5x)", r >= 5)
        )
    return out


def render_paper_report(
    tables: dict[str, Any], preset: str, vision: str, conditions: dict[str, Any] | None = None
) -> str:
    """``report.md`` of the reproduction: our Tables III-V beside the paper's."""
    src = (
        f"rendered frames (preset `{preset}`), detected and PnP-solved"
        if vision == "frames"
        else "SYNTHETIC vision poses (ground truth + noise; no rendering, no detection)"
        if vision == "synthetic"
        else "none (MEMS/GPS methods only)"
    )
    lines = ["# Reproduction of the paper's Tables III-V", "", f"Vision: {src}.", ""]
    if conditions:
        c = conditions
        lines += [
            f"Conditions: {c['wind']}; motors {c['motors']}; controller on the {c['feedback']}; "
            f"estimators start from {c['start']} (configs/paper.yaml is the paper's).",
            "",
        ]
    for kind, roman in TABLE_OF.items():
        if kind not in tables:
            continue
        t = tables[kind]
        lines += [
            f"## Table {roman}: {kind} ({len(t['episodes'])} episodes)",
            "",
            "| method | samples | position (10⁻¹ m) | quaternion (10⁻³) | paper position | paper "
            "quaternion |",
            "|---|---|---|---|---|---|",
        ]
        for method, r in t["methods"].items():
            pp, qq = r["position_paper"], r["quaternion_paper"]
            paper = paper_cells(kind, method)
            lines.append(
                f"| {method} | {r['n_samples']} | {pp['mean']:.4f} ± {pp['var']:.4f} | "
                f"{qq['mean']:.4f} ± {qq['var']:.4f} | {paper} |"
            )
        lines.append("")
    lines += [
        "Mean ± variance of the pooled per-sample errors (paper metric: component-wise absolute",
        "difference, averaged; quaternions sign-aligned).",
        "",
        "## Table V: compute time per iteration [ms]",
        "",
        "| flight | image detection | MEMS | hybrid | ekf | gps_ekf | "
        f"paper ({PAPER_MACHINE}): detection, MEMS, hybrid |",
        "|---|---|---|---|---|---|---|",
    ]

    def f(x: float | None) -> str:
        return "n/a" if x is None or not math.isfinite(x) else f"{x:.3f}"

    for kind in ("hover", "random"):
        if kind not in tables:
            continue
        tm = tables[kind]["timing_ms_per_iteration"]
        hy = tm.get("hybrid_ms", tm.get("hybrid_compute_only_ms"))
        ek = tm.get("ekf_ms", tm.get("ekf_compute_only_ms"))
        note = "" if "hybrid_ms" in tm else " (compute only)"
        pt = PAPER_TIMING[kind]
        lines.append(
            f"| {kind} | {f(tm.get('image_detection_ms'))} | {f(tm.get('mems_ms'))} | "
            f"{f(hy)}{note} | {f(ek)}{note} | {f(tm.get('gps_ekf_ms'))} | "
            f"{pt.detection_ms}, {pt.mems_ms}, {pt.hybrid_ms} |"
        )
    lines += ["", "## Claims", ""]
    for text, ok in checks(tables):
        lines.append(f"- [{'x' if ok else ' '}] {text}")
    return "\n".join(lines) + "\n"
