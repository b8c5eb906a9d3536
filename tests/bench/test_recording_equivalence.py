"""The cell's metrics and table as bench.recording makes them now (gathered from the step
buffers, compiled residuals, cond_j at the recorded rows only, the table built in its
dtypes) equal, bit for bit, what the batched numpy formulas they replaced made of the
same real cells (the reference below is that code, kept verbatim in spirit)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench import matrix as matrices
from bench import metrics, recording, schema
from bench.job import run_job
from problems.errors import SingularStepError
from problems.step import RANK_TOLERANCE, kkt_solve_stacked, stacked_parts
from tests.bench import faulty

# -- the reference: the formulas before issue 18 ----------------------------------------


def _old_exact_solutions(steps, Q, p, J, b, singular):
    n = Q.shape[1]
    regular = singular[:, -1] > RANK_TOLERANCE * np.maximum(singular[:, 0], 1.0)
    out = np.full((len(steps), n), np.nan)
    bounded = np.array([step.bounded for step in steps], dtype=bool)
    for k in np.flatnonzero(bounded & regular):
        try:
            out[k] = steps[k].exact()[0]
        except SingularStepError:
            pass
    regular &= ~bounded
    if regular.any():
        out[regular] = kkt_solve_stacked(Q[regular], p[regular], J[regular], b[regular])[:, :n]
    return out


def _old_accuracy(steps, x, lam, ok, x_star=None):
    Q, p, J, b = stacked_parts(steps)
    singular = metrics.singular_values(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(singular[:, -1] > 0, singular[:, 0] / singular[:, -1], np.inf)
    if x_star is None:
        x_star = _old_exact_solutions(steps, Q, p, J, b, singular)
    x, lam = np.where(ok[:, None], x, np.nan), np.where(ok[:, None], lam, np.nan)
    primal = np.linalg.norm(np.einsum("kij,kj->ki", J, x) - b, axis=1)
    dual_vector = np.einsum("kij,kj->ki", Q, x) + p + np.einsum("kji,kj->ki", J, lam)
    dual = np.linalg.norm(dual_vector, axis=1)
    return {
        "cond_j": cond, "primal_res": primal, "dual_res": dual,
        "residual": np.hypot(primal, dual), "x_err": np.linalg.norm(x - x_star, axis=1),
        "x_star": x_star,
    }  # fmt: skip


def _old_output(recorder, clean, columns, x_star=None):
    scenario, results = recorder.cell.scenario, recorder.results
    count = len(results)
    status = np.array([r.status for r in results], dtype=object)
    ok = status == "ok"
    x = np.array([r.x for r in results], dtype=float).reshape(count, -1)
    lam = np.array([r.lam for r in results], dtype=float).reshape(count, -1)
    values = {name: column[:count] for name, column in columns.items()}
    star = None if x_star is None else x_star[:count]
    values.update(_old_accuracy(clean[:count], x, lam, ok, star))
    values.update(metrics.bounds(clean[:count], x, ok, values["x_star"]))
    values.update(
        solve_s=np.array(recorder.elapsed, dtype=float), status=status,
        message=np.array([r.message for r in results], dtype=object),
        backend_solve_s=np.array([r.solve_s for r in results], dtype=float),
        iterations=np.array([r.iterations for r in results], dtype=float),
        x=np.where(ok[:, None], x, np.nan),
    )  # fmt: skip
    summary = recording._summarise(values, count, ok)
    summary.update(**recorder.keys)
    keep = np.asarray(values["step"]) % scenario.record_every == 0
    keep[-1] = True
    keep |= ~ok
    rows = np.flatnonzero(keep)
    lists = {c.name for c in schema.STEP_COLUMNS if c.dtype == "list"}
    data = {}
    for name in [c.name for c in schema.STEP_COLUMNS if c.name not in schema.KEY_NAMES]:
        column = values.get(name)
        if column is None:
            data[name] = np.full(len(rows), np.nan)
        elif isinstance(column, list):
            data[name] = [column[k] for k in rows]
        elif name in lists:
            data[name] = list(column[rows])
        else:
            data[name] = column[rows]
    for name, value in recorder.keys.items():
        data[name] = np.full(len(rows), value, dtype=object if isinstance(value, str) else None)
    return schema.conform(pd.DataFrame(data), schema.STEP_COLUMNS), summary


# -- real cells -----------------------------------------------------------------------


def _jobs(scheme, robot, path, modes, solvers, noise, duration=0.3, **scenario):
    document = {
        "settings": {"duration": duration, "warmup_steps": 0, "record_every": 7},
        "scenarios": [{"scheme": scheme, "robot": robot, "path": path, "modes": modes,
                       "noises": [noise], **scenario}],
        "solvers": [{"name": n} for n in solvers],
    }  # fmt: skip
    return matrices.parse(document, "<test>").jobs()


HARMONIC = {"kind": "harmonic", "scale": 1.5}
CASES = {
    "repetitive-motion closed loop": (
        "repetitive-motion", "jaco2", "starfish", ["closed-loop"],
        ["ie-rnn", "z-rnn", "exact", "osqp"], HARMONIC, {},
    ),
    "hybrid-torque closed loop": (
        "hybrid-torque", "jaco2-exp2", "butterfly", ["closed-loop"],
        ["ie-rnn", "exact", "proxqp"], HARMONIC, {},
    ),
    "lockstep, both schemes' first": (
        "repetitive-motion", "jaco2", "starfish", ["lockstep"],
        ["exact", "ie-rnn", "clarabel"], {"kind": "random-gaussian", "channel": "value"}, {},
    ),
    "hybrid-torque lockstep": (
        "hybrid-torque", "jaco2-exp2", "butterfly", ["lockstep"], ["exact", "z-rnn"], HARMONIC, {},
    ),
    "bounded steps": (
        "repetitive-motion", "jaco2", "starfish", ["closed-loop", "lockstep"],
        ["exact", "osqp", "z-rnn"], HARMONIC, {"limits": {"position": 0.62}},
    ),
    "relaxed steps (no layout buffers)": (
        "repetitive-motion", "jaco2", "starfish", ["closed-loop"],
        ["exact", "ie-rnn"], HARMONIC, {"path_size": 0.01, "limits": {"relax": 1e4}},
    ),
    "state noise": (
        "hybrid-torque", "jaco2-exp2", "butterfly", ["closed-loop"], ["exact"],
        {"kind": "random-gaussian", "scale": 1e-3, "channel": "state"}, {},
    ),
    "failures": (
        "repetitive-motion", "jaco2", "starfish", ["closed-loop", "lockstep"],
        ["test:raises", "test:nan", "exact"], HARMONIC, {},
    ),
}  # fmt: skip


def _summaries_equal(new, old):
    assert set(old) <= set(new)  # run_job adds the engine's columns after
    for name, value in old.items():
        got = new[name]
        if isinstance(value, float) and math.isnan(value):
            assert isinstance(got, float) and math.isnan(got), name
        else:
            assert got == value and type(got) is type(value), (name, got, value)


@pytest.fixture
def faulty_solvers():
    faulty.install()
    yield
    faulty.uninstall()


@pytest.mark.parametrize("case", list(CASES))
def test_metrics_and_table_are_the_old_formulas_bit_for_bit(case, monkeypatch, faulty_solvers):
    scheme, robot, path, modes, solvers, noise, extra = CASES[case]
    seen = []
    original = recording.Recorder.output

    def spy(self, clean, columns, x_star=None):
        out = original(self, clean, columns, x_star)
        seen.append((out, _old_output(self, clean, columns, x_star)))
        return out

    monkeypatch.setattr(recording.Recorder, "output", spy)
    for job in _jobs(scheme, robot, path, modes, solvers, noise, **extra):
        run_job(job)
    assert len(seen) >= len(solvers)
    for out, (frame, summary) in seen:
        pd.testing.assert_frame_equal(out.steps, frame, check_exact=True)
        _summaries_equal(out.summary, summary)
    if case == "failures":
        assert any(out.summary["failures"] for out, _ in seen)


def test_the_table_is_what_conform_makes_of_it():
    (job,) = _jobs("repetitive-motion", "jaco2", "starfish", ["closed-loop"], ["exact"], HARMONIC)
    (out,) = run_job(job)
    pd.testing.assert_frame_equal(
        out.steps, schema.conform(out.steps, schema.STEP_COLUMNS), check_exact=True
    )


@pytest.mark.parametrize(("n", "m"), [(6, 3), (7, 3), (9, 3), (12, 3), (51, 3)])
def test_the_compiled_residuals_agree_with_numpy_here(n, m):
    """On this machine numpy sums as the kernel does (else the metrics fall back to
    numpy, still correct, only slower)."""
    assert metrics.compiled_agrees(n, m)
