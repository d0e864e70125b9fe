"""Docs that cannot go stale: every relative link and image of the Markdown files resolves, every
`bench` command in README.md and docs/ parses with the real argument parser (parsed, not run),
docs/cli.md is what its generator prints, the success criterion the docs quote is the code's, the
result rows of README.md and docs/results.md are the committed pooled tables', their leaderboard
blocks the committed leaderboard.csv's, and no committed file holds a path of the machine that
made it."""

from __future__ import annotations

import re
import shlex
import subprocess
import tempfile
from contextlib import redirect_stderr
from io import StringIO
from pathlib import Path

import numpy as np
import pytest

from benchmark.cli.docs import cli_markdown
from benchmark.cli.main import build_parser

REPO = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)
SHELL_SEPARATORS = {"&&", "||", ";", "|"}


def _files(*patterns: str) -> list[Path]:
    """The repository's files (tracked, and new ones git does not ignore) matching patterns."""
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "--", *patterns],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return sorted({REPO / line for line in out.splitlines() if (REPO / line).is_file()})


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lowercase, punctuation dropped, spaces to dashes."""
    text = re.sub(r"[^\w\- ]", "", heading.replace("`", "").strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    return {_anchor(h) for h in HEADING.findall(FENCE.sub("", path.read_text()))}


def _links(text: str) -> list[str]:
    return LINK.findall(INLINE_CODE.sub("", FENCE.sub("", text)))


MARKDOWN = _files("*.md")


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_and_images_resolve(path: Path) -> None:
    broken = []
    for target in _links(path.read_text()):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
            broken.append(f"{target} (no heading with that anchor)")
    assert not broken, f"{path.relative_to(REPO)}: broken links {broken}"


def _shell_lines(text: str) -> list[tuple[int, str]]:
    """(line number, logical line) of every line that starts with `bench `, and of every line of
    a shell code block (```bash, ```sh or plain ```), backslash continuations joined."""
    lines = text.splitlines()
    out, i, fence = [], 0, None
    while i < len(lines):
        start, line = i + 1, lines[i]
        marker = re.match(r"^\s*(```|~~~)\s*(\w*)", line)
        if marker:
            fence = None if fence else (marker.group(2) or "sh")
            i += 1
            continue
        while line.rstrip().endswith("\\") and i + 1 < len(lines):
            i += 1
            line = line.rstrip()[:-1] + " " + lines[i].strip()
        in_shell = fence in ("bash", "sh", "console") and "bench" in line
        if line.lstrip().startswith("bench ") or in_shell:
            out.append((start, line.strip()))
        i += 1
    return out


def _bench_commands(line: str) -> list[list[str]]:
    """The argument lists after each `bench` of a shell line (comments and `...` dropped)."""
    tokens = shlex.split(line, comments=True)
    commands, current = [], []
    for token in [*tokens, ";"]:
        if token in SHELL_SEPARATORS:
            while current and re.fullmatch(r"\w+=\S*", current[0]):  # VAR=value prefixes
                current.pop(0)
            if current[:1] == ["bench"]:
                commands.append([t for t in current[1:] if t != "..."])
            current = []
        else:
            current.append(token)
    return commands


COMMAND_DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


@pytest.mark.parametrize("path", COMMAND_DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_bench_command_in_the_docs_parses(path: Path) -> None:
    parser = build_parser()
    failed = []
    for number, line in _shell_lines(path.read_text()):
        for argv in _bench_commands(line):
            err = StringIO()
            try:
                with redirect_stderr(err):
                    parser.parse_args(argv)
            except SystemExit as exc:
                if exc.code:
                    message = err.getvalue().strip().splitlines()[-1:]
                    failed.append(f"line {number}: bench {shlex.join(argv)}: {message}")
    assert not failed, f"{path.relative_to(REPO)}:\n" + "\n".join(failed)


def test_readme_has_bench_commands() -> None:
    # The parser test above would pass on a README without commands.
    lines = _shell_lines((REPO / "README.md").read_text())
    assert sum(len(_bench_commands(line)) for _, line in lines) >= 5


def test_the_readme_completer_runs() -> None:
    readme = (REPO / "README.md").read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "class" in b)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    method = namespace["make_method"]()
    points = np.random.default_rng(0).uniform([0.5, -0.05, 0.0], [0.6, 0.05, 0.1], (500, 3))
    result = method.completer_factory(None)(points)
    assert result.merged_world.shape == (1000, 3)
    np.testing.assert_allclose(result.predicted_world.mean(axis=0), points.mean(axis=0))
    np.testing.assert_array_equal(result.observed_world, points)


def test_cli_reference_is_the_generators_output() -> None:
    committed = (REPO / "docs" / "cli.md").read_text()
    assert committed == cli_markdown(), (
        "docs/cli.md is stale: python -m benchmark.cli.docs > docs/cli.md"
    )


