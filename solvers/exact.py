"""The exact solver: a dense KKT solve, the reference of every accuracy figure."""

from __future__ import annotations

from operator import attrgetter
from typing import Any

import numpy as np

from problems.step import QPStep
from solvers.base import Result, Solver, package_version

_KKT_PARTS = attrgetter("Q", "J", "p", "b")


class ExactKKT(Solver):
    """Solves A Y = Z with LAPACK (:meth:`QPStep.exact`, the reference of every accuracy
    figure, rank check included); stateless, ignores h."""

    name = "exact"
    kind = "conventional-cold"

    @property
    def version(self) -> str:
        return package_version("numba")

    def _solve(self, step: QPStep, h: float, prepared: Any) -> Result:
        # Computed anew: step.exact() may already be cached by the harness's reference.
        x, lam = step.solve_exact()  # a SingularStepError becomes a "failed" result
        return Result(x, lam, "ok")

    def solve_batch(self, steps: list[QPStep]) -> tuple[np.ndarray, np.ndarray]:
        """Solve many steps of one size at once (one batched LAPACK call), for lockstep
        cells whose states do not depend on this solver: (x (N, n), lam (N, m))."""
        n = steps[0].n
        q_mats, jacobians, p_vecs, b_vecs = zip(*map(_KKT_PARTS, steps), strict=True)
        jac = np.array(jacobians)
        a = np.zeros((len(steps), n + jac.shape[1], n + jac.shape[1]))
        a[:, :n, :n] = np.array(q_mats)
        a[:, n:, :n], a[:, :n, n:] = jac, jac.transpose(0, 2, 1)
        z = np.concatenate([-np.array(p_vecs), np.array(b_vecs)], axis=1)
        y = np.linalg.solve(a, z[..., None])[..., 0]
        return y[:, :n], y[:, n:]
