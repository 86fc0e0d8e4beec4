"""Run every benchmark module (``bench/bench_*.py``) or the ones named on the command line.

Each module has ``main(out_dir: Path) -> str``: it measures, writes ``out_dir/<area>.json`` and
returns a Markdown section. The sections are joined into ``out_dir/report.md``. Figures are
reported as ratios against a baseline measured in the same run.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import bench
from pipeline.files.atomic import write_text_atomic, write_yaml_atomic
from pipeline.files.provenance import provenance


def main(argv: list[str]) -> int:
    out = Path("runs/bench")
    names = sorted(
        m.name for m in pkgutil.iter_modules(bench.__path__) if m.name.startswith("bench_")
    )
    wanted = [a if a.startswith("bench_") else f"bench_{a}" for a in argv] or names
    unknown = [w for w in wanted if w not in names]
    if unknown:
        print(f"error: unknown benchmark {unknown[0]} (have: {', '.join(names)})", file=sys.stderr)
        return 2
    sections = []
    for name in wanted:
        print(f"== {name}", flush=True)
        sections.append(importlib.import_module(f"bench.{name}").main(out))
        print(sections[-1], flush=True)
    write_yaml_atomic(out / "provenance.yaml", provenance())
    write_text_atomic(out / "report.md", "# Benchmarks\n\n" + "\n\n".join(sections) + "\n")
    print(f"wrote {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
