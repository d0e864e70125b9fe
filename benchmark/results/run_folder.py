"""The layout of a run folder: its file names and where a trial's artifacts go.

run.json     versions, seed, command line, method file hashes, configs, wall time
trials.csv   one row per trial (benchmark.results.trials)
summary.*    timing.md, report.html: the reports (benchmark.report)
trials/<object_id>/<pose>/   a trial's artifacts for `bench show` (depth, clouds, grasps)
"""

from __future__ import annotations

import errno
from pathlib import Path

from assets.errors import UserError

RUN_JSON = "run.json"
TRIALS_CSV = "trials.csv"
# Held while a process writes a folder: a `bench run` folder, a `bench completion train` run.
RUN_LOCK = "run.lock"
TRAIN_LOCK = "train.lock"


class RunError(UserError, ValueError):
    """A run that cannot start as asked (bad arguments, an incompatible run folder)."""


def safe_name(method: str) -> str:
    """A method name as a file name."""
    return "".join(c if c.isalnum() or c in "+-_." else "_" for c in method)


ARTIFACTS_DIR = "trials"  # the per-trial artifacts, one folder per object and pose


def artifact_dir(run_dir: Path, object_id: str, pose_index: int) -> Path:
    return run_dir / ARTIFACTS_DIR / object_id / str(pose_index)


def io_error(exc: OSError, folder: Path) -> RunError:
    """A failed read or write of the run folder `folder` as one line naming the path (the
    folder's where the error has none) and what to do."""
    where = exc.filename or folder
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        fix = "free space there, then rerun the same command: finished trials are kept"
    elif exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
        fix = "give a folder you can write to as --out (or fix its permissions)"
    else:
        fix = "fix it, then rerun the same command: finished trials are kept"
    return RunError(f"{where}: {exc.strerror or exc}: {fix}")
