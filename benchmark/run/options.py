"""The choices of `bench run` that its parser needs before anything heavy loads (one place for
RunConfig's checks and the CLI's flags)."""

from __future__ import annotations

from typing import Literal

BACKENDS: tuple[str, ...] = ("local", "ray")
# `bench run --videos`: which trials get a video in their artifact folder.
VideoChoice = Literal["all", "failures"]
VIDEO_CHOICES: tuple[str, ...] = ("all", "failures")


def default_workers(backend: str) -> int:
    """One local worker process; on Ray 0, i.e. one actor per CPU of the cluster."""
    return 1 if backend == "local" else 0


# `bench run --trial-timeout`: seconds a trial may take, from the end of its worker's previous one
# (so a pose's first trial includes settling and rendering it, a job's first the World's
# compilation). A default-table trial takes 1-3 s on 2 cores, a job's first ~10 s: the default
# only catches a trial that will never return.
DEFAULT_TRIAL_TIMEOUT_S = 300.0
