"""QPStep: one time step's equality-constrained QP and its time derivatives.

    minimize 1/2 x'Q x + p'x   subject to   J x = b

KKT system A Y = Z with A = [[Q, J'], [J, 0]], Y = [x; lam], Z = [-p; b], and its rates
dA = [[dQ, dJ'], [dJ, 0]], dZ = [-dp; db] (REFERENCE.md section 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from operator import attrgetter

import numba
import numpy as np

from problems.errors import SingularStepError

#: Below this ratio of smallest to largest singular value, J is treated as rank deficient.
RANK_TOLERANCE = 1e-10


@dataclass(frozen=True, eq=False)
class QPStep:
    """The QP posed at time ``t`` with its rates (what every solver receives).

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
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, m = self.n, self.m
        shapes = {
            "Q": (n, n), "p": (n,), "J": (m, n), "b": (m,),
            "dQ": (n, n), "dp": (n,), "dJ": (m, n), "db": (m,),
        }  # fmt: skip
        for name, shape in shapes.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.shape != shape:
                got = getattr(value, "shape", type(value).__name__)
                raise ValueError(f"QPStep.{name}: expected an array of shape {shape}, got {got}")
            # Steps are shared by every solver: freeze the arrays so none can alter them.
            value.setflags(write=False)

    @classmethod
    def from_buffers(cls, t, Q, dQ, rows, rhs, finite_difference=(), noise="", exact=None):
        """A step whose vectors and constraint matrices are views of two buffers a
        compiled scheme filled (see :func:`new_buffers`): rows = [p; dp; J; dJ] (2 + 2m,
        n) and rhs = [b; db] (2, m). Freezing the two buffers freezes every view, which
        is much cheaper than freezing six arrays; Q and dQ must be frozen already.
        ``exact``: (x, lam) of this very (Q, p, J, b) when the scheme already solved it
        (what :meth:`exact` returns then, without solving again)."""
        rows.setflags(write=False)
        rhs.setflags(write=False)
        m = rhs.shape[1]
        p, dp, J, dJ = rows[0], rows[1], rows[2 : 2 + m], rows[2 + m :]
        step = cls._unchecked(t, Q, p, J, rhs[0], dQ, dp, dJ, rhs[1], finite_difference, noise)
        if exact is not None:
            step._cache["exact"] = _frozen(*exact)
        return step

    @classmethod
    def _unchecked(cls, t, Q, p, J, b, dQ, dp, dJ, db, finite_difference, noise):
        step = object.__new__(cls)
        step.__dict__.update(
            t=t, Q=Q, p=p, J=J, b=b, dQ=dQ, dp=dp, dJ=dJ, db=db,
            finite_difference=finite_difference, noise=noise, _cache={},
        )  # fmt: skip
        return step

    def with_noise(self, noise: str, arrays: dict[str, np.ndarray]) -> QPStep:
        """A copy with some arrays replaced and a noise label (what a Noise makes). No
        checks: the arrays must have the shapes of those they replace and be frozen."""
        step = object.__new__(type(self))
        step.__dict__.update(self.__dict__, noise=noise, _cache={}, **arrays)
        return step

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.Q.shape[0]

    @property
    def m(self) -> int:
        """Number of equality constraints."""
        return self.J.shape[0]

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
        """The exact solution (x, lam) by a dense KKT solve (LAPACK, in one compiled call
        with the rank check).

        Raises
        ------
        SingularStepError
            If J has numerically deficient row rank or A is singular.
        """
        if "exact" not in self._cache:
            self._cache["exact"] = _frozen(*self.solve_exact())
        return self._cache["exact"]

    def solve_exact(self) -> tuple[np.ndarray, np.ndarray]:
        """What :meth:`exact` returns, computed anew (not cached): for timing a solve."""
        return exact_solution(self.t, self.Q, self.p, self.J, self.b)

    def singular_values(self) -> np.ndarray:
        """Singular values of J, largest first (from the eigenvalues of J J', m x m)."""
        if "singular" not in self._cache:
            self._cache["singular"] = _frozen(_singular_values(self.J))[0]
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


