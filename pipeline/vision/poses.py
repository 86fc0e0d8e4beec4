"""Vision poses: the detect stage's per-frame outcome (the type; the file is
:mod:`pipeline.files.visionfiles`).

- ``found``: a pose was accepted.
- ``reason``: ``ok`` or why not: ``no_board`` (searched, no board), ``out_of_view`` (a recent
  detection predicts the board outside the frame, not searched; or the board found runs past
  the frame's edge), ``low_contrast`` (a flat
  image), ``budget`` (time budget spent), ``reproj`` (pose rejected: reprojection RMS above
  ``vision.reproj_max_px``), ``missing_frame`` (no image file), ``corrupt_frame`` (unreadable
  image or wrong resolution).
- ``detect_ms``, ``pnp_ms``: wall time of detection and of PnP [ms] (NaN when not run).
- ``n_corners``: corners found (all inner corners of the configured board, or 0);
  ``reproj_rms_px``: PnP reprojection RMS [px].
- pose: the BODY pose in the world, ``p_WB`` [m] and ``q_WB`` (wxyz, w ≥ 0); NaN unless found.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.geometry import FloatArray

#: every value of the ``reason`` column
REASONS = (
    "ok", "no_board", "out_of_view", "low_contrast", "budget", "reproj", "missing_frame",
    "corrupt_frame",
)  # fmt: skip


@dataclass(frozen=True)
class VisionPoses:
    """Per-frame output of the detect stage (one entry per ``cam0`` frame)."""

    timestamps_ns: np.ndarray  # (F,) int64, strictly increasing
    found: np.ndarray  # (F,) bool
    reason: tuple[str, ...]  # (F,) "ok" or why the board was not found
    detect_ms: FloatArray  # (F,) detection time [ms] (NaN if not run)
    pnp_ms: FloatArray  # (F,) PnP time [ms] (NaN if not run)
    n_corners: np.ndarray  # (F,) int, corners found
    reproj_rms_px: FloatArray  # (F,) PnP reprojection RMS [px] (NaN if no pose)
    p_WB: FloatArray  # (F, 3) body position in W [m], NaN if not found
    q_WB: FloatArray  # (F, 4) body attitude wxyz, NaN if not found

    @property
    def n_found(self) -> int:
        return int(np.count_nonzero(self.found))

    @property
    def t_s(self) -> FloatArray:
        return self.timestamps_ns * 1e-9
