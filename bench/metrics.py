"""Accuracy of a cell's solutions against its noise-free steps, computed for all steps
at once (batched numpy) after the cell has run, so that no metric sits in the step loop.

For step k with data (Q, p, J, b) and a solution (x, lam):

    primal_res = ||J x - b||,   dual_res = ||Q x + p + J' lam||
    residual   = ||A Y - Z|| = sqrt(primal_res^2 + dual_res^2)   (A Y - Z stacks the two)
    x_err      = ||x - x*||, x* the exact solution (NaN where J is rank deficient);
                 on a bounded step x* is the verified reference (QPStep.exact)
    cond_j     = sigma_max(J) / sigma_min(J)

and, against the bounds lb <= x <= ub of the step (:func:`bounds`):

    bound_violation = max(lb - x, x - ub, 0) over the components [units of x]
    active_bounds   = how many components of x lie on a bound (within ACTIVE_TOLERANCE)
    active_match    = 1 when those are the reference's, 0 when not (NaN without one)

On a bounded step dual_res and residual leave the bounds' multipliers out: they measure
the equality part of the KKT conditions only; x_err against the reference is the
accuracy of a bounded solve.

Cost (a cell's metrics are part of its per-step cost): the steps' arrays are gathered
once (:func:`stacked`: from the StepLayout buffers the steps view, a Q that every step
shares copied rather than gathered); the singular values of J (a LAPACK call per step)
are computed only where asked (``cond_rows``: the rows a table keeps) and where a
compiled bound on sigma_min cannot already tell that J has full row rank
(:func:`surely_regular`); x* comes from the same batched LAPACK solve as always, and the
residuals from one compiled pass that sums in numpy's own order (its einsum and pairwise
sums), checked against numpy's batched formulas once per shape and process
(:func:`compiled_agrees`; numpy computes them where it disagrees). So every number is
bit for bit what the batched numpy formulas give (tests/bench/test_recording_equivalence.py).
"""

from __future__ import annotations

from operator import attrgetter

import numba
import numpy as np

from problems.errors import SingularStepError
from problems.layout import stacked_parts as layout_stacked_parts
from problems.step import RANK_TOLERANCE, QPStep

_BOUNDED = attrgetter("bounded")


def singular_values(jacobians: np.ndarray) -> np.ndarray:
    """Singular values of each J (K, m, n), largest first (K, m), from J J'."""
    eig = np.linalg.eigvalsh(jacobians @ jacobians.transpose(0, 2, 1))[:, ::-1]
    return np.sqrt(np.maximum(eig, 0.0))


#: A component of x is on a bound when within this distance of it (relative to the
#: bound's size where that is above 1): the conventional solvers' accuracy at the "high"
#: profile is about 1e-9.
ACTIVE_TOLERANCE = 1e-7

#: :func:`surely_regular`'s margin: its lower bound on sigma_min must exceed this times
#: max(sigma_max bound, 1), four orders above RANK_TOLERANCE (and far above the square
#: root of the machine epsilon, the size of a spurious bound at an exactly singular J).
SURELY_REGULAR = 1e-6


@numba.njit(cache=True, nogil=True)
def surely_regular(jacobians, margin):
    """(K,) whether each J (K, m, n) surely passes the exact solve's rank test
    (sigma_min > RANK_TOLERANCE max(sigma_max, 1), from LAPACK's eigenvalues of J J'):
    with G = J J', lambda_min >= det G / tr(G)^(m - 1) and lambda_max <= tr G, det G
    from a Cholesky factorisation; True where sqrt of that bound exceeds ``margin``
    max(sqrt(tr G), 1). False means "not sure" (the eigenvalues decide), never
    "singular"; NaN entries give False."""
    count, m, n = jacobians.shape
    out = np.zeros(count, dtype=np.bool_)
    gram = np.empty((m, m))
    for k in range(count):
        j_mat = jacobians[k]
        trace = 0.0
        for i in range(m):
            for c in range(i + 1):
                total = 0.0
                for col in range(n):
                    total += j_mat[i, col] * j_mat[c, col]
                gram[i, c] = total
            trace += gram[i, i]
        det, ok = 1.0, trace > 0.0
        for i in range(m):  # Cholesky in place (lower triangle), det = prod(L_ii)^2
            if not ok:
                break
            for c in range(i + 1):
                total = gram[i, c]
                for col in range(c):
                    total -= gram[i, col] * gram[c, col]
                if c == i:
                    ok = total > 0.0
                    gram[i, i] = np.sqrt(total) if ok else 0.0
                else:
                    gram[i, c] = total / gram[c, c]
            det *= gram[i, i] * gram[i, i]
        if ok:
            bound = np.sqrt(det / trace ** (m - 1))
            out[k] = bound > margin * max(np.sqrt(trace), 1.0)
    return out


