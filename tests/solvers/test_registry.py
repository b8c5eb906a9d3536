"""The solver registry and the contract every available solver keeps."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import solvers
from problems import synthetic
from problems.errors import ConfigError
from solvers import SolverInfo, base


def test_available_is_a_subset_of_names():
    assert set(solvers.available()) <= set(solvers.names())
    assert {"z-rnn", "ie-rnn", "vp-ie-rnn", "exact"} <= set(solvers.available())


def test_every_row_has_a_kind_and_a_version():
    for row in solvers.info():
        assert row.kind in base.KINDS
        if row.available:
            assert row.version, row.name


def test_unknown_solver_lists_the_valid_names():
    with pytest.raises(ConfigError, match=r"unknown solver 'gurobi'; valid names: .*ie-rnn.*osqp"):
        solvers.load("gurobi")


def test_uninstalled_solver_names_its_extra(monkeypatch):
    row = SolverInfo("qpsolvers:fake", "conventional-cold", "fakeqp", "qp", "a fake", "not found")
    monkeypatch.setitem(solvers._INFO, row.name, row)
    with pytest.raises(ConfigError, match=r"not installed here .*pip install 'ndqp-bench\[qp\]'"):
        solvers.load("qpsolvers:fake")
    assert "qpsolvers:fake" not in solvers.available()


def test_bad_profile():
    with pytest.raises(ConfigError, match="valid profiles: default, high"):
        solvers.load("osqp", profile="extreme")


@pytest.mark.parametrize("name", solvers.available())
def test_contract_of_every_available_solver(name):
    """reset, prepare and solve give ok Results of the right shapes on a sequence."""
    problem = synthetic.load("zhang-li")
    steps = [problem.pose(1e-3 * k) for k in range(20)]
    solver = solvers.load(name)
    assert solver.name == name and solver.kind in base.KINDS
    solver.reset(steps[0], y0="exact")
    for step in steps:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = solver.solve(step, 1e-3, solver.prepare(step)).checked(step)
        assert result.ok, result.message
        assert result.x.shape == (2,) and result.lam.shape == (1,)
        assert result.kkt_residual(step) < 0.1
    assert isinstance(solver.params(), dict)


def test_a_raising_backend_becomes_a_failed_result():
    class Broken(base.Solver):
        name = "broken"
        kind = "conventional-cold"

        def _solve(self, step, h, prepared):
            raise RuntimeError("backend exploded")

    step = synthetic.load("zhang-li").pose(0.0)
    result = Broken().solve(step, 1e-3)
    assert result.status == "failed" and "backend exploded" in result.message
    assert np.all(np.isnan(result.x))


def test_a_step_prepared_outside_the_timer_is_not_prepared_again():
    """A prepare() that returns None is not called a second time inside solve (where a
    harness times it)."""

    class Counting(base.Solver):
        name = "counting"
        kind = "conventional-cold"
        calls = 0

        def prepare(self, step):
            Counting.calls += 1
            return None

        def _solve(self, step, h, prepared):
            return base.Result(np.zeros(step.n), np.zeros(step.m))

    step, solver = synthetic.load("zhang-li").pose(0.0), Counting()
    assert solver.solve(step, 1e-3, solver.prepare(step)).ok and Counting.calls == 1
    assert solver.solve(step, 1e-3).ok and Counting.calls == 2  # not given: prepared here


def test_checked_catches_wrong_shapes_and_nans():
    step = synthetic.load("zhang-li").pose(0.0)
    assert base.Result(np.zeros(3), np.zeros(1)).checked(step).status == "failed"
    assert base.Result(np.array([np.nan, 0.0]), np.zeros(1)).checked(step).status == "diverged"
    assert base.Result(np.zeros(2), np.zeros(1)).checked(step).ok


def test_a_ctrl_c_caught_by_osqp_is_passed_on():
    import osqp

    from solvers.osqp_warm import raise_if_interrupted

    with pytest.raises(KeyboardInterrupt):
        raise_if_interrupted(osqp.SolverStatus.OSQP_SIGINT)
    raise_if_interrupted(osqp.SolverStatus.OSQP_SOLVED)  # any other status: nothing
    raise_if_interrupted(None)
