"""The performance script's code: its targets table, Figure verdicts, writers and timing
primitives (no timed assertions on the suite: the figures are measured by `ndqp perf`,
not judged here; the script itself runs in the slow test)."""

from __future__ import annotations

import csv
import json
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import solvers
from bench import perf
from bench.job import run_job
from bench.perf import baselines, engine_figures, harness, micro, output, scaling
from bench.perf.targets import HIGHER, LOWER, TARGETS
from bench.perf.workload import fresh_steps
from problems.bounded import bounded_solution
from solvers import bounded_kernels

LIMITS = Path(__file__).resolve().parents[2] / "bench" / "matrices" / "limits.toml"


def test_every_figure_has_a_target_and_every_target_a_figure():
    assert len(perf.FIGURES) == len(set(perf.FIGURES))
    assert list(perf.FIGURES) == list(TARGETS)  # the same keys, in perf.csv's order
    names = [t.figure for t in TARGETS.values()]
    assert len(names) == len(set(names))
    adapters = (*micro.ADAPTER, *micro.ADAPTER_BOUNDED)
    neural = (*micro.NEURAL, *micro.LVI, *micro.NCP)
    assert micro.FIGURES == (*micro.POSE, *neural, *adapters, *micro.BOUNDED)
    assert set(micro.ADAPTER.values()) == set(baselines.NATIVE)
    assert set(micro.ADAPTER_BOUNDED.values()) == set(baselines.NATIVE_BOUNDED)


def test_targets_table_rows_are_complete():
    for key, row in TARGETS.items():
        assert row.figure and row.unit and row.better in (LOWER, HIGHER), key
        assert isinstance(row.issue, int) and row.issue > 0, key
        assert row.target is None or row.target > 0, key
    with pytest.raises(ValueError, match="better"):
        type(TARGETS["peak-memory"])("x", 1.0, better="smaller")


def test_a_figure_needs_a_row_of_the_table():
    with pytest.raises(KeyError, match="TARGETS"):
        perf.Figure("not-a-figure", 1.0, 1.0)
    figure = perf.Figure("pose-repetitive-motion", 3.0, 2.0)
    assert figure.figure == TARGETS["pose-repetitive-motion"].figure
    assert figure.ratio == pytest.approx(1.5)


@pytest.mark.parametrize("key", list(TARGETS))
def test_met_follows_the_targets_direction_and_unit(key):
    row = TARGETS[key]
    baseline = 2.0  # ratio != value: a verdict on the wrong one shows
    if row.target is None:
        assert perf.Figure(key, 1.0, baseline).met == "reported"
        return
    scale = 1.0 if row.unit != "ratio" else baseline
    good, bad = (0.9, 1.1) if row.better == LOWER else (1.1, 0.9)
    assert perf.Figure(key, row.target * good * scale, baseline).met == "yes"
    assert perf.Figure(key, row.target * bad * scale, baseline).met == "no"
    assert perf.Figure(key, row.target * scale, baseline).met == "yes"  # the target itself


def test_met_examples():
    assert perf.Figure("pose-hybrid-torque", 3.0, 2.0).met == "yes"  # ratio 1.5 <= 2
    assert perf.Figure("peak-memory", 3000.0, 2.0).met == "no"  # MB: the value, not 1500
    assert perf.Figure("speed-up-2-workers", 4.0, 2.0).met == "yes"  # 2 >= 1.7
    assert perf.Figure("speed-up-2-workers", 3.0, 2.0).met == "no"  # 1.5 < 1.7
    assert perf.Figure("dask-overhead", 15.0, 10.0).met == "reported"


def test_scaling_figures_from_rows():
    rows = [{"executor": "process", "jobs": 1, "wall_s": 20.0},
            {"executor": "process", "jobs": 2, "wall_s": 10.0},
            {"executor": "dask", "jobs": 2, "wall_s": 15.0}]  # fmt: skip
    speedup, dask = scaling.cores_figures(rows)
    assert (speedup.key, speedup.ratio, speedup.met) == ("speed-up-2-workers", 2.0, "yes")
    assert (dask.key, dask.ratio) == ("dask-overhead", 1.5)
    assert scaling.cores_figures([]) == []
    steps = [{"steps": s, "wall_s": 1e-5 * s**1.2} for s in (1001, 2001, 4001, 8001)]
    exponent = scaling.steps_figure(steps)
    assert exponent.key == "steps-exponent" and exponent.value == pytest.approx(1.2)
    memory = scaling.memory_figure()
    assert memory.key == "peak-memory" and memory.value > 0
    made = {speedup.key, dask.key, exponent.key, memory.key}
    assert made == set(scaling.FIGURES)
    engine = set(engine_figures.FIGURES)
    assert set(harness.FIGURES) | set(micro.FIGURES) | engine | made == set(TARGETS)


