"""Statistics over seeds and figures along swept dimensions (bench/report/seeds_section.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bench.report.seeds_section import dimensions, replicate_frame, seeds_section, sweep_figures


def _summary(seeds=(0, 1, 2, 3, 4), nu1s=(100, 500, 1000), robots=("jaco2", "panda")):
    rows = []
    for robot in robots:
        for seed in seeds:
            scenario = f"repetitive-motion/{robot}/starfish/seed={seed}"
            for nu1 in nu1s:
                error = 1e-3 * (1 + 100 / nu1) * (1 + 0.01 * seed) * (2 if robot == "panda" else 1)
                rows.append({"scenario": scenario, "robot": robot, "seed": seed, "noise": "harmonic",
                             "scale": 1.5, "channel": "rate", "mode": "closed-loop",
                             "solver": f"ie-rnn@nu1={nu1}", "status": "ok", "pos_err_max": error,
                             "x_err_median": error / 10, "solve_us_median": 6.0 + seed})  # fmt: skip
            rows.append({**rows[-1], "solver": "exact", "pos_err_max": 1e-4, "x_err_median": 0.0})
    return pd.DataFrame(rows)


def test_dimensions_of_an_id_part():
    assert dimensions("seed=3,kappa=6") == {"seed": "3", "kappa": "6"}
    assert dimensions("starfish") == {}
    assert dimensions("limits.velocity=0.5") == {"limits.velocity": "0.5"}


def test_replicates_are_pooled_over_seeds_only():
    frame = replicate_frame(_summary())
    # per robot: 3 grid points and exact, each over 5 seeds; robots never pooled
    assert len(frame) == 2 * 4 and set(frame["seeds"]) == {5}
    row = frame[(frame["base_scenario"] == "repetitive-motion/jaco2/starfish")
                & (frame["solver"] == "ie-rnn@nu1=100")].iloc[0]  # fmt: skip
    values = 1e3 * 1e-3 * 2 * (1 + 0.01 * np.arange(5))
    low, mid, high = np.percentile(values, [5, 50, 95])
    assert row["pos err max [mm]"] == f"{mid:.3g} [{low:.3g}, {high:.3g}]"
    # exact is first on every seed, nu1 = 100 last of the four
    ranks = frame.set_index(["base_scenario", "solver"])["rank (median, range)"]
    assert ranks[("repetitive-motion/panda/starfish", "exact")] == "1 (1-1)"
    assert ranks[("repetitive-motion/panda/starfish", "ie-rnn@nu1=100")] == "4 (4-4)"


def test_one_seed_reads_as_before():
    assert seeds_section(_summary(seeds=(0,))) == ""
    text = seeds_section(_summary())
    assert text.startswith("## Statistics over seeds") and "8 groups" in text


def test_a_figure_along_a_swept_dimension_with_three_values(tmp_path):
    made = sweep_figures(_summary(), tmp_path)
    assert [title for title, _ in made] == ["Max position error against nu1"]
    assert made[0][1].is_file() and made[0][1].stat().st_size > 10_000
    assert sweep_figures(_summary(nu1s=(100, 500)), tmp_path / "two") == []


def test_a_cell_that_did_not_finish_ranks_last_and_its_metrics_are_left_out():
    """A diverged cell stops with the error of its first steps (0 at t = 0): it must
    not rank first, nor pull the band down."""
    summary = _summary()
    diverged = summary["solver"] == "ie-rnn@nu1=1000"
    summary.loc[diverged, ["status", "pos_err_max"]] = ["diverged", 0.0]
    summary.loc[diverged & (summary["seed"] == 4), "status"] = "ok"  # one seed finished
    summary.loc[diverged & (summary["seed"] == 4), "pos_err_max"] = 5e-3
    frame = replicate_frame(summary).set_index(["base_scenario", "solver"])
    row = frame.loc[("repetitive-motion/jaco2/starfish", "ie-rnn@nu1=1000")]
    assert row["ok"] == 1 and row["pos err max [mm]"] == "5 [5, 5]"
    assert row["rank (median, range)"] == "4 (4-4)"  # last on every seed


def test_no_sweep_figure_where_no_cell_along_the_dimension_finished(tmp_path):
    """Three values of nu1 but every cell stopped early (an infeasible first step): no
    line to draw, and no figure (the panel grid divided by zero panels)."""
    summary = _summary()
    summary["status"] = "infeasible"
    assert sweep_figures(summary, tmp_path) == []
