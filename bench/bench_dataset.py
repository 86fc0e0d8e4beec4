"""Datasets: frames per hour with 1 and 2 Ray render workers, and a worker's memory over 200 frames.

Scaling: the same dataset (2 hover flights of ``fast`` frames, ``FLIGHT_S`` each) rendered from
scratch three times in this run, each on a fresh local Ray instance: 1 worker × 1 Cycles
thread, 2 workers × 1 thread, and 1 worker × 2 threads (what `make render` does on this
machine). Frames per hour count the render phase only (``logs/render.csv`` wall span is not
used: the stage reports its own rate). Memory: one worker renders 200 tiny frames without being
recycled (``recycle_frames`` above 200); the render server's RSS per frame comes from
``logs/render.csv``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from pipeline.config import REPO_ROOT

FLIGHT_S = 1.1  # 12 frames a flight at 10 Hz
SCALING = [("1 worker × 1 thread", 1, 1), ("2 workers × 1 thread", 2, 1),
           ("1 worker × 2 threads", 1, 2)]  # fmt: skip
MEMORY_FRAMES = 200


def _spec(threads: int, preset: str, recycle: int, base: dict[str, Any]) -> dict[str, Any]:
    return {"dataset": {"preset": preset, "seed": 0, "trajectories": ["hover"],
                        "shard_frames": 4, "recycle_frames": recycle,
                        "threads_per_worker": threads, "rosbag": False},
            "base": base, "vary": []}  # fmt: skip


def _run(work: Path, name: str, spec: dict[str, Any], flights: int, duration: float,
         workers: int) -> tuple[float, float, Path]:  # fmt: skip
    """(frames per hour reported by the stage, wall seconds, dataset dir)."""
    where = work / name
    shutil.rmtree(where, ignore_errors=True)
    where.mkdir(parents=True)
    (where / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    cmd = [sys.executable, "-m", "pipeline", "dataset", "--config", str(where / "dataset.yaml"),
           "--out", str(where / "out"), "--flights", str(flights), "--duration", str(duration),
           "--workers", str(workers), "--no-progress"]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    fph = float(proc.stdout.split(" frames/h")[0].rsplit(", ", 1)[1])
    return fph, wall, where / "out"


def main(out_dir: Path) -> str:
    out_dir = Path(out_dir)
    work = out_dir / "dataset-runs"
    result: dict[str, Any] = {"load_average_1min_before": os.getloadavg()[0], "scaling": []}
    for name, workers, threads in SCALING:
        fph, wall, _ = _run(work, f"scale-{workers}w{threads}t", _spec(threads, "fast", 200, {}),
                            2, FLIGHT_S, workers)  # fmt: skip
        result["scaling"].append({"setup": name, "workers": workers, "threads": threads,
                                  "frames_per_hour": fph, "wall_s": wall})  # fmt: skip
    tiny = {"render": {"presets": {"test": {"width_px": 64, "height_px": 36, "samples": 1}}},
            "imaging": {"enabled": False}}  # fmt: skip
    _, wall, ds = _run(work, "memory", _spec(1, "test", 1000, tiny), 1,
                       (MEMORY_FRAMES - 1) / 10.0, 1)  # fmt: skip
    rows = [ln.split(",") for ln in (ds / "logs" / "render.csv").read_text().splitlines()[1:]]
    rss = [float(r[6]) for r in sorted(rows, key=lambda r: int(r[1]))]
    result["memory"] = {"frames": len(rss), "rss_after_10_MiB": rss[9], "rss_last_MiB": rss[-1],
                        "rss_max_MiB": max(rss), "growth_pct": 100 * (rss[-1] / rss[9] - 1),
                        "rss_MiB": rss, "wall_s": wall}  # fmt: skip
    result["load_average_1min_after"] = os.getloadavg()[0]
    (out_dir / "dataset.json").write_text(json.dumps(result, indent=2))
    _plot(result, out_dir / "dataset-scaling.png")
    base = result["scaling"][0]["frames_per_hour"]
    lines = ["## Datasets (Ray render workers)", "",
             "| setup | frames/h (fast, 640 × 360) | ratio to 1 worker × 1 thread |",
             "|---|---|---|"]  # fmt: skip
    for s in result["scaling"]:
        lines.append(f"| {s['setup']} | {s['frames_per_hour']:.0f} | "
                     f"{s['frames_per_hour'] / base:.2f} |")  # fmt: skip
    m = result["memory"]
    load = (result["load_average_1min_before"], result["load_average_1min_after"])
    lines += [
        "",
        f"Render server RSS over {m['frames']} frames: {m['rss_after_10_MiB']:.0f} MiB after 10, "
        f"{m['rss_last_MiB']:.0f} MiB at the end ({m['growth_pct']:+.1f} %), max "
        f"{m['rss_max_MiB']:.0f} MiB. Load before/after: {load[0]:.2f}/{load[1]:.2f}.",
    ]
    return "\n".join(lines)


def _plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    names = [s["setup"] for s in result["scaling"]]
    a.bar(range(len(names)), [s["frames_per_hour"] for s in result["scaling"]], color="#4c72b0")
    a.set_xticks(range(len(names)), [n.replace(" × ", "\n× ") for n in names])
    a.set_ylabel("frames per hour (fast preset)")
    a.set_title("Render workers on a 2-core machine")
    rss = result["memory"]["rss_MiB"]
    b.plot(range(1, len(rss) + 1), rss)
    b.set_ylim(0, max(rss) * 1.15)
    b.set_xlabel("frame")
    b.set_ylabel("render server RSS [MiB]")
    b.set_title(f"One worker, {len(rss)} frames, no recycling")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
