"""The exact solver: a dense KKT solve, the reference of every accuracy figure; on a
bounded step the verified active-set reference of :mod:`problems.bounded`."""

from __future__ import annotations

from typing import Any

from problems.step import QPStep
from solvers.base import Result, Solver, package_version


class ExactKKT(Solver):
    """Solves A Y = Z with LAPACK (:meth:`QPStep.solve_exact`, the reference of every
    accuracy figure, rank check included); stateless, ignores h.

    On a bounded step it returns the active-set reference instead, not a dense KKT solve
    of the whole step: :func:`problems.bounded.bounded_solution` (a compiled primal-dual
    active-set solve, with ProxQP's active set polished by dense KKT solves as its
    fallback, verified by the KKT conditions), with its bound multipliers in
    ``Result.mu`` and its KKT solves in ``iterations``. An infeasible step gives status
    "infeasible" (:meth:`Solver.solve`).
    """

    name = "exact"
    kind = "conventional-cold"

    @property
    def version(self) -> str:
        return package_version("numba")

    def compiled_step(self) -> tuple[int, Any] | None:
        """The compiled step (:class:`solvers.compiled.CompiledStep`) of unbounded steps:
        code EXACT, params [RANK_TOLERANCE], the rank-checked KKT solve of :meth:`_solve`;
        None for a subclass that solves, resets or prepares in its own way."""
        import numpy as np

        from problems.kkt import RANK_TOLERANCE
        from solvers import compiled

        cls = type(self)
        own = ("_solve", "solve", "reset", "prepare")
        if any(getattr(cls, name) is not getattr(ExactKKT, name) for name in own):
            return None
        return compiled.CompiledStep(compiled.EXACT, np.array([RANK_TOLERANCE]))

    def _solve(self, step: QPStep, h: float, prepared: Any) -> Result:
        if step.bounded:
            from problems.bounded import bounded_solution  # imports ProxQP: bounded only

            solution = bounded_solution(step)  # InfeasibleStepError: status "infeasible"
            return Result(
                solution.x, solution.lam, "ok", iterations=solution.iterations, mu=solution.mu
            )
        # Computed anew: step.exact() may already be cached by the harness's reference.
        x, lam = step.solve_exact()  # a SingularStepError becomes a "failed" result
        return Result(x, lam, "ok")
