"""The leaderboard as a queue (benchmark/run/leaderboard.py): the plan's steps in order with what
each waits for, and the runner that runs them side by side, skips what is done and stops what
waits for a failure."""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from benchmark.cli.main import build_parser
from benchmark.run.leaderboard import Step, leaderboard_steps, print_steps, progress, run_steps
from completion.leaderboard import LEADERBOARD_DIR, load_plan

OBJECTS = ["obj_a", "obj_b", "obj_c"]


def _plan_steps() -> list[Step]:
    return leaderboard_steps(load_plan(), OBJECTS, Path("D"), Path("R"))


def test_every_step_is_a_bench_command_after_the_steps_it_waits_for() -> None:
    steps = _plan_steps()
    names = [s.name for s in steps]
    assert len(set(names)) == len(names)
    parser = build_parser()
    for k, step in enumerate(steps):
        assert set(step.after) <= set(names[:k]), step.name  # the order respects the waits
        assert step.argv[0] == "bench"
        parser.parse_args(list(step.argv[1:]))
    plan = load_plan()
    firsts = {f"train-{n.name}" for n in plan.networks}
    runs = [s for s in steps if s.section == "run"]
    assert len(runs) == len(plan.benchmark.ten_seeds) + len(plan.benchmark.ycb_seeds)
    assert all(set(s.after) == firsts for s in runs)  # gpd+<name> needs every first seed
    # The extrude plug-in imports from the checkout: the printed line says so.
    assert all(s.command().startswith("PYTHONPATH=. bench run ") for s in runs)
    # Further seeds come last: they never hold up the benchmark's runs.
    further = [k for k, s in enumerate(steps) if s.section == "seeds"]
    assert further and min(further) > max(steps.index(s) for s in runs)
    # The halves of the data split the objects between them.
    data = [s for s in steps if s.section == "data"]
    halves = [s.argv[s.argv.index("--objects") + 1].split(",") for s in data]
    assert sorted(sum(halves, [])) == OBJECTS