def test_writers_produce_perf_csv_and_md(tmp_path):
    figures = [
        perf.Figure("pose-repetitive-motion", 3e-6, 1.5e-6),
        perf.Figure("peak-memory", 400.0, 1.0),
        perf.Figure("dask-overhead", 15.0, 10.0),
    ]
    output.write_figures(
        tmp_path, figures, {"pose": 0.23, "exact": 0.74}, ["jaco2", "chain-12"], 5.0
    )
    rows = list(csv.DictReader((tmp_path / "perf.csv").open()))
    assert list(rows[0]) == ["figure", "value", "baseline", "ratio", "target", "met"]
    assert [r["figure"] for r in rows] == [f.figure for f in figures]
    assert [r["met"] for r in rows] == ["yes", "yes", "reported"]
    assert [r["target"] for r in rows] == ["3", "2048", ""]
    assert rows[0]["ratio"] == "2"
    lines = (tmp_path / "perf.md").read_text(encoding="utf-8").splitlines()
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines[:5]]
    assert cells[0] == ["figure", "value", "baseline", "ratio", "target", "met"]
    assert set(lines[1]) <= set("|:- ")
    assert [c[0] for c in cells[2:]] == [f.figure for f in figures]
    assert cells[4][4] == "–"  # no target
    text = "\n".join(lines)
    assert "over chain-12, jaco2): pose 0.23, exact 0.74." in text and "took 5 s" in text


def test_scaling_tables_and_dof_figure(tmp_path):
    dof = [{"robot": r, "n": n, "what": w, "us_per_step": 2.0 * n}
           for r, n in (("jaco2", 6), ("chain-12", 12), ("chain-24", 24)) for w in ("pose", "exact")]  # fmt: skip
    output.write_csv(tmp_path / "scaling_dof.csv", dof)
    rows = list(csv.DictReader((tmp_path / "scaling_dof.csv").open()))
    assert list(rows[0]) == ["robot", "n", "what", "us_per_step"] and len(rows) == 6
    output.write_csv(tmp_path / "scaling_cores.csv", [])  # --no-cores: no file
    assert not (tmp_path / "scaling_cores.csv").exists()
    output.figure_dof(dof, perf.slopes(dof), tmp_path / "scaling_dof.png")
    assert (tmp_path / "scaling_dof.png").stat().st_size > 0


def test_slopes_recover_a_power_law():
    rows = [{"n": n, "what": "x", "us_per_step": 3.0 * n**1.5} for n in (6, 12, 24, 48)]
    rows += [{"n": n, "what": "two points", "us_per_step": 1.0} for n in (6, 12)]
    assert perf.slopes(rows) == {"x": pytest.approx(1.5)}  # fewer than 3 points: no fit


def test_interleaved_orders_a_slow_function_above_a_fast_one():
    times = perf.interleaved(
        {"sleep": lambda: time.sleep(1e-4), "noop": lambda: None}, rounds=3, repeat=5
    )
    assert set(times) == {"sleep", "noop"}
    assert times["sleep"] >= 1e-4 > times["noop"] > 0


def test_baselines_solve_what_the_adapters_solve():
    steps = fresh_steps(5)
    x, lam = steps[0].exact()
    assert np.allclose(baselines.numpy_solve(steps[0])(), np.concatenate([x, lam]))
    for name, native in baselines.NATIVE.items():
        adapter = solvers.load(name)
        adapter.reset(steps[0])
        result = adapter.solve(steps[0], 1e-3, adapter.prepare(steps[0]))
        native_x, native_y = native(steps)()
        assert np.allclose(native_x, result.x, atol=1e-6), name
        assert np.allclose(native_y, result.lam, atol=1e-6), name


