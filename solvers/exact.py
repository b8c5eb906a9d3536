"""The exact solver: a dense KKT solve, the reference of every accuracy figure."""

from __future__ import annotations

from typing import Any

import numpy as np

from problems.step import QPStep, kkt_solve_stacked, stacked_parts
from solvers.base import Result, Solver, package_version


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
        y = kkt_solve_stacked(*stacked_parts(steps))
        n = steps[0].n
        return y[:, :n], y[:, n:]
