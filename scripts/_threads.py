"""Thread limits for the scripts that time or train with numpy / torch."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def limit_threads(n: int) -> None:
    """Cap the OpenMP / OpenBLAS / MKL pools at n threads and put the repo root on sys.path.

    Call it before numpy or torch are imported: their pools read the variables once, at load.
    """
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
