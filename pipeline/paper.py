"""The ``paper`` stage: reproduce the paper's Tables III-V over several episodes, resumably.

``python -m pipeline paper --out DIR [--quality NAME] [--vision render|synthetic] [--config F]``

Episodes: ``estimators.evaluation.paper_hover_episodes`` hover flights (30 s, Table III) and
``paper_random_episodes`` random-start flights (Table IV), seeds 0, 1, …; with the defaults
4 × 3001 and 7 × 1501 samples, about the paper's 10,000 per table. Each episode is a run
directory ``DIR/<traj>-seed<N>``: simulated if missing, rendered with ``blender.render`` at
``--quality`` (``--vision render``; the renderer resumes frame by frame), then evaluated. An
episode whose ``metrics.json`` exists is not redone, so an interrupted reproduction resumes
where it stopped. ``--vision synthetic`` skips rendering and uses synthetic vision poses (ground
truth + noise): a quick version whose numbers the report labels as such.

The tables pool the per-sample errors of all episodes of a kind (mean ± variance of the pooled
samples, as the paper's 10,000-sample figures) and give the spread of the per-episode means.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from pipeline import metrics as M
from pipeline.config import REPO_ROOT, Config, load_config
from pipeline.errors import InputError, UserError
from pipeline.estimators.tum import read_tum
from pipeline.evaluate import METHODS, PAPER_TABLES, PAPER_TIMING_MS, evaluate, frames_present
from pipeline.rundir import RunPaths, read_cam_index, read_groundtruth, write_text_atomic
from pipeline.simulate import simulate

log = logging.getLogger(__name__)

PaperVision = Literal["render", "synthetic"]


@dataclass(frozen=True)
class Episode:
    trajectory: str  # "hover" or "random"
    seed: int

    @property
    def name(self) -> str:
        return f"{self.trajectory}-seed{self.seed}"


def episodes(cfg: Config) -> list[Episode]:
    """The episodes of the reproduction, hover first."""
    ev = cfg.estimators.evaluation
    return [Episode("hover", s) for s in range(ev.paper_hover_episodes)] + [
        Episode("random", s) for s in range(ev.paper_random_episodes)
    ]


def frames_complete(paths: RunPaths) -> bool:
    """Every timestamp of ``cam0/data.csv`` has its PNG."""
    if not frames_present(paths):
        return False
    t, names = read_cam_index(paths.cam)
    return all((paths.cam_frames / n).is_file() for n in names)


def render(run_dir: Path, quality: str) -> None:
    """Render a run with ``python -m blender.render`` in a subprocess (resumable there)."""
    cmd = [sys.executable, "-m", "blender.render", "--run", str(run_dir), "--quality", quality]
    log.info("%s", " ".join(cmd))
    proc = subprocess.run(cmd, cwd=REPO_ROOT)
    if proc.returncode != 0:
        raise UserError(f"{run_dir}: rendering failed (exit {proc.returncode})")


def run_episode(
    ep: Episode, out: Path, cfg: Config, quality: str, vision: PaperVision, progress: bool
) -> Path:
    """Simulate, render and evaluate one episode unless already done; return its run dir."""
    run_dir = out / ep.name
    paths = RunPaths(run_dir)
    want = "synthetic" if vision == "synthetic" else "poses.csv"
    if (run_dir / "metrics.json").is_file():
        doc = json.loads((run_dir / "metrics.json").read_text())
        if doc.get("vision", {}).get("source") == want:
            return run_dir  # done earlier: resume past it
    if not paths.config.is_file():
        simulate(_with_seed(cfg, ep.seed), ep.trajectory, run_dir, progress=progress, force=True)
    if vision == "render":
        if not frames_complete(paths):
            render(run_dir, quality)
        evaluate(run_dir, vision="auto", progress=progress)
    else:
        evaluate(run_dir, vision="synthetic", progress=progress)
    return run_dir


def _with_seed(cfg: Config, seed: int) -> Config:
    import dataclasses

    return dataclasses.replace(cfg, seed=seed)


def pooled_errors(run_dir: Path, method: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Per-sample paper errors (position [m], quaternion []) of one method in one run."""
    f = run_dir / "estimates" / f"{method}.tum"
    if not f.is_file():
        return None
    gt = read_groundtruth(RunPaths(run_dir))
    t, p, q = read_tum(f)
    m = M.match_timestamps(gt.timestamps_ns, t, str(f))
    return (
        M.paper_position_error(gt.p_W[m.ref_index], p[m.est_index]),
        M.paper_quaternion_error(gt.q_WB[m.ref_index], q[m.est_index]),
    )


