"""The solver interface every backend implements, and its Result.

A harness drives a solver like this (only ``solve`` belongs inside a timer)::

    solver.reset(step0)                  # once per task
    for step in steps:
        prepared = solver.prepare(step)  # conversion to the backend's format: untimed
        result = solver.solve(step, h, prepared)   # timed
        result = result.checked(step)    # shape/finiteness checks: untimed
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any, ClassVar

import numpy as np

from problems.errors import InfeasibleStepError
from problems.step import QPStep
from solvers.kernels import all_finite

#: Result statuses. "infeasible": a bounded step has no x with J x = b inside its bounds
#: (the backend reported it, or the checks of :mod:`problems.bounded` found it); its
#: message gives the reason. Unbounded steps never get it: a backend's infeasibility
#: report there (J x = b inconsistent at a singular pose) is "failed", as before bounds.
STATUSES = ("ok", "failed", "diverged", "timeout", "infeasible")

#: The default of ``Solver.solve``'s ``prepared``: distinct from a prepare() that
#: returned None, so that such a step is not prepared a second time inside a timer.
NOT_PREPARED = object()

#: Solver kinds, as listed by ``ndqp list solvers``.
KINDS = ("neural", "conventional-cold", "conventional-warm")


def package_version(distribution: str) -> str:
    """Installed version of a distribution, or "" when it is not installed."""
    try:
        return version(distribution)
    except PackageNotFoundError:
        return ""


@dataclass(slots=True)
class Result:
    """What a solver returns for one step.

    Attributes
    ----------
    x
        Primal solution (n,): joint velocities [rad/s] or accelerations [rad/s^2].
    lam
        Multipliers of J x = b (m,), with the sign of the KKT system
        Q x + p + J' lam = 0 (on a bounded step Q x + p + J' lam + mu = 0).
    status
        One of :data:`STATUSES`.
    iterations
        Iterations (or integration sub-steps) where known, else None.
    setup_s, solve_s
        The solver's own report of its setup and solve time [s], where it gives one.
    message
        Why the status is not "ok", or a warning.
    mu
        Multipliers of the bounds lb <= x <= ub (n,) as one signed vector,
        mu = mu_upper - mu_lower (positive where x is held at ub, negative where at lb,
        0 where no bound is active; :mod:`problems.bounded`), from solvers that report
        them on a bounded step; None otherwise (unbounded steps, the equality-only and
        LVI neural solvers, and backends that give no bound multipliers). The NCP neural
        solvers (``z-rnn-ncp``, ``ie-rnn-ncp``) report their multiplier states
        mu_u - mu_l on every step (zeros where a step has no bounds).
    """

    x: np.ndarray
    lam: np.ndarray
    status: str = "ok"
    iterations: int | None = None
    setup_s: float | None = None
    solve_s: float | None = None
    message: str = ""
    mu: np.ndarray | None = None

    @classmethod
    def failure(cls, step: QPStep, message: str, status: str = "failed") -> Result:
        """A result without a usable solution (x and lam are NaN)."""
        return cls(np.full(step.n, np.nan), np.full(step.m, np.nan), status, message=message)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def residuals(self, step: QPStep) -> tuple[float, float]:
        """Primal ||J x - b|| and dual ||Q x + p + J' lam|| residuals on ``step``."""
        return step.residuals(self.x, self.lam)

    def kkt_residual(self, step: QPStep) -> float:
        """||A Y - Z|| on ``step`` (the paper's residual error)."""
        return step.kkt_residual(self.x, self.lam)

    def checked(self, step: QPStep) -> Result:
        """This result, or a failure if x or lam have the wrong shape or are not finite."""
        if self.status not in STATUSES:
            return Result.failure(step, f"unknown status {self.status!r}")
        if self.status != "ok":
            return self
        x, lam = np.asarray(self.x), np.asarray(self.lam)
        if x.shape != (step.n,) or lam.shape != (step.m,):
            return Result.failure(
                step,
                f"wrong shapes: x {x.shape}, lam {lam.shape}; expected ({step.n},), ({step.m},)",
            )
        if not (all_finite(x) and all_finite(lam)):
            return Result.failure(step, "non-finite solution", status="diverged")
        if self.mu is not None:
            mu = np.asarray(self.mu)
            if mu.shape != (step.n,):
                return Result.failure(step, f"wrong shape: mu {mu.shape}; expected ({step.n},)")
            if not all_finite(mu):
                return Result.failure(step, "non-finite bound multipliers", status="diverged")
        return self


@dataclass
class Solver(ABC):
    """Base class of all solvers.

    Subclasses set ``name`` and ``kind`` and implement :meth:`_solve`; they may
    override :meth:`reset` (state) and :meth:`prepare` (untimed conversion).
    """

    name: ClassVar[str] = ""
    kind: ClassVar[str] = ""
    _n: int = field(default=0, init=False, repr=False)
    _m: int = field(default=0, init=False, repr=False)

    def params(self) -> dict[str, Any]:
        """The solver's parameters, for result tables."""
        return {}

    @property
    def version(self) -> str:
        """Version of the package doing the work."""
        return ""

    def reset(self, step0: QPStep, y0: Any = None) -> None:
        """Start a new task whose first step is ``step0``.

        ``y0`` is the initial [x; lam] of solvers with a state: None for the solver's
        default, ``"exact"`` for the exact solution of ``step0``, or an array (n+m,).
        """
        self._n, self._m = step0.n, step0.m

    def prepare(self, step: QPStep) -> Any:
        """Convert ``step`` to the backend's input format (outside any timer)."""
        return None

    def compiled_step(self) -> tuple[int, np.ndarray] | None:
        """This solver's allocation-free compiled step for the compiled engine, a
        :class:`solvers.compiled.CompiledStep` (code, params), or None when it has none
        (the default: the engine runs such a solver on the reference loop)."""
        return None

    def solve(self, step: QPStep, h: float, prepared: Any = NOT_PREPARED) -> Result:
        """Solve ``step``; a neural solver also advances its dynamics by h [s].

        ``prepared``: what :meth:`prepare` returned for this step (a harness prepares
        outside its timer); when not given, the step is prepared here.
        Never raises for a solver failure: an InfeasibleStepError becomes an
        "infeasible" Result, any other exception or a None from the backend a "failed"
        one, each carrying the reason.
        """
        try:
            if prepared is NOT_PREPARED:
                prepared = self.prepare(step)
            result = self._solve(step, h, prepared)
        except InfeasibleStepError as exc:  # a property of the step, not of the solver
            return Result.failure(step, str(exc), status="infeasible")
        except Exception as exc:  # the backend's failure is data, not a crash
            return Result.failure(step, f"{type(exc).__name__}: {exc}")
        if result is None:
            return Result.failure(step, f"{self.name} returned no result")
        return result

    @abstractmethod
    def _solve(self, step: QPStep, h: float, prepared: Any) -> Result:
        """Backend-specific solve."""
