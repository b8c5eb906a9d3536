"""QPStep: one time step's QP and its time derivatives.

    minimize 1/2 x'Q x + p'x   subject to   J x = b,   lb <= x <= ub

(lb = -inf, ub = +inf unless a scheme poses joint limits: docs/model.md section 11).

KKT system A Y = Z with A = [[Q, J'], [J, 0]], Y = [x; lam], Z = [-p; b], and its rates
dA = [[dQ, dJ'], [dJ, 0]], dZ = [-dp; db] (docs/model.md section 1).

A step is made in one of two ways: the checked constructor ``QPStep(...)``, or the one
trusted constructor :meth:`QPStep.trusted`, which schemes reach through
:class:`problems.layout.StepLayout` (buffers filled by compiled kernels, whose layout is
defined there only) and noise through :meth:`QPStep.with_noise` (a trusted step's
fields with two arrays replaced: what ``trusted`` would make of them, made directly).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from numbers import Real

import numpy as np

from problems.kkt import (
    RANK_TOLERANCE,
    data_defect,
    exact_solution,
    kkt_matrix,
    kkt_solve_stacked,
    singular_values_of,
    stacked,
    stacked_parts,
)

__all__ = [
    "CHECK_STEPS",
    "RANK_TOLERANCE",
    "QPStep",
    "exact_solution",
    "kkt_matrix",
    "kkt_solve_stacked",
    "stacked",
    "stacked_parts",
]

#: Largest |Q - Q'| (and |dQ - dQ'|) a step may have, relative to max(1, max |Q|).
SYMMETRY_TOLERANCE = 1e-10


def _env_flag(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() not in ("", "0", "false", "no", "off")


#: Whether :meth:`QPStep.trusted` checks every step as the constructor does (and that its
#: arrays are read-only). From the environment variable NDQP_CHECK_STEPS=1, read once at
#: import so that it costs one flag test per step when off; worker processes read it when
#: they import this module. Tests may set it directly.
CHECK_STEPS: bool = _env_flag("NDQP_CHECK_STEPS")

_ARRAYS = ("Q", "p", "J", "b", "dQ", "dp", "dJ", "db")
_BOUNDS = ("lb", "ub", "dlb", "dub")
_FLOAT = np.dtype(float)
_UNBOUNDED: dict[int, tuple[np.ndarray, ...]] = {}


def unbounded(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lb, ub, dlb, dub) of n unbounded variables: -inf, +inf and zero rates, frozen and
    shared by every step of that size."""
    if n not in _UNBOUNDED:
        arrays = (np.full(n, -np.inf), np.full(n, np.inf), np.zeros(n), np.zeros(n))
        _UNBOUNDED[n] = _frozen(*arrays)
    return _UNBOUNDED[n]


