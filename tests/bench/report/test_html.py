"""report.html (bench/report/html.py) in a real headless browser: Debian's Chromium.

Three reports: a small run made here with a seed grid and a nu1 grid (so the sweep figure
appears), the user's study of tests.bench.helpers.STUDY, and the committed paper run's
page (results/latest/report.html). Each must load from disk
with no console error, every plotly figure must render and every image decode, the
tables must sort and filter, and the page must reference no file and no URL. The browser
is the one ``make browser`` installs (scripts/install-browser); without it these tests
fail rather than skip, so that CI cannot pass them unseen.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from bench import matrix, run_matrix
from bench.report import write_report
from bench.report.html import write_html

ROOT = Path(__file__).parents[3]
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
ARGUMENTS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--disable-dev-shm-usage", "--window-size=1400,1000")  # fmt: skip

GRID = """
name = "html-grid"
description = "A seed grid and a nu1 grid, small enough for a test"

[settings]
period = 0.001
duration = 0.1
record_every = 5
warmup_steps = 2

[[scenarios]]
scheme = "repetitive-motion"
robot = "jaco2"
path = "starfish"
path_size = 0.01
modes = ["closed-loop"]
seeds = 3
noises = [{ kind = "random-gaussian", scale = 0.1, channel = "rate" }]
gains = { kappa = 6.0, feedback = 0.0 }

[[solvers]]
name = "exact"

[[solvers]]
name = "ie-rnn"
params = { nu1 = [100.0, 500.0, 1000.0], nu2 = 2500.0, activation = "power-sigmoid", xi = 1.0, p = 1 }

[[solvers]]
name = "osqp"
params = { profile = "high" }
"""


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not (CHROMIUM.is_file() and CHROMEDRIVER.exists()):
        pytest.fail(f"{CHROMIUM} or {CHROMEDRIVER} is missing: run `make browser` (it installs "
                    "Debian's chromium and chromium-driver)", pytrace=False)  # fmt: skip
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in ARGUMENTS:
        options.add_argument(argument)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(120)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def grid_report(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("html-grid")
    (folder / "grid.toml").write_text(GRID)
    run = folder / "run"
    run_matrix.run(matrix.load(folder / "grid.toml"), run, executor="serial", progress=None)
    write_report(run)
    return run / "report.html"


@pytest.fixture(scope="module")
def paper_report(tmp_path_factory) -> Path:
    """The committed paper run's report.html (and its report.md), copied: steps.parquet
    is not committed, so a clean clone cannot regenerate it; the page is the one users
    open."""
    copy = tmp_path_factory.mktemp("html-paper") / "latest"
    copy.mkdir()
    for name in ("report.html", "report.md"):
        shutil.copy(ROOT / "results" / "latest" / name, copy / name)
    return copy / "report.html"


def open_page(driver, page: Path) -> None:
    """Load ``page`` and wait until every plotly figure has drawn its traces."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("browser")  # drop what an earlier page left
    driver.get(page.resolve().as_uri())
    WebDriverWait(driver, 60).until(
        lambda d: d.execute_script("return document.readyState") == "complete"
    )
    expected = page.read_text().count('class="plotly-graph-div"')
    WebDriverWait(driver, 60).until(lambda d: d.execute_script(_RENDERED) == expected)


_RENDERED = """return Array.from(document.querySelectorAll('.plotly-graph-div')).filter(
  d => d.classList.contains('js-plotly-plot') && d.querySelector('svg.main-svg')
       && d.querySelectorAll('g.trace').length > 0).length;"""