def _prose(text: str) -> str:
    """Markdown as one line of words: blockquote markers and line breaks gone."""
    return " ".join(re.sub(r"^\s*>\s?", "", text, flags=re.M).split())


def test_the_success_criterion_in_the_docs_is_the_codes() -> None:
    from benchmark.execution.executor import SUCCESS_CRITERION, ExecutionConfig
    from benchmark.execution.ik import IkConfig

    assert _prose(SUCCESS_CRITERION) in _prose((REPO / "docs/benchmark-design.md").read_text())
    cfg, ik = ExecutionConfig(), IkConfig()
    # The quoted text states the thresholds the verdict uses.
    for stated in (
        f"lifting the grasp {100 * ik.lift_height_m:g} cm",
        f"holding still for {cfg.hold_s:g} s",
        f"at least {100 * cfg.success_height_m:g} cm above",
        f"more than {100 * cfg.push_tolerance_m:g} cm before",
        f"within {cfg.pinch_angle_deg:g} deg",
        f"faster than {cfg.max_dof_speed:g} m/s",
        f"no robot geom for {cfg.release_s:g} s",
    ):
        assert stated in SUCCESS_CRITERION, stated


SIM_ROW = re.compile(r"^\| sim: `?([^`|]+?)`?(?: \([^)|]*\))? \|(.*)\|\s*$", re.M)
YCB_ROW = re.compile(r"^\| YCB, ([^|]+?) \| \d+ \|(.*)\|\s*$", re.M)


def _percents(cells: str) -> list[int]:
    return [int(c.strip().strip("*").split("%")[0]) for c in cells.split("|")]


@pytest.mark.parametrize(
    ("page", "pooled"),
    [
        ("README.md", "results/sweep/headline_pooled"),  # the ten at 10 seeds
        ("docs/results.md", "results/benchmark_pooled"),  # the 13-method table, seeds 0 + 1
    ],
)
def test_the_table_iv_rows_are_the_pooled_tables(page: str, pooled: str) -> None:
    import pandas as pd

    summary = pd.read_csv(REPO / pooled / "summary.csv")
    rows = SIM_ROW.findall((REPO / page).read_text())
    assert len(rows) >= 3
    for method, cells in rows:
        mine = summary[summary["method"] == method]
        committed = [round(100 * r) for r in mine["rate"]]  # Avg, then the objects in order
        assert _percents(cells) == committed, f"{page}: the row of {method} is stale"


def test_the_readme_all_ycb_rows_are_the_pooled_groups() -> None:
    import pandas as pd

    groups = pd.read_csv(REPO / "results/all_ycb_pooled/groups.csv")
    text = (REPO / "README.md").read_text()
    header = re.search(r"^\| objects \| trials per method \|(.*)\|\s*$", text, re.M)
    assert header is not None
    methods = [c.strip().strip("`") for c in header.group(1).split("|")]
    rows = YCB_ROW.findall(text)
    assert len(rows) >= 2
    for group, cells in rows:
        mine = groups[groups["group"] == group].set_index("method")
        committed = [round(100 * mine.loc[m, "rate"]) for m in methods]
        assert _percents(cells) == committed, f"README.md: the all-YCB row of {group} is stale"


@pytest.mark.parametrize(
    ("page", "block", "render"),
    [
        ("docs/results.md", "bench leaderboard table", "tables"),
        ("README.md", "bench leaderboard table: summary", "summary"),
    ],
)
def test_the_leaderboard_blocks_are_the_committed_table(page: str, block: str, render: str) -> None:
    from benchmark.report.doc_blocks import read_block
    from benchmark.report.leaderboard import (
        leaderboard_summary,
        leaderboard_tables,
        read_leaderboard,
    )

    results = REPO / "results/leaderboard"
    text = read_block((REPO / page).read_text(), block, page)
    if text is None and not list(results.glob("ycb-seed*/trials.csv")):
        pytest.skip(f"{page} shows the leaderboard once its all-YCB runs are committed")
    assert text is not None, f"{page} has no {block!r} block"
    table = read_leaderboard(results / "leaderboard.csv")
    fresh = leaderboard_summary(table) if render == "summary" else leaderboard_tables(table, "###")
    assert text == fresh + "\n", f"{page}: the leaderboard is stale (bench leaderboard table)"


def test_no_committed_file_names_a_folder_of_this_machine() -> None:
    # The checkout, the folder it sits in (runs and data beside it) and the home folder; not the
    # system's temporary folder, which examples and docs name on purpose (a clone may sit in it).
    machine = [str(REPO), str(Path.home()) + "/"]
    if REPO.parent not in (Path("/"), Path(tempfile.gettempdir())):
        machine.append(str(REPO.parent) + "/")
    offenders = []
    for path in _files():
        if path.stat().st_size > 20_000_000:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue  # images, checkpoints
        offenders += [f"{path.relative_to(REPO)}: {m}" for m in machine if m in text]
    assert not offenders, offenders
