"""The step loops' bookkeeping done after the loop (issue 18): the accelerations of the
velocity-level steps computed at once, bit for bit what the loop computed step by step;
and the cyclic garbage collector paused only while a cell runs."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from bench import job as job_module
from bench import matrix as matrices
from bench.job import _accelerations, run_job
from tests.bench import faulty


def test_accelerations_are_the_loops_arithmetic(rng):
    h = 1e-3
    dqs = [rng.standard_normal(6) * 10.0 ** rng.integers(-6, 3) for _ in range(50)]
    last = rng.standard_normal(6)
    one_by_one = [(b - a) / h for a, b in zip(dqs, [*dqs[1:], last], strict=True)]
    np.testing.assert_array_equal(_accelerations(dqs, last, h), one_by_one)
    ended = _accelerations(dqs, None, h)  # the cell ended on a failure: NaN there
    np.testing.assert_array_equal(ended[:-1], one_by_one[:-1])
    assert len(ended) == len(dqs) and np.isnan(ended[-1]).all()
    assert len(_accelerations(dqs[:1], None, h)) == 1


def _cells(mode, solvers, scheme="repetitive-motion", robot="jaco2", path="starfish"):
    document = {
        "settings": {"duration": 0.05, "warmup_steps": 0, "record_every": 1},
        "scenarios": [{"scheme": scheme, "robot": robot, "path": path, "modes": [mode],
                       "noises": [{"kind": "harmonic", "scale": 1.5}]}],
        "solvers": [{"name": n} for n in solvers],
    }  # fmt: skip
    return [out for job in matrices.parse(document, "<test>").jobs() for out in run_job(job)]


@pytest.fixture
def faulty_solvers():
    faulty.install()
    yield
    faulty.uninstall()


@pytest.mark.parametrize("mode", ["closed-loop", "lockstep"])
@pytest.mark.parametrize(
    ("scheme", "robot", "path"),
    [("repetitive-motion", "jaco2", "starfish"), ("hybrid-torque", "jaco2-exp2", "butterfly")],
)
def test_every_steps_acceleration_is_its_velocitys_difference(
    mode, scheme, robot, path, faulty_solvers
):
    for out in _cells(mode, ["exact", "test:raises"], scheme, robot, path):
        table = out.steps
        dq, ddq = np.array(list(table["dq"])), np.array(list(table["ddq"]))
        h = float(table["t"].iloc[1] - table["t"].iloc[0])
        np.testing.assert_array_equal(ddq[:-1], (dq[1:] - dq[:-1]) / h)
        if out.summary["failures"] and mode == "closed-loop":
            assert np.isnan(ddq[-1]).all()  # no velocity after the failed step


def test_the_collector_is_paused_in_a_cell_only(monkeypatch):
    seen = []
    original = job_module.Recorder.add

    def add(self, result, elapsed):
        seen.append(gc.isenabled())
        original(self, result, elapsed)

    monkeypatch.setattr(job_module.Recorder, "add", add)
    assert gc.isenabled()
    _cells("closed-loop", ["exact"])
    assert seen and not any(seen)
    assert gc.isenabled()