def regular_steps(J: np.ndarray) -> np.ndarray:
    """(K,) whether each J (K, m, n) has full row rank by the exact solve's test
    (sigma_min > RANK_TOLERANCE max(sigma_max, 1)), the singular values computed only
    where :func:`surely_regular` cannot tell."""
    regular = surely_regular(J, SURELY_REGULAR)
    unsure = np.flatnonzero(~regular)
    if unsure.size:
        singular = singular_values(J[unsure])
        regular[unsure] = singular[:, -1] > RANK_TOLERANCE * np.maximum(singular[:, 0], 1.0)
    return regular


def stacked(steps: list[QPStep]) -> tuple[np.ndarray, ...]:
    """Q (K, n, n), p (K, n), J (K, m, n), b (K, m) of K steps of one size, C-contiguous
    (as :func:`problems.step.stacked_parts` gives them), and whether each is bounded
    (K,): from the steps' buffers where a StepLayout made them all
    (:func:`problems.layout.stacked_parts`), else field by field (a Q that every step
    shares copied, not gathered)."""
    parts = layout_stacked_parts(steps)
    if parts is not None:
        return parts
    first = steps[0].Q
    if all(step.Q is first for step in steps):
        Q = np.broadcast_to(first, (len(steps), *first.shape)).copy()
    else:
        Q = np.array([step.Q for step in steps])
    p = np.array([step.p for step in steps])
    J = np.array([step.J for step in steps])
    b = np.array([step.b for step in steps])
    return Q, p, J, b, bounded_steps(steps)


def bounded_steps(steps: list[QPStep]) -> np.ndarray:
    """(K,) whether each step has a finite bound."""
    return np.fromiter(map(_BOUNDED, steps), dtype=bool, count=len(steps))


def exact_solutions(steps, Q, p, J, b, regular: np.ndarray, bounded=None) -> np.ndarray:
    """x* of every step (K, n) by batched KKT solves; NaN rows where ``regular`` (K,) is
    False (J rank deficient, :func:`regular_steps`). Bounded steps (``bounded`` (K,),
    computed when None) are solved one by one by their reference solve (NaN where
    singular or infeasible)."""
    n = Q.shape[1]
    out = np.full((len(steps), n), np.nan)
    bounded = bounded_steps(steps) if bounded is None else bounded
    for k in np.flatnonzero(bounded & regular):
        try:
            out[k] = steps[k].exact()[0]
        except SingularStepError:  # InfeasibleStepError included: no reference here
            pass
    regular = regular & ~bounded
    if not regular.any():
        return out
    try:
        rows = np.flatnonzero(regular)
        a, z = _kkt_stacked(Q, p, J, b, rows)
        # kkt_solve_stacked's very LAPACK call on the very same systems
        out[rows] = np.linalg.solve(a, z[..., None])[:, :n, 0]
    except np.linalg.LinAlgError:  # one singular KKT matrix fails the batch: one at a time
        for k in np.flatnonzero(regular):
            try:
                out[k] = steps[k].exact()[0]
            except SingularStepError:
                pass
    return out


@numba.njit(cache=True, nogil=True)
def _kkt_stacked(Q, p, J, b, rows):
    """A = [[Q, J'], [J, 0]] (R, n+m, n+m) and Z = [-p; b] (R, n+m) of the steps ``rows``
    (R,), as :func:`problems.step.kkt_solve_stacked` assembles them (copies only)."""
    n, m = Q.shape[1], J.shape[1]
    a = np.zeros((rows.size, n + m, n + m))
    z = np.empty((rows.size, n + m))
    for r in range(rows.size):
        k = rows[r]
        for i in range(n):
            z[r, i] = -p[k, i]
            for c in range(n):
                a[r, i, c] = Q[k, i, c]
        for i in range(m):
            z[r, n + i] = b[k, i]
            for c in range(n):
                a[r, n + i, c] = a[r, c, n + i] = J[k, i, c]
    return a, z


