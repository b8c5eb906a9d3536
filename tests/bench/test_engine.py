"""The compiled engine against the reference engine: the same cells, the same results.

Every closed-loop combination the compiled engine runs (both schemes x the solvers with a
compiled step x every noise kind, and the value and state channels) over a 1 s task:
the joint angles agree within 1e-10 rad at every step, the statuses agree, and the
metrics agree to roundoff. Cells the compiled engine cannot run go to the reference
engine and say why.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench import matrix as matrices
from bench.job import run_job
from bench.matrix import Job

SCHEMES = {
    "repetitive-motion": {"robot": "jaco2", "path": "starfish", "gains": {"kappa": 6.0}},
    "hybrid-torque": {"robot": "jaco2-exp2", "path": "butterfly"},
}
SOLVERS = ("z-rnn", "ie-rnn", "vp-ie-rnn", "exact")
NOISES = [
    {"kind": "none"},
    {"kind": "constant", "scale": 1.0, "channel": "rate"},
    {"kind": "linear", "scale": 1.0, "channel": "rate"},
    {"kind": "harmonic", "scale": 1.5, "channel": "rate"},
    {"kind": "random-uniform", "scale": 0.1, "channel": "rate"},
    {"kind": "random-gaussian", "scale": 0.1, "channel": "rate"},
    {"kind": "harmonic", "scale": 0.005, "channel": "value"},
    {"kind": "random-gaussian", "scale": 0.001, "channel": "state"},
]


def _matrix(
    engine: str, scheme: str, noises=NOISES, solvers=SOLVERS, **settings
) -> matrices.Matrix:
    document = {
        "name": "engines",
        "settings": {"period": 1e-3, "duration": 1.0, "record_every": 1, "seed": 3,
                     "engine": engine, **settings},
        "scenarios": [{"scheme": scheme, **SCHEMES[scheme], "modes": ["closed-loop"],
                       "noises": noises}],
        "solvers": [{"name": name} for name in solvers],
    }  # fmt: skip
    return matrices.parse(document, "<test>")


def _run(matrix: matrices.Matrix) -> dict:
    return {output.cell_id: output for job in matrix.jobs() for output in run_job(job)}


@pytest.fixture(scope="module", params=sorted(SCHEMES))
def both(request):
    scheme = request.param
    return scheme, _run(_matrix("reference", scheme)), _run(_matrix("compiled", scheme))


def test_every_cell_runs_compiled(both):
    _, reference, compiled = both
    assert reference.keys() == compiled.keys()
    for output in compiled.values():
        assert output.summary["engine"] == "compiled", output.summary["engine_note"]
        assert output.summary["rollout_us_per_step"] > 0
        assert np.isnan(output.summary["solve_us_median"])  # no per-solve timing
    for output in reference.values():
        assert output.summary["engine"] == "reference"
        assert np.isnan(output.summary["rollout_us_per_step"])


def test_joint_angles_agree_within_1e_10(both):
    _, reference, compiled = both
    for cell, expected in reference.items():
        got = compiled[cell]
        assert list(got.steps["status"]) == list(expected.steps["status"]), cell
        assert len(got.steps) == len(expected.steps) == 1001, cell
        for column in ("q", "dq"):
            a, b = np.stack(expected.steps[column]), np.stack(got.steps[column])
            assert np.abs(a - b).max() <= 1e-10, (cell, column, np.abs(a - b).max())


def test_metrics_agree(both):
    _, reference, compiled = both
    for cell, expected in reference.items():
        got = compiled[cell].steps
        ok = (expected.steps["status"] == "ok").to_numpy()
        for column in ("pos_err", "drift", "residual", "cond_j", "q_violation"):
            a, b = expected.steps[column].to_numpy()[ok], got[column].to_numpy()[ok]
            scale = max(1.0, np.abs(a).max())
            assert np.abs(a - b).max() <= 1e-8 * scale, (cell, column)
        a, b = expected.steps["x_err"].to_numpy()[ok], got["x_err"].to_numpy()[ok]
        assert np.abs(a - b).max() <= 1e-8, cell
        for name in ("steps", "failures", "status"):
            assert compiled[cell].summary[name] == expected.summary[name], (cell, name)


def test_unsupported_cells_run_on_the_reference_engine_and_say_why():
    matrix = _matrix("compiled", "repetitive-motion", noises=[{"kind": "none"}],
                     solvers=("osqp", "ie-rnn"), duration=0.05)  # fmt: skip
    outputs = _run(matrix)
    by_solver = {o.summary["solver"]: o.summary for o in outputs.values()}
    assert by_solver["osqp"]["engine"] == "reference"
    assert "no compiled step" in by_solver["osqp"]["engine_note"]
    assert by_solver["ie-rnn"]["engine"] == "compiled"
    for output in outputs.values():
        assert output.summary["status"] == "ok"


def test_bounded_and_lockstep_cells_say_why():
    document = {
        "name": "why",
        "settings": {"period": 1e-3, "duration": 0.05, "engine": "compiled"},
        "scenarios": [
            {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
             "limits": {"position": 1.0}, "noises": [{"kind": "none"}]},
            {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
             "name": "lock", "modes": ["lockstep"], "noises": [{"kind": "none"}]},
        ],
        "solvers": [{"name": "ie-rnn"}],
    }  # fmt: skip
    notes = {o.summary["mode"]: o.summary for o in _run(matrices.parse(document, "<t>")).values()}
    assert notes["closed-loop"]["engine"] == "reference"
    assert "joint limits" in notes["closed-loop"]["engine_note"]
    assert notes["lockstep"]["engine"] == "reference"
    assert "lockstep" in notes["lockstep"]["engine_note"]


def test_seeds_of_a_job_run_in_one_batch():
    document = {
        "name": "batch",
        "settings": {"period": 1e-3, "duration": 0.05, "engine": "compiled"},
        "scenarios": [{"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
                       "seeds": 30, "noises": [{"kind": "random-gaussian", "scale": 0.1}]}],
        "solvers": [{"name": "ie-rnn"}, {"name": "exact"}],
    }  # fmt: skip
    matrix = matrices.parse(document, "<test>")
    jobs = matrix.jobs()
    assert sorted(len(job.scenarios) for job in jobs) == [5, 5, 25, 25]
    assert {cell.id for job in jobs for cell in job.cells} == {cell.id for cell in matrix.cells}
    outputs = [o for job in jobs[:1] for o in run_job(job)]
    seeds = {o.summary["seed"] for o in outputs}
    assert len(seeds) == 25
    finals = {tuple(np.round(o.steps["q"].iloc[-1], 12)) for o in outputs}
    assert len(finals) == 25  # each seed its own noise
    assert isinstance(jobs[0], Job)


def test_a_seed_batch_shares_one_pair_of_shards_and_resumes_as_one(tmp_path):
    from bench import run_matrix

    document = {
        "name": "shared",
        "settings": {"period": 1e-3, "duration": 0.02, "engine": "compiled"},
        "scenarios": [{"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
                       "seeds": 30, "noises": [{"kind": "random-gaussian", "scale": 0.1}]}],
        "solvers": [{"name": "ie-rnn"}, {"name": "osqp"}],
    }  # fmt: skip
    matrix = matrices.parse(document, "<test>")
    report = run_matrix.run(matrix, tmp_path / "run", executor="serial", progress=None)
    assert report.complete and sorted(report.ran) == sorted(c.id for c in matrix.cells)
    summaries = sorted((tmp_path / "run" / "shards").glob("*.summary.parquet"))
    assert len(summaries) == 2 + 30  # ie-rnn: 2 shared shards (25 + 5 seeds); osqp: its own
    assert set(report.summary["engine"]) == {"compiled", "reference"}
    assert report.engine_notes and all(
        "no compiled step" in n for n in report.engine_notes.values()
    )
    again = run_matrix.run(matrix, tmp_path / "run", executor="serial", progress=None, resume=True)
    assert again.ran == [] and len(again.skipped) == 60