def severe(driver) -> list[dict]:
    return [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def check_page(driver, page: Path, tmp_path: Path, figures: set[str]) -> None:
    """The checks every report's page passes: it loads with no console error, its
    figures render (``figures``: the interactive ones expected), every image decodes
    from a data: URI, nothing is fetched; and a screenshot of it is taken."""
    open_page(driver, page)
    assert severe(driver) == []
    plots = set(driver.execute_script(
        "return Array.from(document.querySelectorAll('.js-plotly-plot')).map(d => d.id)"
    ))  # fmt: skip
    assert {f"plot-{name}" for name in figures} <= plots
    images = driver.execute_script(
        "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, "
        "i.getAttribute('src').slice(0, 22)])"
    )
    assert images, "the report's other figures are embedded images"
    for complete, width, source in images:
        assert complete and width > 0 and source == "data:image/png;base64,", source
    fetched = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
    )
    assert [name for name in fetched if not name.startswith(("data:", "blob:"))] == []
    markdown = (page.parent / "report.md").read_text()
    assert len(images) + len(plots) == markdown.count("\n![")  # each figure, one way or other
    shot = tmp_path / f"{page.parent.name}.png"
    driver.save_screenshot(str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    assert severe(driver) == []


def test_the_grid_report_renders(browser, grid_report, tmp_path):
    """The seed grid's report: every figure of its Markdown is interactive or embedded,
    the sweep against nu1 among them with its band over the seeds."""
    check_page(browser, grid_report, tmp_path, {"sweep_nu1", "error_norm_repetitive-motion",
               "solve_times_repetitive-motion", "accuracy_vs_time"})  # fmt: skip
    traces = browser.execute_script(
        "return document.getElementById('plot-sweep_nu1').data.map(t => [t.fill || '', t.name])"
    )
    bands = [name for fill, name in traces if fill == "toself"]
    assert bands and all("5-95 %" in name for name in bands)
    assert "Statistics over seeds" in browser.find_element("id", "statistics-over-seeds").text


def test_the_study_report_renders(browser, study, tmp_path):
    """The user's study (nu1 x seeds x two robots, tests.bench.helpers.STUDY), reported by
    ``ndqp run``: its page renders with the sweep along nu1, one panel per robot."""
    page = study / "run" / "report.html"
    check_page(browser, page, tmp_path, {"sweep_nu1", "error_norm_repetitive-motion",
               "solve_times_repetitive-motion", "accuracy_vs_time"})  # fmt: skip
    titles = browser.execute_script(
        "return document.getElementById('plot-sweep_nu1').layout.annotations.map(a => a.text)"
    )
    assert any("jaco2" in t for t in titles) and any("panda" in t for t in titles), titles


def test_the_paper_report_renders(browser, paper_report, tmp_path):
    schemes = ("hybrid-torque", "repetitive-motion")
    expected = {"accuracy_vs_time", *(f"{kind}_{s}" for s in schemes
                                      for kind in ("error_norm", "solve_times"))}  # fmt: skip
    check_page(browser, paper_report, tmp_path, expected)
    lines = browser.execute_script(
        "return document.getElementById('plot-error_norm_hybrid-torque')._fullData.map(t => t.x.length)"
    )
    assert lines and max(lines) <= 500
    # the run metadata and the contents list
    assert "matrix" in browser.find_element("id", "run-metadata").find_element(
        "xpath", "following-sibling::div[@class='table-wrap'][1]").text  # fmt: skip
    assert browser.find_elements("css selector", "#contents a[href='#run-metadata']")


def _column(table, index: int) -> list[str]:
    return [
        row.find_elements("tag name", "td")[index].text
        for row in table.find_elements("css selector", "tbody tr")
        if row.is_displayed()
    ]


def _table_after(driver, heading: str):
    return driver.find_element("xpath", f"//*[@id='{heading}']/following::table[1]")


def _number(text: str) -> float:
    return float(re.match(r"[+-]?[\d.]+(e[+-]?\d+)?", text).group(0))


def test_tables_sort_by_number_with_dashes_last(browser, grid_report):
    open_page(browser, grid_report)
    table = _table_after(browser, "ranking-across-scenarios")
    headers = [h.text.strip(" ↕▲▼") for h in table.find_elements("css selector", "thead th")]
    time, ratio = headers.index("time SGM [us]"), headers.index("x_err ratio")
    header = table.find_elements("css selector", "thead th")[time]
    header.click()
    values = [_number(v) for v in _column(table, time)]
    assert values == sorted(values) and len(values) == 5
    assert header.get_attribute("aria-sort") == "ascending"
    header.click()
    assert [_number(v) for v in _column(table, time)] == sorted(values, reverse=True)
    header = table.find_elements("css selector", "thead th")[ratio]
    for order in ("ascending", "descending"):  # the reference's dash stays last both ways
        header.click()
        cells = _column(table, ratio)
        assert cells[-1] == "–" and "–" not in cells[:-1]
        numbers = [_number(v) for v in cells[:-1]]
        assert numbers == sorted(numbers, reverse=order == "descending")
        assert header.get_attribute("aria-sort") == order
    assert severe(browser) == []


def test_the_filter_box_hides_the_other_rows(browser, grid_report):
    open_page(browser, grid_report)
    table = _table_after(browser, "ranking-across-scenarios")
    box = browser.find_element("xpath", "//*[@id='ranking-across-scenarios']/following::input[1]")
    rows = table.find_elements("css selector", "tbody tr")
    box.send_keys("ie-rnn neural")
    shown = [r for r in rows if r.is_displayed()]
    assert len(shown) == 3 and all("ie-rnn@nu1=" in r.text for r in shown)
    assert all("ie-rnn" not in r.text for r in rows if not r.is_displayed())
    assert "3 of 5 rows" in box.find_element("xpath", "..").text
    box.clear()
    box.send_keys(" ")  # an empty filter keeps every row
    assert all(r.is_displayed() for r in rows)
    assert severe(browser) == []


def test_the_page_is_self_contained_and_the_same_each_time(grid_report):
    """No script, stylesheet or image from a file or URL; no http(s) address outside
    plotly.js but in plain links; no Markdown figure left as a file; identical bytes
    when the report is regenerated."""
    text = grid_report.read_text()
    assert text.count('id="plotly-js"') == 1
    assert not re.search(r"<script[^>]*\ssrc=", text)
    assert not re.search(r"<link[^>]*\shref=\"(?!data:)", text)
    assert re.findall(r"<img[^>]*\ssrc=\"(?!data:image/png;base64,)", text) == []
    assert not re.search(r"src=\"figures/", text)
    own = re.sub(r'<script type="text/javascript" id="plotly-js">.*?</script>', "", text,
                 flags=re.S)  # fmt: skip
    addresses = re.findall(r"https?://", re.sub(r'<a href="https?://[^"]*"', "<a", own))
    assert addresses == [], "an http(s) address in the page, outside plotly.js and plain links"
    before = grid_report.read_bytes()
    write_report(grid_report.parent)
    assert grid_report.read_bytes() == before


def test_a_page_without_figures_and_with_a_missing_image(tmp_path):
    """No plotly.js when there is no interactive figure; an image not in the run
    directory becomes a note, never a broken reference."""
    text = "# Title\n\n| a | b |\n|:--|--:|\n| x | 1 |\n\n![Lost](figures/lost.png)\n"
    page = write_html(tmp_path, {"matrix_name": "m"}, text, [], pd.DataFrame(), pd.DataFrame())
    html = page.read_text()
    assert page == tmp_path / "report.html"
    assert 'id="plotly-js"' not in html and "<img" not in html
    assert "image not in the run directory: Lost" in html
    assert '<th style="text-align: left;">a</th>' in html
