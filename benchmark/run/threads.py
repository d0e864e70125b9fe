"""Thread caps for the scripts that time or train with numpy / torch."""

from __future__ import annotations

import os


def limit_threads(n: int) -> None:
    """Cap the OpenMP / OpenBLAS / MKL pools at n threads.

    Call it before numpy or torch are imported: their pools read the variables once, at load.
    (This module imports neither.)
    """
    os.environ.update(thread_variables(n))


def thread_variables(n: int) -> dict[str, str]:
    """The environment variables that cap those pools at n threads (for a child process too)."""
    return {var: str(n) for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
