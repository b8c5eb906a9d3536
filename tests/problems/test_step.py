"""QPStep: KKT assembly, the exact solve, residuals and the singular case."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from problems.errors import SingularStepError
from problems.step import QPStep


def random_step(
    rng: np.random.Generator, n: int = 6, m: int = 3, rank: int | None = None
) -> QPStep:
    """A random well-posed step: Q symmetric positive definite, J of full row rank
    (or of the given rank)."""
    root = rng.standard_normal((n, n))
    jac = rng.standard_normal((m, n))
    if rank is not None:
        u, s, vt = np.linalg.svd(jac, full_matrices=False)
        s[rank:] = 0.0
        jac = (u * s) @ vt

    def sym(a):
        return (a + a.T) / 2

    return QPStep(
        t=0.5,
        Q=root @ root.T + n * np.eye(n),
        p=rng.standard_normal(n),
        J=jac,
        b=rng.standard_normal(m),
        dQ=sym(rng.standard_normal((n, n))),
        dp=rng.standard_normal(n),
        dJ=rng.standard_normal((m, n)),
        db=rng.standard_normal(m),
    )


def test_exact_solves_the_kkt_equations(rng):
    for _ in range(50):
        step = random_step(rng, n=int(rng.integers(2, 9)), m=int(rng.integers(1, 3)))
        x, lam = step.exact()
        primal, dual = step.residuals(x, lam)
        assert primal < 1e-10 and dual < 1e-10
        assert step.kkt_residual(x, lam) < 1e-10


def test_kkt_blocks(rng):
    step = random_step(rng)
    a, z = step.kkt()
    np.testing.assert_array_equal(a[:6, :6], step.Q)
    np.testing.assert_array_equal(a[:6, 6:], step.J.T)
    np.testing.assert_array_equal(a[6:, :6], step.J)
    np.testing.assert_array_equal(a[6:, 6:], 0)
    np.testing.assert_array_equal(z, np.concatenate([-step.p, step.b]))
    da, dz = step.kkt_rate()
    np.testing.assert_array_equal(da[:6, :6], step.dQ)
    np.testing.assert_array_equal(da[6:, :6], step.dJ)
    np.testing.assert_array_equal(dz, np.concatenate([-step.dp, step.db]))


def test_exact_minimises_the_cost_on_the_constraint(rng):
    step = random_step(rng)
    x, _ = step.exact()
    # Any feasible perturbation (in the null space of J) raises the cost.
    null = np.linalg.svd(step.J)[2][step.m :]
    cost = lambda v: 0.5 * v @ step.Q @ v + step.p @ v  # noqa: E731
    for direction in null:
        assert cost(x + 1e-3 * direction) > cost(x)


def test_rank_deficient_constraint_is_a_clear_error(rng):
    step = random_step(rng, rank=2)
    with pytest.raises(SingularStepError, match="rank deficient"):
        step.exact()


def test_arrays_are_read_only_and_shapes_checked(rng):
    step = random_step(rng)
    with pytest.raises(ValueError, match="read-only"):
        step.p[0] = 1.0
    with pytest.raises(ValueError, match=r"QPStep.b: expected an array of shape \(3,\)"):
        dataclasses.replace(step, b=np.zeros(2))


def test_replace_gives_fresh_solution(rng):
    step = random_step(rng)
    x, _ = step.exact()
    moved = dataclasses.replace(step, p=step.p + 1.0)
    assert not np.allclose(moved.exact()[0], x)