#: The longest row :func:`_pairwise` sums as numpy does (numpy's pairwise block: longer
#: rows it splits recursively, and the metrics of such steps are computed by numpy).
_PAIRWISE_BLOCK = 128


@numba.njit(cache=True, nogil=True)
def _pairwise(values, count):
    """numpy's pairwise sum (``np.add.reduce`` of a contiguous row) of values[:count],
    count <= 128: in order below 8 terms, else in 8 partial sums."""
    if count < 8:
        total = 0.0
        for i in range(count):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[0], values[1], values[2], values[3]
    r4, r5, r6, r7 = values[4], values[5], values[6], values[7]
    i = 8
    while i < count - count % 8:
        r0, r1, r2, r3 = r0 + values[i], r1 + values[i + 1], r2 + values[i + 2], r3 + values[i + 3]
        r4, r5 = r4 + values[i + 4], r5 + values[i + 5]
        r6, r7 = r6 + values[i + 6], r7 + values[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += values[i]
        i += 1
    return total


@numba.njit(cache=True, nogil=True)
def _dot(a, x):
    """sum_j a[j] x[j] in the order of numpy's einsum inner product (two lanes, even and
    odd j, blocks of eight taken last term first, the lanes added at the end)."""
    n = a.size
    even, odd, j = 0.0, 0.0, 0
    while n - j >= 8:
        for q in (6, 4, 2, 0):
            even = a[j + q] * x[j + q] + even
            odd = a[j + q + 1] * x[j + q + 1] + odd
        j += 8
    while j < n:
        even = a[j] * x[j] + even
        if j + 1 < n:
            odd = a[j + 1] * x[j + 1] + odd
        else:
            odd = 0.0 + odd
        j += 2
    return even + odd


@numba.njit(cache=True, nogil=True)
def _residuals(Q, p, J, b, x, lam, x_star, ok, out):
    """out (3, K) = primal_res, dual_res, x_err of every step (NaN where not ok), with
    the arithmetic of :func:`_numpy_residuals` term for term."""
    count, m, n = J.shape
    squares = np.empty(max(n, m))
    for k in range(count):
        if not ok[k]:
            out[0, k] = out[1, k] = out[2, k] = np.nan
            continue
        for i in range(m):
            r = _dot(J[k, i], x[k]) - b[k, i]
            squares[i] = r * r
        out[0, k] = np.sqrt(_pairwise(squares, m))
        for i in range(n):
            transposed = 0.0
            for j in range(m):
                transposed += J[k, j, i] * lam[k, j]
            r = (_dot(Q[k, i], x[k]) + p[k, i]) + transposed
            squares[i] = r * r
        out[1, k] = np.sqrt(_pairwise(squares, n))
        for i in range(n):
            r = x[k, i] - x_star[k, i]
            squares[i] = r * r
        out[2, k] = np.sqrt(_pairwise(squares, n))


def _numpy_residuals(Q, p, J, b, x, lam, x_star, ok) -> np.ndarray:
    """(3, K) primal_res, dual_res, x_err: the batched numpy definition."""
    x, lam = np.where(ok[:, None], x, np.nan), np.where(ok[:, None], lam, np.nan)
    primal = np.linalg.norm(np.einsum("kij,kj->ki", J, x) - b, axis=1)
    dual_vector = np.einsum("kij,kj->ki", Q, x) + p + np.einsum("kji,kj->ki", J, lam)
    dual = np.linalg.norm(dual_vector, axis=1)
    return np.stack([primal, dual, np.linalg.norm(x - x_star, axis=1)])


#: (n, m) -> whether the compiled residuals give numpy's bits on this machine.
_COMPILED_AGREES: dict[tuple[int, int], bool] = {}


def compiled_agrees(n: int, m: int) -> bool:
    """Whether :func:`_residuals` reproduces :func:`_numpy_residuals` bit for bit for
    steps of n variables and m constraints, checked once per shape and process on
    seeded random data of every magnitude (the order of numpy's sums may differ with
    its version or build; where it does, the metrics are computed by numpy)."""
    if max(n, m) > _PAIRWISE_BLOCK:
        return False
    if (n, m) not in _COMPILED_AGREES:
        rng = np.random.default_rng(18)
        count = 256
        scale = np.exp(rng.uniform(-8.0, 8.0, (count, 1)))
        Q = rng.standard_normal((count, n, n)) * scale[:, :, None]
        Q = Q + Q.transpose(0, 2, 1)
        p, x, x_star = (rng.standard_normal((count, n)) * scale for _ in range(3))
        J = rng.standard_normal((count, m, n)) * scale[:, :, None]
        b, lam = (rng.standard_normal((count, m)) * scale for _ in range(2))
        ok = rng.random(count) > 0.1
        got = np.empty((3, count))
        _residuals(Q, p, J, b, x, lam, x_star, ok, got)
        expected = _numpy_residuals(Q, p, J, b, x, lam, x_star, ok)
        same = (got == expected) | (np.isnan(got) & np.isnan(expected))
        _COMPILED_AGREES[(n, m)] = bool(same.all())
    return _COMPILED_AGREES[(n, m)]


def accuracy(
    steps: list[QPStep],
    x: np.ndarray,
    lam: np.ndarray,
    ok: np.ndarray,
    x_star: np.ndarray | None = None,
    cond_rows: np.ndarray | None = None,
    parts: tuple[np.ndarray, ...] | None = None,
) -> dict[str, np.ndarray]:
    """Per-step metrics (each (K,)) of solutions x (K, n), lam (K, m) on the noise-free
    ``steps``; NaN where ``ok`` is False. ``x_star`` (K, n): exact solutions already
    known (else computed here); the reference used is returned too, under "x_star"
    (K, n). ``cond_rows``: the steps whose cond_j is computed (default all; NaN at the
    others); ``parts``: :func:`stacked` of the steps, when already known."""
    Q, p, J, b, bounded = stacked(steps) if parts is None else parts
    rows = np.arange(len(steps)) if cond_rows is None else np.asarray(cond_rows)
    singular = singular_values(J[rows])
    cond = np.full(len(steps), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond[rows] = np.where(singular[:, -1] > 0, singular[:, 0] / singular[:, -1], np.inf)
    if x_star is None:
        x_star = exact_solutions(steps, Q, p, J, b, regular_steps(J), bounded)
    if compiled_agrees(Q.shape[1], J.shape[1]):
        residuals = np.empty((3, len(steps)))
        _residuals(Q, p, J, b, x, lam, x_star, ok, residuals)
    else:
        residuals = _numpy_residuals(Q, p, J, b, x, lam, x_star, ok)
    primal, dual, x_err = residuals
    return {
        "cond_j": cond,
        "primal_res": primal,
        "dual_res": dual,
        "residual": np.hypot(primal, dual),
        "x_err": x_err,
        "x_star": x_star,
    }


def _active(x: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """(K, n) whether each component of x is on (or past) its bound."""
    with np.errstate(invalid="ignore"):
        near_lb = np.isfinite(lb) & (x - lb <= ACTIVE_TOLERANCE * np.maximum(1.0, np.abs(lb)))
        near_ub = np.isfinite(ub) & (ub - x <= ACTIVE_TOLERANCE * np.maximum(1.0, np.abs(ub)))
    return near_lb | near_ub


def bounds(
    steps: list[QPStep],
    x: np.ndarray,
    ok: np.ndarray,
    x_star: np.ndarray | None = None,
    bounded: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-step bound metrics (each (K,), see the module docstring) of solutions x (K, n)
    against the bounds of ``steps``; NaN where ``ok`` is False. ``x_star`` (K, n): the
    reference solutions, for ``active_match``; ``bounded``: :func:`bounded_steps`, when
    already known."""
    count = len(steps)
    bounded = bounded_steps(steps) if bounded is None else bounded
    if not bounded.any():  # the common case: nothing to measure
        zeros = np.where(ok, 0.0, np.nan)
        return {
            "bound_violation": zeros,
            "active_bounds": zeros,
            "active_match": np.full(count, np.nan),
        }
    lb = np.array([step.lb for step in steps])
    ub = np.array([step.ub for step in steps])
    x = np.where(ok[:, None], x, np.nan)
    with np.errstate(invalid="ignore"):
        violation = np.maximum(np.max(np.maximum(lb - x, x - ub), axis=1), 0.0)
    violation = np.where(ok, violation, np.nan)
    active = _active(x, lb, ub)
    out = {"bound_violation": violation, "active_bounds": np.where(ok, active.sum(axis=1), np.nan)}
    match = np.full(count, np.nan)
    if x_star is not None:
        known = ok & np.isfinite(x_star).all(axis=1)
        same = (active == _active(x_star, lb, ub)).all(axis=1)
        match[known] = same[known].astype(float)
    out["active_match"] = match
    return out
