"""A user's own study end to end, through the CLI (the studies issue's "done when"): a
TOML file with a grid of nu1 (3 values) x seeds (5) x two robots, nothing named, runs;
every dimension has a column; the report gives every group statistics over the seeds
and a figure along nu1; ``--dry-run`` prints the count and an estimate, writing nothing."""

from __future__ import annotations

import re

import pandas as pd
from click.testing import CliRunner

from bench.cli import cli
from tests.bench.helpers import CELLS, STUDY


def test_dry_run_prints_the_count_and_an_estimate_and_writes_nothing(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    result = CliRunner().invoke(
        cli, ["run", str(tmp_path / "study.toml"), "--out", str(tmp_path / "run"), "--dry-run"]
    )
    assert result.exit_code == 0, result.output
    assert f"{CELLS} cells" in result.output
    assert re.search(r"estimated .*\d", result.output), result.output
    assert not (tmp_path / "run").exists()


def test_every_dimension_has_a_column(study):
    summary = pd.read_parquet(study / "run" / "summary.parquet")
    assert len(summary) == CELLS
    assert set(summary["robot"]) == {"jaco2", "panda"}
    assert sorted(summary["seed"].unique()) == [0, 1, 2, 3, 4]
    zrnn = summary[summary["solver_name"] == "z-rnn"]
    assert sorted(zrnn["nu1"].unique()) == [10.0, 100.0, 1000.0]
    assert set(summary["status"]) == {"ok"}
    assert summary["cell"].is_unique
    # each (robot, seed, nu1) once
    assert len(zrnn.groupby(["robot", "seed", "nu1"])) == len(zrnn) == 30


def test_the_report_pools_the_seeds_and_draws_the_nu1_figure(study):
    text = (study / "run" / "report.md").read_text()
    section = text.split("## Statistics over seeds\n")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| repetitive-motion")]
    # two robots x (three grid points + exact), each over the five seeds
    assert len(rows) == 8, section
    for robot in ("jaco2", "panda"):
        assert sum(f"/{robot}/" in row for row in rows) == 4
    assert all("| 5 " in row for row in rows)  # five seeds each
    figure = study / "run" / "figures" / "sweep_nu1.png"
    assert figure.is_file() and "(figures/sweep_nu1.png)" in text