@dataclass(frozen=True, eq=False)
class QPStep:
    """The QP posed at time ``t`` with its rates (what every solver receives).

    Two ways in: ``QPStep(...)`` checks its arguments (see :meth:`check`) and freezes the
    arrays; :meth:`trusted` (through :class:`StepLayout` for schemes, :meth:`with_noise`
    for noise) takes arrays that are right and frozen already, unchecked on the hot path.
    With the environment variable ``NDQP_CHECK_STEPS=1`` (:data:`CHECK_STEPS`) the trusted
    path runs :meth:`check` on every step too.

    Attributes
    ----------
    t
        Time [s].
    Q, p
        Cost Hessian (n, n), symmetric, and linear term (n,).
    J, b
        Equality constraint matrix (m, n) and right-hand side (m,).
    dQ, dp, dJ, db
        Time derivatives of Q, p, J, b [per s].
    lb, ub
        Bounds of x (n,), -inf / +inf where a variable is unbounded (the default: every
        variable unbounded). lb > ub in some entry makes the step infeasible.
    dlb, dub
        Their time derivatives (n,) [per s]: the rate of the active branch where a bound
        is a min or max of several terms; 0 where unbounded.
    finite_difference
        Names of the rate terms that were obtained by finite differences rather than
        analytically (empty when every rate is analytic).
    noise
        Description of the noise applied to this step ("" when noise free).
    """

    t: float
    Q: np.ndarray
    p: np.ndarray
    J: np.ndarray
    b: np.ndarray
    dQ: np.ndarray
    dp: np.ndarray
    dJ: np.ndarray
    db: np.ndarray
    finite_difference: tuple[str, ...] = ()
    noise: str = ""
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    dlb: np.ndarray | None = None
    dub: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = _size(self.Q, "Q", 0)
        for name, default in zip(_BOUNDS, unbounded(n), strict=True):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        self._check_values()
        # Steps are shared by every solver: freeze the arrays so none can alter them.
        for name in _ARRAYS + _BOUNDS:
            getattr(self, name).setflags(write=False)

    @classmethod
    def trusted(
        cls,
        t: float,
        Q: np.ndarray,
        p: np.ndarray,
        J: np.ndarray,
        b: np.ndarray,
        dQ: np.ndarray,
        dp: np.ndarray,
        dJ: np.ndarray,
        db: np.ndarray,
        finite_difference: tuple[str, ...] = (),
        noise: str = "",
        exact: tuple[np.ndarray, np.ndarray] | None = None,
        bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
        layout: tuple | None = None,
    ) -> QPStep:
        """The one trusted constructor: the arrays must pass :meth:`check` (right shapes,
        finite, Q symmetric, read-only) and are not checked unless :data:`CHECK_STEPS`.

        ``exact``: (x, lam) of this very (Q, p, J, b) when the caller solved it already
        (what :meth:`exact` then returns without solving again; unbounded steps only).
        ``bounds``: (lb, ub, dlb, dub), read-only; None for an unbounded step.
        ``layout``: what :class:`problems.layout.StepLayout` knows of the buffers the
        arrays view (kept for :func:`problems.layout.stacked_parts`); None otherwise.
        """
        if bounds is None:
            n = Q.shape[0]
            lb, ub, dlb, dub = _UNBOUNDED[n] if n in _UNBOUNDED else unbounded(n)
            cache = {"bounded": False}  # known here: solvers ask it inside their timers
        else:
            lb, ub, dlb, dub = bounds
            cache = {"bounded": bool(np.isfinite(lb).any() or np.isfinite(ub).any())}
        if exact is not None:
            cache["exact"] = _frozen(*exact)
        if layout is not None:
            cache["layout"] = layout
        step = _new(cls)
        _set(step, "__dict__", {
            "t": t, "Q": Q, "p": p, "J": J, "b": b, "dQ": dQ, "dp": dp, "dJ": dJ, "db": db,
            "finite_difference": finite_difference, "noise": noise,
            "lb": lb, "ub": ub, "dlb": dlb, "dub": dub, "_cache": cache,
        })  # fmt: skip
        if CHECK_STEPS:
            step.check()
        return step

    def with_noise(self, label: str, rate: bool, values: np.ndarray) -> QPStep:
        """This step with [dp; db] (``rate``) or else [p; b] replaced by ``values``
        (n + m,) and the noise label ``label`` (what a Noise makes): the step
        :meth:`trusted` would make of these arrays, checked likewise only under
        :data:`CHECK_STEPS`, and with nothing of this step's cache but ``bounded``.
        ``values`` must be read-only, and so must the array it views (e.g. a row of a
        frozen (K, n + m) array)."""
        n = self.Q.shape[0]
        # A copy of this step's fields with the two replaced (on the path of every noisy
        # step: cheaper than passing them all to trusted()).
        fields = self.__dict__.copy()
        if rate:
            fields["dp"], fields["db"] = values[:n], values[n:]
        else:
            fields["p"], fields["b"] = values[:n], values[n:]
        fields["noise"] = label
        fields["_cache"] = {"bounded": self.bounded}
        step = _new(type(self))
        _set(step, "__dict__", fields)
        if CHECK_STEPS:
            step.check()
        return step

    def check(self) -> None:
        """Raise ValueError naming the first defect: an array that is not a float array
        of its shape ((n, n), (n,), (m, n), (m,) and the same for the rates), not
        finite, a Q or dQ that is not symmetric, a non-finite t, or an array that is
        writable or views writable memory (what the constructor checks, and that the
        step is frozen)."""
        self._check_values()
        for name in _ARRAYS + _BOUNDS:
            value = getattr(self, name)
            base = value.base
            if value.flags.writeable or (isinstance(base, np.ndarray) and base.flags.writeable):
                raise ValueError(
                    f"QPStep.{name}: writable; a trusted step's arrays (and the arrays they "
                    "view) must be frozen before the step is made"
                )

    def _check_values(self) -> None:
        n, m = _size(self.Q, "Q", 0), _size(self.J, "J", 0)
        shapes = {
            "Q": (n, n), "p": (n,), "J": (m, n), "b": (m,),
            "dQ": (n, n), "dp": (n,), "dJ": (m, n), "db": (m,),
        }  # fmt: skip
        for name, shape in shapes.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.shape != shape:
                got = getattr(value, "shape", type(value).__name__)
                raise ValueError(f"QPStep.{name}: expected an array of shape {shape}, got {got}")
            if value.dtype != _FLOAT:
                raise ValueError(f"QPStep.{name}: expected float64 entries, got {value.dtype}")
        if not isinstance(self.t, Real) or not math.isfinite(self.t):
            raise ValueError(f"QPStep.t: expected a finite time [s], got {self.t!r}")
        defect = data_defect(*(getattr(self, name) for name in _ARRAYS), SYMMETRY_TOLERANCE)
        if defect >= len(_ARRAYS):
            name = ("Q", "dQ")[defect - len(_ARRAYS)]
            raise ValueError(f"QPStep.{name}: not symmetric")
        if defect >= 0:
            raise ValueError(f"QPStep.{_ARRAYS[defect]}: not finite")
        for name in _BOUNDS:
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.shape != (n,) or value.dtype != _FLOAT:
                got = getattr(value, "shape", type(value).__name__)
                raise ValueError(
                    f"QPStep.{name}: expected a float64 array of shape ({n},), got {got}"
                )
        if np.isnan(self.lb).any() or np.isnan(self.ub).any():
            raise ValueError("QPStep.lb/ub: NaN bound (use -inf / +inf for no bound)")
        if not (np.isfinite(self.dlb).all() and np.isfinite(self.dub).all()):
            raise ValueError("QPStep.dlb/dub: not finite (0 where a variable is unbounded)")

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.Q.shape[0]

    @property
    def m(self) -> int:
        """Number of equality constraints."""
        return self.J.shape[0]

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lb, ub, dlb, dub)."""
        return self.lb, self.ub, self.dlb, self.dub

    @property
    def bounded(self) -> bool:
        """Whether any variable has a finite bound."""
        if "bounded" not in self._cache:
            finite = np.isfinite(self.lb).any() or np.isfinite(self.ub).any()
            self._cache["bounded"] = bool(finite)
        return self._cache["bounded"]

    def bound_violation(self, x: np.ndarray) -> float:
        """The largest violation of lb <= x <= ub [units of x]; 0 inside the bounds."""
        return float(max(np.max(self.lb - x, initial=0.0), np.max(x - self.ub, initial=0.0)))

    def kkt(self) -> tuple[np.ndarray, np.ndarray]:
        """KKT matrix A (n+m, n+m) and right-hand side Z (n+m,)."""
        if "kkt" not in self._cache:
            self._cache["kkt"] = _frozen(kkt_matrix(self.Q, self.J), stacked(self.p, self.b))
        return self._cache["kkt"]

    def kkt_rate(self) -> tuple[np.ndarray, np.ndarray]:
        """Time derivatives dA and dZ of the KKT system."""
        if "kkt_rate" not in self._cache:
            self._cache["kkt_rate"] = _frozen(
                kkt_matrix(self.dQ, self.dJ), stacked(self.dp, self.db)
            )
        return self._cache["kkt_rate"]

    def exact(self) -> tuple[np.ndarray, np.ndarray]:
        """The exact solution (x, lam), cached: on an unbounded step by a dense KKT solve
        (LAPACK, in one compiled call with the rank check); on a bounded step the
        reference solve of :func:`problems.bounded.bounded_solution` (an active-set solve
        polished by the dense KKT solve on its active set, verified by the KKT
        conditions; its bound multipliers are in that function's result), never a
        solution that ignores the bounds.

        Raises
        ------
        SingularStepError
            If J has numerically deficient row rank or A is singular.
        InfeasibleStepError
            If the step is bounded and no x satisfies J x = b inside the bounds (a
            subclass of SingularStepError).
        UnverifiedSolutionError
            If the bounded reference solve cannot verify its answer.
        """
        if "exact" not in self._cache:
            self._cache["exact"] = _frozen(*self.solve_exact())
        return self._cache["exact"]

    def solve_exact(self) -> tuple[np.ndarray, np.ndarray]:
        """What :meth:`exact` returns, computed anew (not cached): for timing a solve."""
        if self.bounded:
            from problems.bounded import bounded_solution  # imports ProxQP: bounded steps only

            solution = bounded_solution(self)
            return solution.x, solution.lam
        return exact_solution(self.t, self.Q, self.p, self.J, self.b)

    def singular_values(self) -> np.ndarray:
        """Singular values of J, largest first (from the eigenvalues of J J', m x m)."""
        if "singular" not in self._cache:
            self._cache["singular"] = _frozen(singular_values_of(self.J))[0]
        return self._cache["singular"]

    def condition_j(self) -> float:
        """Condition number of J, sigma_max / sigma_min (inf when rank deficient)."""
        singular = self.singular_values()
        return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")

    def residuals(self, x: np.ndarray, lam: np.ndarray) -> tuple[float, float]:
        """Primal ||J x - b|| and dual ||Q x + p + J' lam|| residuals (2-norms)."""
        primal = float(np.linalg.norm(self.J @ x - self.b))
        dual = float(np.linalg.norm(self.Q @ x + self.p + self.J.T @ lam))
        return primal, dual

    def kkt_residual(self, x: np.ndarray, lam: np.ndarray) -> float:
        """||A Y - Z|| with Y = [x; lam] (the paper's residual error)."""
        a, z = self.kkt()
        return float(np.linalg.norm(a @ np.concatenate([x, lam]) - z))


def _size(value, name: str, axis: int) -> int:
    shape = getattr(value, "shape", ())
    if len(shape) != 2:
        got = shape if isinstance(value, np.ndarray) else type(value).__name__
        raise ValueError(f"QPStep.{name}: expected a 2-d array, got {got}")
    return shape[axis]


_new, _set = object.__new__, object.__setattr__  # a step made without __init__ (trusted)


def _frozen(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for array in arrays:
        array.setflags(write=False)
    return arrays
