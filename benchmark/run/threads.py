"""Thread caps for the scripts that time or train with numpy / torch."""

from __future__ import annotations

import os


def limit_threads(n: int) -> None:
    """Cap the OpenMP / OpenBLAS / MKL pools at n threads.

    Call it before numpy or torch are imported: their pools read the variables once, at load.
    (This module imports neither.)
    """
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