def _native_bounded_solution(name: str, out: tuple, m: int, n: int) -> tuple:
    """(x, lam, mu) from what a bounded native loop reads, in its solver's own form."""
    if name == "osqp":  # y = [lam; multipliers of the rows I]
        return out[0], out[1][:m], out[1][m:]
    if name == "proxqp":  # y, and z of the box
        return out
    z = out[1]  # clarabel: z = [lam; rows x <= ub; rows -x <= -lb]
    return out[0], z[:m], z[m : m + n] - z[m + n :]


def test_bounded_baselines_solve_what_the_adapters_solve():
    steps = micro._binding_steps(micro.ADAPTER_BOUNDED_SCALE, count=3)[0]
    assert len(steps) == 3 and all(s.bounded for s in steps)
    for name, native in baselines.NATIVE_BOUNDED.items():
        adapter = solvers.load(name)
        adapter.reset(steps[0])
        loop = native(steps)
        for step in steps:  # warm started along the steps, both alike
            result = adapter.solve(step, 1e-3, adapter.prepare(step))
            assert result.ok, (name, result.message)
            x, lam, mu = _native_bounded_solution(name, loop(), step.m, step.n)
            assert np.allclose(x, result.x, atol=1e-6), name
            assert np.allclose(lam, result.lam, atol=1e-6), name
            assert np.allclose(mu, result.mu, atol=1e-6), name
            assert np.abs(mu).max() > 1e-3, name  # a bound binds: its multiplier is not 0
    unbounded = fresh_steps(2)  # the loops pose every bound as a row: finite ones only
    for native in (baselines.native_osqp_bounded, baselines.native_clarabel_bounded):
        with pytest.raises(ValueError, match="finite"):
            native(unbounded)


def test_bounded_neural_figures_time_the_limits_matrix_settings():
    """step-lvi-pdnn-matrix is lvi-pdnn as the limits matrix runs it; step-lvi-pdnn the
    same network at one Euler substep with the matrix's gamma h / substeps; the NCP
    figures their solvers' defaults, which are the matrix's settings too."""
    matrix = {s["name"]: s.get("params", {}) for s in tomllib.loads(LIMITS.read_text())["solvers"]}
    assert matrix["lvi-pdnn"] == micro.LVI_MATRIX
    assert micro.LVI["step-lvi-pdnn-matrix"] == micro.LVI_MATRIX
    one = micro.LVI["step-lvi-pdnn"]
    assert one["substeps"] == 1 and one["hold"] == micro.LVI_MATRIX["hold"]
    ratio = micro.LVI_MATRIX["gamma"] / micro.LVI_MATRIX["substeps"]
    assert one["gamma"] / one["substeps"] == pytest.approx(ratio)
    lvi = solvers.load("lvi-pdnn").params()
    assert {k: lvi[k] for k in micro.LVI_MATRIX} == micro.LVI_MATRIX  # the defaults
    assert lvi["integrator"] == "euler"
    for name in (*micro.NCP.values(), "z-rnn"):  # the baselines' z-rnn too
        params = solvers.load(name).params()
        assert params["substeps"] == 1 and params["integrator"] == "euler", name
        assert {k: params[k] for k in matrix[name]} == matrix[name], name


def test_ncp_baseline_solves_the_ncp_solvers_system():
    step = micro._binding_steps(micro.ADAPTER_BOUNDED_SCALE, count=1)[0][0]
    assert step.bounded and (step.n, step.m) == (6, 3)
    dy = baselines.numpy_ncp_solve(step, 1e-8)()
    assert dy.shape == (3 * step.n + step.m,) == (21,)
    solution = bounded_solution(step)  # the state the baseline's system is built at
    mu = solution.mu
    assert np.abs(mu).max() > 1e-3  # a bound binds
    y = np.concatenate([solution.x, solution.lam, np.maximum(-mu, 0.0), np.maximum(mu, 0.0)])
    e, g, _ = bounded_kernels.ncp_system(
        step.Q, step.p, step.J, step.b, step.lb, step.ub, step.dQ, step.dp, step.dJ,
        step.db, step.dlb, step.dub, y, 1e-8,
    )  # fmt: skip
    assert g.shape == (21, 21)
    assert np.allclose(g @ dy, -e)


