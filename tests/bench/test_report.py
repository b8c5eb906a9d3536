"""The report: every section and figure present, regenerated identically, never half written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from bench import ranking, report, store
from problems.errors import ConfigError

SECTIONS = [
    "## Headline",
    "## Run metadata",
    "## Figures",
    "## Results per scheme, mode and noise",
    "## Ranking across scenarios",
    "## Noise channels",
    "## Known limitations",
]
FIGURES = [
    "paper_panels_repetitive-motion.png",
    "paper_panels_hybrid-torque.png",
    "error_norm_repetitive-motion.png",
    "error_norm_hybrid-torque.png",
    "solve_times_repetitive-motion.png",
    "solve_times_hybrid-torque.png",
    "accuracy_vs_time.png",
]


@pytest.fixture(scope="module")
def reported(quick_run, tmp_path_factory):
    directory = tmp_path_factory.mktemp("report") / "run"
    shutil.copytree(quick_run.directory, directory)
    report.write_report(directory)
    return directory


def test_every_section_and_figure(reported):
    text = (reported / "report.md").read_text()
    for section in SECTIONS:
        assert section in text, section
    for name in FIGURES:
        png = reported / "figures" / name
        assert png.is_file() and png.stat().st_size > 10_000, name
        assert f"(figures/{name})" in text
    # one table per scheme x mode x noise of the quick matrix
    assert text.count("\n### Repetitive Motion / jaco2 / starfish /") == 4
    assert "Rate-channel noise does not reach per-step QP solvers" in text
    for version in ("0.11.1",):  # clarabel's version appears in the metadata table
        assert version in text


def test_regenerating_gives_the_same_files(reported):
    before = {
        p.name: p.read_bytes()
        for p in [reported / "report.md", *(reported / "figures").glob("*.png")]
    }
    report.write_report(reported)
    after = {
        p.name: p.read_bytes()
        for p in [reported / "report.md", *(reported / "figures").glob("*.png")]
    }
    assert before.keys() == after.keys()
    for name in before:
        assert before[name] == after[name], name


def test_missing_or_truncated_tables_give_no_half_report(quick_run, tmp_path):
    for broken, message in (("steps.parquet", "steps.parquet: missing"),
                            ("summary.parquet", "summary.parquet: unreadable or truncated")):  # fmt: skip
        directory = tmp_path / broken
        shutil.copytree(quick_run.directory, directory)
        if broken == "steps.parquet":
            (directory / broken).unlink()
        else:
            (directory / broken).write_bytes(b"PAR1 not really")
        with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
            report.write_report(directory)
        assert not (directory / "report.md").exists()


def test_headline_numbers_come_from_the_summary(quick_run):
    _, summary = store.load_run(quick_run.directory)
    lines = report.headline(summary)
    z = summary[(summary["solver"] == "z-rnn") & (summary["mode"] == "closed-loop")
                & (summary["noise"] == "harmonic") & (summary["scheme"] == "repetitive-motion")]  # fmt: skip
    assert any(report.fmt(float(z["pos_err_max"].iloc[0])) in line for line in lines)


def test_shifted_geometric_mean():
    assert ranking.shifted_geometric_mean([10.0, 10.0], 10.0) == pytest.approx(10.0)
    # (20 * 80)^(1/2) - 10 = 30
    assert ranking.shifted_geometric_mean([10.0, 70.0], 10.0) == pytest.approx(30.0)


def test_ranking_penalises_failures(quick_run):
    _, summary = store.load_run(quick_run.directory)
    broken = summary.copy()
    mask = broken["solver"] == "osqp"
    broken.loc[mask, "status"] = "failed"
    ranked = ranking.rank(broken).set_index("solver")
    assert ranked.loc["osqp", "success_rate"] == 0.0
    assert (
        ranked.loc["osqp", "time_ratio"]
        > ranking.rank(summary).set_index("solver").loc["osqp", "time_ratio"]
    )


def test_readme_block_matches_the_committed_run():
    """README's headline numbers are generated from results/latest, not typed."""
    root = Path(__file__).parents[2]
    latest = root / "results" / "latest"
    if not (latest / "summary.parquet").is_file():
        pytest.skip("no committed reference run")
    readme = (root / "README.md").read_text()
    assert report.readme_block("results/latest") in readme