def test_a_step_is_done_when_its_results_are_there(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # the steps' paths are relative to the checkout
    steps = {s.name: s for s in _plan_steps()}
    # Only the committed exports are there (they live in the checkout, not under cwd).
    exported = {f"train-{p.parent.name}" for p in LEADERBOARD_DIR.glob("*/model.pt")}
    assert {name for name, s in steps.items() if s.done()} == exported
    (tmp_path / "D" / "lb_0").mkdir(parents=True)
    (tmp_path / "D" / "lb_0" / "manifest.json").write_text("{}")
    assert steps["data-lb_0"].done() and not steps["data-lb_1"].done()
    rows = tmp_path / "results/completion/leaderboard/pcn/rows"
    rows.mkdir(parents=True)
    (rows / "holdout_views__network.csv").write_text("")
    assert not steps["accuracy-pcn"].done()  # one split of two
    (rows / "holdout_models__network.csv").write_text("")
    assert steps["accuracy-pcn"].done()


def test_commands_print_under_their_sections() -> None:
    lines: list[str] = []
    print_steps(_plan_steps(), lines.append)
    headings = [line for line in lines if line.startswith("#")]
    assert [h.split(".")[0] for h in headings] == ["# 1", "# 2", "# 3", "# 4", "# 5"]
    assert len(lines) == len(_plan_steps()) + len(headings)


def _touch_step(name: str, out: Path, after: tuple[str, ...] = (), code: int = 0) -> Step:
    """A step whose command records its start and end times in out/<name> (exit `code`)."""
    script = (
        "import sys, time; t = time.time(); time.sleep(0.3); "
        f"open({str(out / name)!r}, 'w').write(f'{{t}} {{time.time()}}') if {code} == 0 else None; "
        f"sys.exit({code})"
    )
    marker = out / name
    return Step(name, "train", (sys.executable, "-c", script), marker.is_file, after)


def _interval(out: Path, name: str) -> tuple[float, float]:
    start, end = (float(v) for v in (out / name).read_text().split())
    return start, end


def test_the_runner_runs_side_by_side_waits_and_skips_what_is_done(tmp_path: Path) -> None:
    out = tmp_path / "marks"
    out.mkdir()
    (out / "done_before").write_text("0 0")
    steps = [
        _touch_step("done_before", out),
        _touch_step("a", out),
        _touch_step("b", out),
        _touch_step("c", out, after=("a", "b")),
    ]
    said: list[str] = []
    t0 = time.time()
    assert run_steps(steps, 2, tmp_path / "logs", said.append, poll_s=0.05) == 0
    assert (out / "done_before").read_text() == "0 0"  # not run again
    (a0, a1), (b0, b1), (c0, _) = (_interval(out, n) for n in "abc")
    assert a0 < b1 and b0 < a1  # a and b side by side
    assert c0 >= max(a1, b1)  # c after both
    assert a0 >= t0
    assert said[0] == "bench leaderboard: 1 of 4 steps done, 3 to run"
    assert (tmp_path / "logs" / "a.log").is_file()


def test_a_failed_step_is_reported_and_what_waits_for_it_is_not_run(tmp_path: Path) -> None:
    out = tmp_path / "marks"
    out.mkdir()
    steps = [
        _touch_step("bad", out, code=3),
        _touch_step("after_bad", out, after=("bad",)),
        _touch_step("other", out),
    ]
    said: list[str] = []
    assert run_steps(steps, 1, tmp_path / "logs", said.append, poll_s=0.05) == 2
    assert not (out / "after_bad").exists()
    assert (out / "other").is_file()  # what does not wait for it still runs
    assert any(line.startswith("  failed: bad (exit 3): see ") for line in said)
    assert "  not run: after_bad (waits for bad, which failed)" in said


def test_a_step_runs_with_its_environment(tmp_path: Path) -> None:
    mark = tmp_path / "mark"
    script = f"import os; open({str(mark)!r}, 'w').write(os.environ['PYTHONPATH'])"
    argv = (sys.executable, "-c", script)
    step = Step("env", "run", argv, mark.is_file, env=(("PYTHONPATH", "."),))
    assert step.command().startswith("PYTHONPATH=. ")
    assert run_steps([step], 1, tmp_path / "logs", lambda line: None, poll_s=0.05) == 0
    assert mark.read_text() == "."


def test_status_says_how_far_a_step_is(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmark.results.files import folder_lock
    from benchmark.results.run_folder import TRAIN_LOCK

    monkeypatch.chdir(tmp_path)
    # A network of the plan's kind that is never exported (the plan's own will all be).
    plan = load_plan()
    plan = replace(plan, networks=(replace(plan.network("pcn"), name="probe"),))
    steps = {s.name: s for s in leaderboard_steps(plan, OBJECTS, Path("D"), Path("R"))}
    assert progress(steps["train-probe"]) == "not done"
    assert progress(steps["accuracy-probe"]) == "not done"
    run = tmp_path / "R" / "probe"  # the run folder under the runs root R
    run.mkdir(parents=True)
    (run / "log.csv").write_text("epoch,loss\n0,1\n1,1\n2,1\n")
    assert progress(steps["train-probe"]) == "stopped, 3 of 8 epochs"
    with folder_lock(run, TRAIN_LOCK):
        assert progress(steps["train-probe"]) == "running, 3 of 8 epochs"
    folder = tmp_path / plan.benchmark.out / "ten-seed0"
    folder.mkdir(parents=True)
    (folder / "trials.csv").write_text("header\nrow\nrow\n")
    assert progress(steps["run-ten-seed0"]) == "stopped, 2 trials"


def test_run_refuses_no_jobs_and_another_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from benchmark.cli.flags import UsageError

    args = build_parser().parse_args(["leaderboard", "run", "--jobs", "0"])
    with pytest.raises(UsageError, match="--jobs 0: give 1 or more"):
        args.func(args)
    monkeypatch.chdir(tmp_path)
    args = build_parser().parse_args(["leaderboard", "run"])
    with pytest.raises(UsageError, match="run it from the checkout"):
        args.func(args)
