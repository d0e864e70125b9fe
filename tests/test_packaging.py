"""A wheel (`pip install .`, not editable) carries every file the code loads at run time."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

from benchmark.methods.registry import COMPLETION_CHECKPOINT, PACKAGES_ROOT, classifier_weights

REPO = Path(__file__).resolve().parents[1]


def test_wheel_ships_the_weights_checkpoint_and_mass_table(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
        + ["-w", str(tmp_path), str(REPO)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("sim3dsgrasp-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    runtime = [COMPLETION_CHECKPOINT, classifier_weights(), REPO / "assets" / "ycb" / "masses.csv"]
    for path in runtime:
        assert path is not None and path.is_file()
        assert path.relative_to(PACKAGES_ROOT).as_posix() in names, path
