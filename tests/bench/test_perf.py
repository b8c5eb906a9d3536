"""The performance script's arithmetic and its committed output (no timed assertions:
the figures are measured by `ndqp perf`, not judged here)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from bench import perf

LATEST = Path(__file__).parents[2] / "results" / "latest" / "perf"
FIGURES = (
    "pose repetitive-motion", "pose hybrid-torque", "z-rnn step", "ie-rnn step", "osqp adapter",
    "proxqp adapter", "clarabel adapter", "harness overhead", "closed-loop 8 s task", "lockstep exact, batched",
    "speed-up", "Dask LocalCluster", "peak resident memory", "cell cost against steps",
)  # fmt: skip


def test_figure_ratio_and_verdict():
    assert perf.Figure("a", 3.0, 2.0, 2.0).ratio == pytest.approx(1.5)
    assert perf.Figure("a", 3.0, 2.0, 2.0).met == "yes"
    assert perf.Figure("a", 5.0, 2.0, 2.0).met == "no"
    assert perf.Figure("b", 1.5, 1.0, 2.0, "us").met == "yes"  # absolute figures compare the value
    assert perf.Figure("c", 1.0, 1.0, None).met == "reported"
    assert perf.Figure("d", 4.0, 2.0, 1.7, higher_is_better=True).met == "yes"


def test_slopes_recover_a_power_law():
    rows = [{"n": n, "what": "x", "us_per_step": 3.0 * n**1.5} for n in (6, 12, 24, 48)]
    assert perf.slopes(rows)["x"] == pytest.approx(1.5)


def test_interleaved_returns_a_time_per_call():
    times = perf.interleaved(
        {"noop": lambda: None, "sum": lambda: np.sum(np.ones(10))}, rounds=3, repeat=10
    )
    assert set(times) == {"noop", "sum"} and all(t > 0 for t in times.values())


def test_committed_perf_output_is_complete():
    rows = list(csv.DictReader((LATEST / "perf.csv").open()))
    assert list(rows[0]) == ["figure", "value", "baseline", "ratio", "target", "met"]
    names = " | ".join(r["figure"] for r in rows)
    for figure in FIGURES:
        assert figure in names, figure
    assert all(r["met"] in ("yes", "no", "reported") for r in rows)
    assert (LATEST / "scaling_dof.png").is_file() and (LATEST / "perf.md").is_file()
    dof = list(csv.DictReader((LATEST / "scaling_dof.csv").open()))
    assert {int(r["n"]) for r in dof} >= {6, 12, 24, 48}


@pytest.mark.slow
def test_perf_script_runs(tmp_path):
    figures = perf.main(tmp_path, cores=False)
    assert (tmp_path / "perf" / "perf.csv").is_file() and len(figures) >= 12
