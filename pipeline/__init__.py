"""quadvision's pipeline package (the layers: docs/architecture.md).

NumPy's OpenBLAS runs single-threaded here unless the caller chose otherwise: every matrix of
the pipeline is small (the ekf's 31 x 31, 3 x 3 rotations), where OpenBLAS's worker threads only
spin, and the stages run beside each other (test workers, dataset workers, a renderer): on the
2-core machine, the tests of ``make check`` took 97 s with its default threads and 64 s with
one (2026-12-22). It takes effect when this package is imported before NumPy (``python -m
pipeline``, the tests, the stages' subprocesses, which inherit it).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
