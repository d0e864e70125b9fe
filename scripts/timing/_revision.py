"""The repository's code at a git revision, for the old-vs-new scripts (table_ab.py runs a whole
`bench run` from it, detection_speed.py imports the old grasping/ next to the new one).

Both come from `git archive` of the revision into a temporary folder that is removed on exit, so
nothing is left in the repository (no worktree to prune) and uncommitted changes never leak in.
"""

from __future__ import annotations

import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


@contextmanager
def tree_at(rev: str, *paths: str) -> Iterator[Path]:
    """A folder holding `paths` (default: every tracked file) as committed at `rev`."""
    with tempfile.TemporaryDirectory(prefix=f"rev-{rev}-") as folder:
        archive = subprocess.Popen(
            ["git", "archive", "--format=tar", rev, "--", *paths], cwd=REPO, stdout=subprocess.PIPE
        )
        subprocess.run(["tar", "-x", "-C", folder], stdin=archive.stdout, check=True)
        archive.stdout.close()
        if archive.wait() != 0:
            raise SystemExit(f"git archive {rev} {' '.join(paths)} failed")
        yield Path(folder)


@contextmanager
def package_at(rev: str, package: str, alias: str) -> Iterator[Path]:
    """A folder to put on sys.path from which `import <alias>` is `package` at `rev`: the
    package's own absolute imports are renamed, so the old and the new one load side by side."""
    with tree_at(rev, f"{package}/") as root:
        (root / package).rename(root / alias)
        for path in (root / alias).rglob("*.py"):
            code = path.read_bytes()
            for keyword in (b"from ", b"import "):
                code = code.replace(
                    keyword + package.encode() + b".", keyword + alias.encode() + b"."
                )
            path.write_bytes(code)
        yield root