_jit = numba.njit(cache=True, nogil=True)


@_jit
def kkt_matrix(q_mat, j_mat):
    """[[Q, J'], [J, 0]]."""
    n, m = q_mat.shape[0], j_mat.shape[0]
    a = np.zeros((n + m, n + m))
    for i in range(n):
        for k in range(n):
            a[i, k] = q_mat[i, k]
    for i in range(m):
        for k in range(n):
            a[n + i, k] = a[k, n + i] = j_mat[i, k]
    return a


@_jit
def stacked(top, bottom):
    """[-top; bottom]: Z = [-p; b] and dZ = [-dp; db]."""
    n, m = top.size, bottom.size
    out = np.empty(n + m)
    for i in range(n):
        out[i] = -top[i]
    for i in range(m):
        out[n + i] = bottom[i]
    return out


@_jit
def _rank_checked_solve(q_mat, p, j_mat, b, tolerance):
    """Y = [x; lam] from A Y = Z, or an empty array when J is rank deficient (smallest
    singular value <= tolerance * max(largest, 1)); one compiled call for both."""
    singular = _singular_values(j_mat)
    if singular[-1] <= tolerance * max(singular[0], 1.0):
        return np.empty(0)
    return np.linalg.solve(kkt_matrix(q_mat, j_mat), stacked(p, b))


@_jit
def _singular_values(j_mat):
    gram = np.zeros((j_mat.shape[0], j_mat.shape[0]))
    for i in range(j_mat.shape[0]):
        for k in range(j_mat.shape[0]):
            for c in range(j_mat.shape[1]):
                gram[i, k] += j_mat[i, c] * j_mat[k, c]
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[::-1], 0.0))


def exact_solution(t: float, Q, p, J, b) -> tuple[np.ndarray, np.ndarray]:
    """(x, lam) of the QP (Q, p, J, b) posed at t [s] by a dense KKT solve, the rank check
    included (one compiled call).

    Raises
    ------
    SingularStepError
        If J has numerically deficient row rank or the KKT matrix is singular.
    """
    try:
        y = _rank_checked_solve(Q, p, J, b, RANK_TOLERANCE)
    except np.linalg.LinAlgError:
        raise SingularStepError(
            f"t={t:.6g} s: the KKT matrix is singular (Q is not positive "
            "definite on the null space of J)"
        ) from None
    if not y.size:
        raise SingularStepError(
            f"t={t:.6g} s: J is rank deficient (singular values {_singular_values(J)}); "
            "the constraint rows are dependent, e.g. the arm is at a singular pose"
        )
    n = Q.shape[0]
    return y[:n], y[n:]


_PARTS = attrgetter("Q", "p", "J", "b")


def stacked_parts(steps) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Q (K, n, n), p (K, n), J (K, m, n), b (K, m) of K steps of one size."""
    return tuple(np.array(parts) for parts in zip(*map(_PARTS, steps), strict=True))


def kkt_solve_stacked(Q, p, J, b) -> np.ndarray:
    """Y = [x; lam] (K, n+m) of K KKT systems from stacked parts, in one batched LAPACK
    call (no rank check; np.linalg.LinAlgError if any KKT matrix is singular)."""
    n, m = Q.shape[1], J.shape[1]
    a = np.zeros((len(Q), n + m, n + m))
    a[:, :n, :n], a[:, n:, :n] = Q, J
    a[:, :n, n:] = J.transpose(0, 2, 1)
    z = np.concatenate([-p, b], axis=1)
    return np.linalg.solve(a, z[..., None])[..., 0]


def new_buffers(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Empty (rows (2 + 2m, n), rhs (2, m)) for :meth:`QPStep.from_buffers`."""
    return np.empty((2 + 2 * m, n)), np.empty((2, m))


def _frozen(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for array in arrays:
        array.setflags(write=False)
    return arrays