def test_bounded_neural_figures_structure():
    """One round of one call each: the figures' keys and baselines, no timing judged."""
    lvi = micro.lvi_figures(rounds=1, repeat=1)
    assert [f.key for f in lvi] == list(micro.LVI)
    assert lvi[0].baseline == lvi[1].baseline  # one z-rnn time for both
    assert [f.target for f in lvi] == [1.5, None] and lvi[1].met == "reported"
    ncp = micro.ncp_figures(rounds=1, repeat=1)
    assert [f.key for f in ncp] == list(micro.NCP)
    assert [f.target for f in ncp] == [3.0, 3.0]
    assert all(TARGETS[k].issue == 15 for k in (*micro.LVI, *micro.NCP))


def test_a_diverged_network_is_not_timed():
    """At gamma = 1e5 one Euler substep diverges: the figure would time failures, so the
    check after the timing refuses it (hence LVI_ONE_SUBSTEP's gamma)."""
    steps = micro._binding_steps(micro.ADAPTER_BOUNDED_SCALE, count=10)[0]
    solver = solvers.load("lvi-pdnn", gamma=1e5, substeps=1)
    solver.reset(steps[0])
    for step in steps:
        solver.solve(step, 1e-3, solver.prepare(step))
    with pytest.raises(RuntimeError, match="failed while timed"):
        micro._still_ok({"step-lvi-pdnn": solver}, steps)
    stable = solvers.load("lvi-pdnn", **micro.LVI_ONE_SUBSTEP)
    stable.reset(steps[0])
    for step in steps:
        assert stable.solve(step, 1e-3, stable.prepare(step)).ok
    micro._still_ok({"step-lvi-pdnn": stable}, steps)


@pytest.mark.slow
def test_perf_script_runs(tmp_path):
    figures = perf.main(tmp_path, cores=False)
    without_cores = [k for k in perf.FIGURES if k not in ("speed-up-2-workers", "dask-overhead")]
    assert [f.key for f in figures] == without_cores
    assert all(f.met in ("yes", "no", "reported") for f in figures)
    for name in ("perf.csv", "perf.md", "scaling_steps.csv", "scaling_dof.csv", "scaling_dof.png"):
        assert (tmp_path / "perf" / name).is_file(), name


def test_committed_figures_read_the_runs_own_records(tmp_path, monkeypatch):
    (tmp_path / "montecarlo").mkdir()
    (tmp_path / "montecarlo" / "meta.json").write_text(
        json.dumps({"elapsed_s": 300.0, "peak_rss_mb": {"sampled": 900.0}})
    )
    monkeypatch.setattr(engine_figures, "RESULTS", tmp_path)
    wall, memory, default = engine_figures.committed_figures()
    assert engine_figures.committed_figures(tmp_path / "latest")[0].value == 300.0
    assert (wall.key, wall.value, wall.met) == ("montecarlo-wall", 300.0, "yes")
    assert (memory.value, memory.met) == (900.0, "yes")
    assert default.key == "default-run-wall" and np.isnan(default.value) and default.met == "no"


def test_compiled_figure_job_runs_on_the_compiled_engine():
    (output,) = run_job(engine_figures.compiled_job("repetitive-motion", duration=0.05))
    assert output.summary["engine"] == "compiled" and output.summary["rollout_us_per_step"] > 0


@pytest.mark.parametrize("scheme", sorted(micro.POSE.values()))
def test_the_pose_figure_times_the_closed_loops_pose_with_its_rate_noise(scheme):
    """bench.assembly.pose of the clean step and its rate noise (pre-sampled), as the
    closed loop calls it: the noisy step is the clean one with dZ perturbed."""
    call, bare = micro.posing(scheme)
    clean, noisy = call()
    bare()
    assert noisy.noise == "harmonic x1.5 on rate" and clean.noise == ""
    for name in ("Q", "p", "J", "b", "dQ", "dJ"):
        assert getattr(noisy, name) is getattr(clean, name)
    assert not np.array_equal(noisy.dp, clean.dp) and not np.array_equal(noisy.db, clean.db)


def test_harness_overhead_leaves_out_the_reference_and_the_timed_solves():
    (out,) = run_job(harness.job("lockstep", ["exact"], 0.05))
    steps = out.summary["steps"]
    solve = float(np.nanmean(out.steps["solve_s"]))
    wall = steps * 20e-6
    overhead = harness.lockstep_overhead(out, wall, 4e-6)
    assert overhead == pytest.approx(20e-6 - 4e-6 - solve)
    assert 0 < harness.reference_solve() < 1e-3
