"""report.html in a real headless browser: Debian's Chromium driven through Selenium (skipped, with
the reason, where Chromium or its driver is not installed; .ci/run installs both). On the
committed 2,100-trial all-YCB run and on a small filmed run: the page loads from file:// without
console errors or outside requests, the grid's numbers are summary.csv's, a click on a cell lists
exactly its trials, the filters filter, and a trial's video loads."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest

from benchmark.report import tables as report
from benchmark.report.html import write_html_report
from benchmark.results.trials import read_trials

REPO = Path(__file__).resolve().parents[1]
ALL_YCB = REPO / "results" / "all_ycb"
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip(
        "selenium.webdriver", reason="selenium is not installed: pip install -e '.[dev]'"
    )
    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        pytest.skip(
            f"needs {CHROMIUM} and {CHROMEDRIVER}: apt-get install chromium chromium-driver "
            "(as .ci/run does)"
        )
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.add_argument("--window-size=1400,1000")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    yield driver
    driver.quit()


def _inputs(run: Path) -> tuple[pd.DataFrame, list[str], list[tuple[str, str]]]:
    meta = json.loads((run / "run.json").read_text())
    methods = [m["name"] for m in meta["methods"]]
    return (
        read_trials(run / "trials.csv"),
        methods,
        [(o["id"], o["label"]) for o in meta["objects"]],
    )


@pytest.fixture(scope="module")
def all_ycb(tmp_path_factory) -> Path:
    """The all-YCB run's report (summary.csv and report.html) written afresh into a folder."""
    out = tmp_path_factory.mktemp("all_ycb")
    shutil.copy(ALL_YCB / "timing.md", out / "timing.md")
    trials, methods, objects = _inputs(ALL_YCB)
    report.write_report(out, trials, methods, objects, {0: ALL_YCB})
    return out


def _open(browser, page: Path):
    from selenium.webdriver.common.by import By

    browser.get(page.resolve().as_uri())
    browser.get_log("browser")  # start each test with an empty console
    return By


def _click(browser, by, object_id: str, method: str) -> list[tuple[str, str, int, int]]:
    cell = browser.find_element(
        by.CSS_SELECTOR, f"#grid td.cell[data-object='{object_id}'][data-method='{method}']"
    )
    cell.click()
    return _listed(browser, by)


def _listed(browser, by) -> list[tuple[str, str, int, int]]:
    """(object_id, method, pose, seed) of every listed trial row (one round trip)."""
    rows = browser.execute_script(
        "return [...document.querySelectorAll('#trial-rows tr.trial')].map(r => "
        "[r.dataset.object, r.dataset.method, +r.dataset.pose, +r.dataset.seed])"
    )
    return sorted(tuple(r) for r in rows)


def test_writing_report_html_of_2100_trials_takes_under_2_s(tmp_path: Path) -> None:
    trials, methods, objects = _inputs(ALL_YCB)
    summary = report.summarize(trials, methods, objects)
    tests = report.paired_tests(trials, methods)
    table = report.table_iv(summary, with_intervals=True)
    t0 = time.perf_counter()
    page = write_html_report(
        tmp_path, summary, table, tests, trials, methods, objects, {0: ALL_YCB}
    )
    assert time.perf_counter() - t0 <= 2.0
    text = page.read_text()
    # Self-contained: no script, style or image from anywhere but the page and the run folder.
    assert "http://" not in text and "https://" not in text and "<script src" not in text


def test_page_loads_without_console_errors(browser, all_ycb: Path) -> None:
    by = _open(browser, all_ycb / "report.html")
    assert browser.find_element(by.ID, "table4").text.startswith("Method")
    assert "McNemar" in browser.find_element(by.ID, "table4").text
    assert "detection" in browser.page_source  # the timing report
    browser.refresh()
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert not errors, errors


def test_grid_numbers_equal_summary_csv(browser, all_ycb: Path) -> None:
    _open(browser, all_ycb / "report.html")
    summary = pd.read_csv(all_ycb / "summary.csv", keep_default_na=False)
    cells = browser.execute_script(
        "return [...document.querySelectorAll('#grid td.cell')].map(td => "
        "[td.dataset.object, td.dataset.method, +td.dataset.n, +td.dataset.k, td.innerText])"
    )
    methods = read_trials(ALL_YCB / "trials.csv")["method"].nunique()
    assert len(cells) == len(summary) == 71 * methods  # 70 objects and Avg
    shown = {(o, m): (n, k, text) for o, m, n, k, text in cells}
    for row in summary.itertuples():
        n, k, text = shown[(str(row.object_id), row.method)]
        assert (n, k) == (row.n, row.successes)
        assert text.split()[0] == f"{100 * row.rate:.0f}%" and f"{k}/{n}" in text


def test_clicking_a_cell_lists_exactly_its_trials(browser, all_ycb: Path) -> None:
    by = _open(browser, all_ycb / "report.html")
    trials = read_trials(ALL_YCB / "trials.csv")
    for object_id, method in [
        ("025_mug", "gpd+completion"),
        ("019_pitcher_base", "gpd"),
        ("", "gpd+oracle"),
    ]:
        mine = trials[
            (trials["method"] == method) & ((trials["object_id"] == object_id) | (object_id == ""))
        ]
        expected = sorted((r.object_id, r.method, r.pose_index, r.seed) for r in mine.itertuples())
        assert _click(browser, by, object_id, method) == expected
        assert browser.find_element(by.ID, "title").text.startswith(f"{len(expected)} trials")


def test_filters_by_reason_and_method(browser, all_ycb: Path) -> None:
    from selenium.webdriver.support.ui import Select

    by = _open(browser, all_ycb / "report.html")
    trials = read_trials(ALL_YCB / "trials.csv")
    Select(browser.find_element(by.ID, "reason")).select_by_visible_text("infeasible")
    listed = _click(browser, by, "", "gpd")
    infeasible = trials[(trials["method"] == "gpd") & (trials["reason"] == "infeasible")]
    assert len(listed) == len(infeasible) > 0
    browser.find_element(by.ID, "show-all").click()  # every cell, still only `infeasible`
    assert len(_listed(browser, by)) == int((trials["reason"] == "infeasible").sum())
    browser.find_element(by.CSS_SELECTOR, ".mfilter[value='gpd']").click()  # hide gpd
    others = set(trials.loc[trials["reason"] == "infeasible", "method"]) - {"gpd"}
    assert {m for _, m, _, _ in _listed(browser, by)} == others and others


def test_a_trials_video_loads_its_file(browser, filmed_run: Path) -> None:
    by = _open(browser, filmed_run / "report.html")
    _click(browser, by, "009_gelatin_box", "nograsp")
    video = browser.find_element(by.CSS_SELECTOR, "#trial-rows video.trial-video")
    state = None
    for _ in range(100):
        state = browser.execute_script(
            "const v = arguments[0]; return [v.readyState, v.duration, v.videoWidth, "
            "v.error && v.error.code, v.currentSrc]",
            video,
        )
        if state[0] >= 1 or state[3]:
            break
        time.sleep(0.1)
    ready, duration, width, error, source = state
    assert error is None and ready >= 1, state
    assert width == 640 and duration > 3 and source.endswith("/0/nograsp.mp4")
    links = browser.find_elements(by.CSS_SELECTOR, "#trial-rows a")
    assert {a.text for a in links} >= {"depth.png", "partial.ply", "nograsp.json"}
    assert not [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
