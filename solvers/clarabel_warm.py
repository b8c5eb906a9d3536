"""Clarabel run persistently: built once, its data updated in place each step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np

from problems.errors import ConfigError
from problems.step import QPStep
from solvers.base import Result
from solvers.profiles import ProfiledSolver
from solvers.sparsity import DensePattern

_ACCEPTED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)


@dataclass
class ClarabelWarm(ProfiledSolver):
    """Clarabel's DefaultSolver built on the first step (J x = b as a zero cone), then
    updated with P (upper triangle), q, A and b each step. An interior-point method does
    not warm start from the previous iterate; what persists is the setup (pattern,
    symbolic factorisation). Presolve and zero-dropping are off so updates are allowed.

    Parameters
    ----------
    profile
        Accuracy profile, see :mod:`solvers.profiles`.
    options
        Further Clarabel settings (attributes of ``DefaultSettings``).
    """

    name = "clarabel"
    kind = "conventional-warm"

    backend = "clarabel"
    distribution = "clarabel"

    def __post_init__(self) -> None:
        super().__post_init__()
        self._solver = None

    def reset(self, step0: QPStep, y0: Any = None) -> None:
        super().reset(step0)
        config = clarabel.DefaultSettings()
        for key, value in self._settings.items():
            if not hasattr(config, key):
                raise ConfigError(f"clarabel has no setting {key!r}")
            setattr(config, key, value)
        config.verbose = False
        config.presolve_enable = False
        config.input_sparse_dropzeros = False
        self._cost = DensePattern(step0.n, step0.n, upper=True)
        self._constraint = DensePattern(step0.m, step0.n)
        self._solver = clarabel.DefaultSolver(
            self._cost.matrix(step0.Q), np.array(step0.p), self._constraint.matrix(step0.J),
            np.array(step0.b), [clarabel.ZeroConeT(step0.m)], config,
        )  # fmt: skip

    def prepare(self, step: QPStep) -> Any:
        return (
            self._cost.values(step.Q),
            np.array(step.p),
            self._constraint.values(step.J),
            np.array(step.b),
        )

    def _solve(self, step: QPStep, h: float, prepared: Any) -> Result:
        if self._solver is None:
            return Result.failure(step, "clarabel: reset() was not called before solve()")
        px, q, ax, b = prepared
        self._solver.update(P=px, q=q, A=ax, b=b)
        solution = self._solver.solve()
        if solution.status not in _ACCEPTED:
            return Result.failure(step, f"clarabel: {solution.status}")
        inaccurate = solution.status != clarabel.SolverStatus.Solved
        return Result(
            np.array(solution.x), np.array(solution.z), "ok", iterations=int(solution.iterations),
            solve_s=float(solution.solve_time),
            message=f"clarabel: {solution.status}" if inaccurate else "",
        )  # fmt: skip
