"""The ``paper`` stage: reproduce the paper's Tables III-V over several episodes, resumably.

``python -m pipeline paper --out DIR [--preset NAME] [--vision frames|synthetic|none]
[--config F]``

Episodes: ``estimators.evaluation.paper_hover_episodes`` hover flights (30 s, Table III) and
``paper_random_episodes`` random-start flights (Table IV), seeds 0, 1, …; with the defaults
4 × 3001 and 7 × 1501 samples, about the paper's 10,000 per table. Each episode is a run
directory ``DIR/<traj>-seed<N>``: simulated if missing, rendered at ``--preset`` (``--vision
frames``, or ``auto``, which means the same here; the renderer resumes frame by frame), then
evaluated. An episode whose ``metrics.json`` exists is not redone, so an interrupted
reproduction resumes where it stopped. ``--vision synthetic`` skips rendering and uses synthetic
vision poses (ground truth + noise): a quick version whose numbers the report labels as such;
``--vision none`` scores the MEMS/GPS methods only.

The tables pool the per-sample errors of all episodes of a kind (mean ± variance of the pooled
samples, as the paper's 10,000-sample figures) and give the spread of the per-episode means.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pipeline import metrics as M
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.runner import METHODS
from pipeline.files.atomic import write_text_atomic
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, frames_complete, read_groundtruth
from pipeline.files.tum import read_tum
from pipeline.report.document import to_json_text
from pipeline.report.markdown import checks, render_paper_report
from pipeline.stages.common import launch_renderer
from pipeline.stages.evaluate import VISION_SOURCES, VisionSource, evaluate
from pipeline.stages.simulate import simulate

log = logging.getLogger(__name__)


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


#: what each vision source leaves in an episode's metrics.json (``vision.source``)
_DONE_SOURCE = {"frames": "poses.csv", "synthetic": "synthetic", "none": "none"}


def _done(run_dir: Path, vision: VisionSource) -> bool:
    """Whether the episode was evaluated with this vision source already (resume past it)."""
    f = run_dir / "metrics.json"
    if not f.is_file():
        return False
    try:
        doc = json.loads(f.read_text())
    except (OSError, ValueError):
        return False  # a damaged metrics.json is redone
    return isinstance(doc, dict) and doc.get("vision", {}).get("source") == _DONE_SOURCE[vision]


def run_episode(
    ep: Episode, out: Path, cfg: Config, preset: str, vision: VisionSource, progress: bool
) -> Path:
    """Simulate, render and evaluate one episode unless already done; return its run dir."""
    vision = "frames" if vision == "auto" else vision
    run_dir = out / ep.name
    paths = RunPaths(run_dir)
    if _done(run_dir, vision):
        return run_dir
    if not paths.config.is_file():
        simulate(dataclasses.replace(cfg, seed=ep.seed), ep.trajectory, run_dir,
                 progress=progress, force=True)  # fmt: skip
    if vision == "frames":
        if not frames_complete(paths):
            launch_renderer(run_dir, preset, progress=progress)
        evaluate(run_dir, vision="auto", progress=progress)
    else:
        evaluate(run_dir, vision=vision, progress=progress)
    return run_dir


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


def reproduce(
    out: Path, cfg: Config, preset: str, vision: VisionSource, progress: bool = True
) -> dict[str, Any]:
    """Run (or resume) every episode and write ``out/metrics.json`` and ``out/report.md``."""
    cfg.preset(preset)  # ConfigError early for an unknown preset
    done: dict[str, list[Path]] = {}
    eps = episodes(cfg)
    for ep in tqdm(eps, desc="paper episodes", unit="episode", disable=not progress):
        d = run_episode(ep, out, cfg, preset, vision, progress=False)
        done.setdefault(ep.trajectory, []).append(d)
    tables = aggregate(done)
    vision = "frames" if vision == "auto" else vision
    doc = {
        "preset": preset,
        "vision": vision,
        "conditions": cfg.conditions(),
        "tables": tables,
        "checks": [{"claim": c, "ok": ok} for c, ok in checks(tables)],
    }
    write_text_atomic(out / "metrics.json", to_json_text(doc))
    write_text_atomic(
        out / "report.md", render_paper_report(tables, preset, vision, cfg.conditions())
    )
    return doc


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("runs/paper"), help="output directory")
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (default: the config's render.preset)")  # fmt: skip
    p.add_argument(
        "--vision", choices=VISION_SOURCES, default="frames",
        help="vision source: frames (render + detect; auto means the same), synthetic, none",
    )  # fmt: skip
    p.add_argument(
        "--config", type=Path,
        help="YAML overlaying configs/default.yaml (make paper: configs/paper.yaml)",
    )  # fmt: skip


def run_cli(args: argparse.Namespace) -> int:
    cfg = resolve_config(config_file=args.config).cfg
    preset = args.preset or cfg.render.preset
    cfg.preset(preset)  # ConfigError early for an unknown preset
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"{args.out}: exists and is not a directory")
    doc = reproduce(args.out, cfg, preset, args.vision)
    print((args.out / "report.md").read_text())
    failed = [c["claim"] for c in doc["checks"] if not c["ok"]]
    if failed:
        log.warning("claims not met: %s", "; ".join(failed))
    return 0
