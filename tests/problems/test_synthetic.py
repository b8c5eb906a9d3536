"""The synthetic zhang-li problem: its definition and analytic rates."""

from __future__ import annotations

import numpy as np
import pytest

from problems import synthetic
from problems.errors import ConfigError
from tests.conftest import central_difference


def test_definition():
    step = synthetic.load("zhang-li").pose(0.0)
    np.testing.assert_allclose(step.Q, [[2.0, 1.0], [1.0, 2.5]])
    np.testing.assert_allclose(step.p, [0.0, 1.0])
    np.testing.assert_allclose(step.J, [[0.0, 1.0]])
    np.testing.assert_allclose(step.b, [1.0])
    assert (step.n, step.m) == (2, 1)


@pytest.mark.parametrize("t", np.linspace(0.0, 10.0, 7))
def test_rates_against_finite_differences(t):
    problem = synthetic.load("zhang-li")
    step = problem.pose(t)
    for value, rate in (("Q", "dQ"), ("p", "dp"), ("J", "dJ"), ("b", "db")):
        numeric = central_difference(lambda s, v=value: getattr(problem.pose(s), v), t)
        np.testing.assert_allclose(getattr(step, rate), numeric, atol=1e-8, err_msg=rate)


def test_well_posed_at_all_times():
    problem = synthetic.load("zhang-li")
    for t in np.linspace(0, 20, 101):
        step = problem.pose(t)
        assert np.linalg.eigvalsh(step.Q).min() > 0
        x, lam = step.exact()
        assert max(step.residuals(x, lam)) < 1e-12


def test_unknown_problem():
    with pytest.raises(ConfigError, match="valid names: zhang-li"):
        synthetic.load("rosenbrock")