def aggregate(run_dirs: dict[str, list[Path]]) -> dict[str, Any]:
    """Pool the episodes of each trajectory kind into the paper's tables."""
    tables: dict[str, Any] = {}
    for kind, dirs in run_dirs.items():
        rows: dict[str, Any] = {}
        for method in METHODS:
            per = [e for e in (pooled_errors(d, method) for d in dirs) if e is not None]
            if not per:
                continue
            pe = np.concatenate([e[0] for e in per])
            qe = np.concatenate([e[1] for e in per])
            ep_means_p = [10 * float(np.mean(e[0])) for e in per]
            ep_means_q = [1e3 * float(np.mean(e[1])) for e in per]
            rows[method] = {
                "n_samples": int(len(pe)),
                "n_episodes": len(per),
                "position_paper": M.summarize(pe, 10.0, "1e-1 m").__dict__,
                "quaternion_paper": M.summarize(qe, 1e3, "1e-3").__dict__,
                "episode_means_std": {
                    "position": float(np.std(ep_means_p)),
                    "quaternion": float(np.std(ep_means_q)),
                },
            }
        timing: dict[str, list[float]] = {}
        for d in dirs:
            doc = json.loads((d / "metrics.json").read_text())
            for k, v in doc["timing_ms_per_iteration"].items():
                if v is not None:
                    timing.setdefault(k, []).append(float(v))
        tables[kind] = {
            "methods": rows,
            "timing_ms_per_iteration": {k: float(np.mean(v)) for k, v in timing.items()},
            "episodes": [d.name for d in dirs],
        }
    return tables


def checks(tables: dict[str, Any]) -> list[tuple[str, bool]]:
    """The issue's claims, evaluated on the hover table."""
    out: list[tuple[str, bool]] = []
    hv = tables.get("hover", {}).get("methods", {})
    if "ekf" in hv:
        p = hv["ekf"]["position_paper"]["mean"]
        q = hv["ekf"]["quaternion_paper"]["mean"]
        out.append((f"hover ekf position error {p / 10 * 1e3:.2f} mm <= 5 mm", p <= 0.05))
        out.append((f"hover ekf quaternion error {q / 1e3:.2e} <= 1e-3", q <= 1.0))
        ph, qh = (
            PAPER_TABLES["hover"]["hybrid"]["position"][0],
            PAPER_TABLES["hover"]["hybrid"]["quaternion"][0],
        )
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


def render_paper_report(tables: dict[str, Any], quality: str, vision: PaperVision) -> str:
    """``report.md`` of the reproduction: our Tables III-V beside the paper's."""
    src = (
        f"rendered frames (preset `{quality}`), detected and PnP-solved"
        if vision == "render"
        else "SYNTHETIC vision poses (ground truth + noise; no rendering, no detection)"
    )
    lines = ["# Reproduction of the paper's Tables III-V", "", f"Vision: {src}.", ""]
    for kind, roman in (("hover", "III"), ("random", "IV")):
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
            ref = PAPER_TABLES[kind].get(method)
            paper = (
                f"{ref['position'][0]} ± {ref['position'][1]} | "
                f"{ref['quaternion'][0]} ± {ref['quaternion'][1]}"
                if ref
                else "— | —"
            )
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
        "| flight | image detection | MEMS | hybrid | ekf | gps_ekf | paper (i5-4460): detection, "
        "MEMS, hybrid |",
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
        d, m_, h = PAPER_TIMING_MS[kind]
        lines.append(
            f"| {kind} | {f(tm.get('image_detection_ms'))} | {f(tm.get('mems_ms'))} | "
            f"{f(hy)}{note} | {f(ek)}{note} | {f(tm.get('gps_ekf_ms'))} | {d}, {m_}, {h} |"
        )
    lines += ["", "## Claims", ""]
    for text, ok in checks(tables):
        lines.append(f"- [{'x' if ok else ' '}] {text}")
    return "\n".join(lines) + "\n"


def reproduce(
    out: Path, cfg: Config, quality: str, vision: PaperVision, progress: bool = True
) -> dict[str, Any]:
    """Run (or resume) every episode and write ``out/metrics.json`` and ``out/report.md``."""
    cfg.preset(quality)  # ConfigError early for an unknown preset
    done: dict[str, list[Path]] = {}
    eps = episodes(cfg)
    for ep in tqdm(eps, desc="paper episodes", unit="episode", disable=not progress):
        d = run_episode(ep, out, cfg, quality, vision, progress=False)
        done.setdefault(ep.trajectory, []).append(d)
    tables = aggregate(done)
    doc = {
        "quality": quality,
        "vision": vision,
        "tables": tables,
        "checks": [{"claim": c, "ok": ok} for c, ok in checks(tables)],
    }
    write_text_atomic(out / "metrics.json", json.dumps(doc, indent=1) + "\n")
    write_text_atomic(out / "report.md", render_paper_report(tables, quality, vision))
    return doc


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("runs/paper"), help="output directory")
    p.add_argument("--quality", help="render preset (default: the config's render.quality)")
    p.add_argument("--vision", choices=["render", "synthetic"], default="render")
    p.add_argument("--config", type=Path, help="YAML overlaying configs/default.yaml")


def run_cli(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    quality = args.quality or cfg.render.quality
    if args.vision == "render" and not (REPO_ROOT / "blender" / "render.py").is_file():
        raise InputError(
            "the renderer (blender/render.py) is not available; use --vision synthetic"
        )
    doc = reproduce(args.out, cfg, quality, args.vision)
    print((args.out / "report.md").read_text())
    failed = [c["claim"] for c in doc["checks"] if not c["ok"]]
    if failed:
        log.warning("claims not met: %s", "; ".join(failed))
    return 0
