"""The paper's published numbers, as data (Tables III-V), for the reports to set ours beside.

Tables III (hover) and IV (random start): mean and variance of the paper metric over about
10,000 samples, position in 10⁻¹ m and quaternion in 10⁻³ (see :mod:`pipeline.metrics`).
Table V: milliseconds per iteration on the paper's i5-4460.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperScore:
    """One method's row of Table III or IV: (mean, variance) of each paper metric."""

    position: tuple[float, float]  # 10⁻¹ m
    quaternion: tuple[float, float]  # 10⁻³


@dataclass(frozen=True)
class PaperTiming:
    """One flight's row of Table V [ms per iteration]."""

    detection_ms: float
    mems_ms: float
    hybrid_ms: float


#: Tables III ("hover") and IV ("random"): method -> score
PAPER_TABLES: dict[str, dict[str, PaperScore]] = {
    "hover": {
        "hybrid": PaperScore((0.431, 0.008), (4.791, 0.038)),
        "conventional": PaperScore((4.698, 0.376), (6.675, 0.072)),
    },
    "random": {
        "hybrid": PaperScore((0.462, 0.029), (3.300, 0.002)),
        "conventional": PaperScore((2.908, 0.124), (5.001, 0.003)),
    },
}
#: Table number of each trajectory kind
TABLE_OF = {"hover": "III", "random": "IV"}
#: Table V, on an i5-4460
PAPER_TIMING: dict[str, PaperTiming] = {
    "hover": PaperTiming(22.9, 1.16, 3.45),
    "random": PaperTiming(69.6, 1.16, 8.12),
}
PAPER_MACHINE = "i5-4460"


def paper_cells(kind: str, method: str) -> str:
    """``position ± var | quaternion ± var`` of the paper for a table row, or ``— | —``."""
    ref = PAPER_TABLES.get(kind, {}).get(method)
    if ref is None:
        return "— | —"
    return f"{ref.position[0]} ± {ref.position[1]} | {ref.quaternion[0]} ± {ref.quaternion[1]}"
