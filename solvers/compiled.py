"""Allocation-free compiled solver steps, for an engine that runs a whole task in numba.

``solver.compiled_step()`` gives a :class:`CompiledStep` (None: it has none): kernels that
redo ``ZRNN._solve`` or the exact solver's unbounded solve on buffers of :func:`state_size`,
:func:`work_size`, :func:`info_size` (:func:`reset` once, :func:`step` every period): the
same Y to roundoff, statuses and :func:`message` texts; ``iterations`` (neural) = substeps.
params: :data:`NEURAL_PARAMS`, :data:`EXACT_PARAMS`. info, written on a failure as far as
it is long: [reason, value, t], value ||E|| (ERROR_BOUND), h nu1 phi'(0) (UNSTABLE), m
(RANK_DEFICIENT; J's singular values follow) or n + m (BAD_Y0), t the message's (NaN after
``reset``: step0's). State: [ready, halt reason, halt t, halt value, stable h, Y, integral].
No reference counts (internal ``_nrt``), literal sizes (6 joints unrolled). KKT solve by
Schur complement (Cholesky of Q, J Q^-1 J') else LAPACK's; J's rank by a Cholesky of J J' -
(tol^2 + 1e-12) max(trace, 1) I else the reference's ``singular_values_of``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from problems.kkt import RANK_TOLERANCE, kkt_matrix, singular_values_of
from solvers import kernels
from solvers.kernels import gain

NEURAL, EXACT = 1, 2
OK, DIVERGED, FAILED, SINGULAR = 0, 1, 2, 3  # step: OK/DIVERGED/FAILED; reset: OK/SINGULAR/FAILED
NO_REASON, UNSTABLE, ERROR_BOUND, NON_FINITE, NOT_RESET = 0, 1, 2, 3, 4
RANK_DEFICIENT, KKT_SINGULAR, BAD_Y0, NON_FINITE_RHS, LINALG_SINGULAR = 5, 6, 7, 8, 9
NEURAL_PARAMS, EXACT_PARAMS = (*kernels.PARAMS, "divergence_bound", "slope0"), ("rank_tolerance",)
_NAMES = "p activation xi c nu2 integral rk4 first_order substeps varying_gain".split()
_P, _ACT, _XI, _C, _NU2, _INT, _RK4, _FIRST, _SUB, _VARY = map(kernels.PARAMS.index, _NAMES)
_BOUND, _SLOPE0, _CERTIFY, _RATIO = len(kernels.PARAMS), len(kernels.PARAMS) + 1, 1e-12, 1e-8
_READY, _HALT, _HALT_T, _HALT_VALUE, _STABLE_H, _HEADER = range(6)

_jit = numba.njit(cache=True, nogil=True)
_inline = numba.njit(cache=True, nogil=True, inline="always")
_kernel = numba.njit(cache=True, nogil=True, _nrt=False)
_allocating = numba.njit(cache=True, nogil=True, _nrt=True)  # not inherited from a _kernel


class CompiledStep(NamedTuple):
    """A solver's compiled step: ``code`` (NEURAL or EXACT) and its float ``params``."""

    code: int
    params: np.ndarray


@_jit
def state_size(code: int, n: int, m: int) -> int:
    """Length of the state array (0: the exact solver has none)."""
    return _HEADER + 2 * (n + m) if code == NEURAL else 0


@_jit
def work_size(code: int, n: int, m: int) -> int:
    """Length of the scratch array: Schur blocks, reciprocals, 8 vectors (n + m), J J'."""
    return (n + m) * (n + m + 10) + m * m


@_jit
def info_size(code: int, n: int, m: int) -> int:
    """Length of an info array with room for every failure's numbers."""
    return 3 + m


@_inline
def _cholesky(w, a, size, ratio, r):
    """L L' = w[a:a + size^2] (row-major, lower part) in place, 1 / L_ii at w[r + i]; False
    at a pivot <= ratio times the largest diagonal entry (not safely positive definite)."""
    top = 0.0
    for i in range(size):
        top = max(top, w[a + i * size + i])
        for k in range(i + 1):
            total = w[a + i * size + k]
            for c in range(k):
                total -= w[a + i * size + c] * w[a + k * size + c]
            if i != k:
                w[a + i * size + k] = total * w[r + k]
            elif total > ratio * top:
                w[a + i * size + i], w[r + i] = math.sqrt(total), 1.0 / math.sqrt(total)
            else:
                return False
    return True


@_inline
def _triangular(w, a, size, x, o, step, back, r):
    """x[o + i step] (i < size) = L^-1 x, or L'^-1 x if ``back``, L from _cholesky at w[a:]."""
    for j in range(size):
        i = size - 1 - j if back else j
        total = x[o + i * step]
        for c in range(i + 1 if back else 0, size if back else i):
            total -= w[a + (c * size + i if back else i * size + c)] * x[o + c * step]
        x[o + i * step] = total * w[r + i]


@_inline
def _factor(q_mat, j_mat, dq_mat, dj_mat, s, w, n, m):
    """A + s dA (the reference's a + s da) by its Schur complement: Q = L L', W = L^-1 J',
    W'W = M M' in w; False unless Q is symmetric and Q, W'W safely positive definite."""
    wo, so, ro = n * n, n * n + n * m, (n + m) * (n + m)
    for i in range(n):
        for k in range(n):
            w[i * n + k] = q_mat[i, k] + s * dq_mat[i, k] if s != 0.0 else q_mat[i, k]
            if k < i and w[i * n + k] != w[k * n + i]:
                return False
        for r in range(m):
            w[wo + i * m + r] = j_mat[r, i] + s * dj_mat[r, i] if s != 0.0 else j_mat[r, i]
    if not _cholesky(w, 0, n, _RATIO, ro):
        return False
    for r in range(m):
        _triangular(w, 0, n, w, wo + r, m, False, ro)
    for i in range(m):
        for k in range(i + 1):
            w[so + i * m + k] = 0.0
            for c in range(n):
                w[so + i * m + k] += w[wo + c * m + i] * w[wo + c * m + k]
    return _cholesky(w, so, m, _RATIO, ro + n)


@_allocating
def _lapack(q_mat, j_mat, dq_mat, dj_mat, s, x, o):
    """np.linalg.solve(A + s dA, x[o:o+N]) into x[o:] as in the reference; False if it raises."""
    size, a = q_mat.shape[0] + j_mat.shape[0], kkt_matrix(q_mat + s * dq_mat, j_mat + s * dj_mat)
    try:
        x[o : o + size] = np.linalg.solve(a, x[o : o + size].copy())
    except Exception:
        return False
    return True


@_inline
def _solve(w, n, m, x, o):
    """[x; lam] = A^-1 [r1; r2] at x[o:]: lam = (W'W)^-1 (W'L^-1 r1 - r2), x = L'^-1 (...)."""
    wo, so, ro = n * n, n * n + n * m, (n + m) * (n + m)
    _triangular(w, 0, n, x, o, 1, False, ro)
    for r in range(m):
        x[o + n + r] = -x[o + n + r]
        for c in range(n):
            x[o + n + r] += w[wo + c * m + r] * x[o + c]
    _triangular(w, so, m, x, o + n, 1, False, ro + n)
    _triangular(w, so, m, x, o + n, 1, True, ro + n)
    for i in range(n):
        for r in range(m):
            x[o + i] -= w[wo + i * m + r] * x[o + n + r]
    _triangular(w, 0, n, x, o, 1, True, ro)


@_inline
def _error(q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db, s, y, yo, out, oo, n, m):
    """out[oo:] = (A + s dA) Y - (Z + s dZ), Y = y[yo:], in the reference's order."""
    for i in range(n):
        total = -(-p[i] + s * -dp[i]) if s != 0.0 else p[i]  # s = 0: the loops unswitched
        for k in range(n):
            total += (q_mat[i, k] + s * dq_mat[i, k] if s != 0.0 else q_mat[i, k]) * y[yo + k]
        for r in range(m):
            total += (j_mat[r, i] + s * dj_mat[r, i] if s != 0.0 else j_mat[r, i]) * y[yo + n + r]
        out[oo + i] = total
    for r in range(m):
        total = -(b[r] + s * db[r]) if s != 0.0 else -b[r]
        for k in range(n):
            total += (j_mat[r, k] + s * dj_mat[r, k] if s != 0.0 else j_mat[r, k]) * y[yo + k]
        out[oo + n + r] = total


@_jit
def _integrate(params, data, t, h, state, w, n, m):
    """Advance Y, integral in state over h as kernels.step; OK or (state kept) why it raises."""
    q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db = data
    size = n + m
    e, k, ys, vs = size * (size + 2), size * (size + 3), size * (size + 4), size * (size + 5)
    ay, av, by, bv = size * (size + 6), size * (size + 7), size * (size + 8), size * (size + 9)
    y, v, substeps, rk4 = _HEADER, _HEADER + size, int(params[_SUB]), params[_RK4] != 0.0
    code, xi, power, c = int(params[_ACT]), params[_XI], int(params[_P]), params[_C]
    mode, nu2, first = int(params[_INT]), params[_NU2], params[_FIRST] != 0.0
    for i in range(size):  # kept for a solve that fails after an update
        w[by + i], w[bv + i] = state[y + i], state[v + i]
    dt, current, factored = h / substeps, np.nan, True
    last, dy, dv = (dt / 6, ay, av) if rk4 else (dt, k, e)
    for sub in range(substeps):
        for stage in range(4 if rk4 else 1):
            s = sub * dt if stage == 0 else (sub * dt + dt / 2 if stage < 3 else sub * dt + dt)
            held, ts = s if first else 0.0, t + s
            if held != current:
                factored, current = _factor(q_mat, j_mat, dq_mat, dj_mat, held, w, n, m), held
            source, so, vo = (state, y, v) if stage == 0 else (w, ys, vs)
            if sub + stage > 0:  # else w[e] holds E of the incoming Y already
                _error(q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db, held, source, so, w, e, n, m)
            _error(dq_mat, dp, dj_mat, db, dq_mat, dp, dj_mat, db, 0.0, source, so, w, k, n, m)
            g, failed = -gain(params, ts), False
            for i in range(size):  # A dY = -nu1 Phi(E) - (dA Y - dZ) [- nu2 integral term]
                u = w[e + i]
                if code == kernels.POWER_SIGMOID and abs(u) < 1:
                    u = c * math.tanh((xi / 2) * u)
                elif code == kernels.SINH:
                    u = math.sinh(xi * u)
                elif code != kernels.LINEAR and power != 1:  # u^p (power-sigmoid: |u| >= 1)
                    u = u**power
                value = g * u - w[k + i]
                if mode == kernels.RUNNING:
                    value -= nu2 * source[vo + i]
                elif mode == kernels.E_TIMES_T:
                    value -= nu2 * w[e + i] * ts
                w[k + i], failed = value, failed or not math.isfinite(value)
            if failed or not (factored or _lapack(q_mat, j_mat, dq_mat, dj_mat, held, w, k)):
                for i in range(size):
                    state[y + i], state[v + i] = w[by + i], w[bv + i]
                return NON_FINITE_RHS if failed else LINALG_SINGULAR
            if factored:
                _solve(w, n, m, w, k)
            weight, step_to = (1.0 if stage in (0, 3) else 2.0), (dt / 2 if stage < 2 else dt)
            for i in range(size if rk4 else 0):
                w[ay + i] = w[k + i] if stage == 0 else w[ay + i] + weight * w[k + i]
                w[av + i] = w[e + i] if stage == 0 else w[av + i] + weight * w[e + i]
                w[ys + i], w[vs + i] = state[y + i] + step_to * w[k + i], state[v + i] + step_to * w[e + i]  # fmt: skip
        for i in range(size):  # Euler: dY/dt at w[k], E at w[e]
            state[y + i], state[v + i] = state[y + i] + last * w[dy + i], state[v + i] + last * w[dv + i]  # fmt: skip
    return OK


@_jit
def _neural(params, data, t, h, state, w, x, lam, n, m):
    """ZRNN._solve: (status, reason, value, t of the message); the output into x, lam."""
    size, e, total = n + m, (n + m) * (n + m + 2), 0.0
    if state.size < _HEADER + 2 * size or state[_READY] != 1.0:
        return FAILED, NOT_RESET, np.nan, t
    if state[_HALT] == NO_REASON and h != state[_STABLE_H]:
        bound = 2.785 if params[_RK4] != 0.0 else 2.0
        product = h / params[_SUB] * max(gain(params, t), gain(params, t + h)) * params[_SLOPE0]
        if not product < bound:
            state[_HALT], state[_HALT_T], state[_HALT_VALUE] = UNSTABLE, t, product
        elif params[_VARY] == 0.0:
            state[_STABLE_H] = h  # a constant gain: stable at every t for this h
    if state[_HALT] != NO_REASON:
        return DIVERGED, state[_HALT], state[_HALT_VALUE], state[_HALT_T]
    q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db = data
    _error(q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db, 0.0, state, _HEADER, w, e, n, m)
    for i in range(size):  # the output: Y at t
        total += w[e + i] * w[e + i]
        (x if i < n else lam)[i if i < n else i - n] = state[_HEADER + i]
    code, norm = _integrate(params, data, t, h, state, w, n, m), math.sqrt(total)
    if code != OK:  # np.linalg.solve raises before the reference checks ||E||
        return FAILED, code, np.nan, t
    if not (norm <= params[_BOUND]):  # also catches NaN; the new state is never used
        state[_HALT], state[_HALT_T], state[_HALT_VALUE] = ERROR_BOUND, t, norm
        return DIVERGED, ERROR_BOUND, norm, t
    for i in range(2 * size):
        if not math.isfinite(state[_HEADER + i]):  # the output is still valid
            state[_HALT], state[_HALT_T], state[_HALT_VALUE] = NON_FINITE, t + h, t + h
    return OK, NO_REASON, np.nan, t


@_allocating
def _reference(j_mat, tolerance, info):
    """(full rank, cond(J)) by the reference's singular values; they go to info[3:]."""
    singular = singular_values_of(j_mat)
    for i in range(min(singular.size, info.size - 3)):
        info[3 + i] = singular[i]
    cond = singular[0] / singular[-1] if singular[-1] > 0 else np.inf
    return singular[-1] > tolerance * max(singular[0], 1.0), cond


@_jit
def _exact_body(tolerance, q_mat, p, j_mat, b, t, w, info, n, m):
    """The rank-checked KKT solve, Y into w[N (N + 2):] (module docstring)."""
    size = n + m
    rhs, g, trace = size * (size + 2), size * (size + 10), 0.0
    for i in range(m):  # J J', as singular_values_of forms it
        for k in range(m):
            w[g + i * m + k] = 0.0
            for c in range(n):
                w[g + i * m + k] += j_mat[i, c] * j_mat[k, c]
        trace += w[g + i * m + i]
    for i in range(m):  # J J' - (tol^2 + 1e-12) max(trace, 1) I
        w[g + i * m + i] -= (tolerance * tolerance + _CERTIFY) * max(trace, 1.0)
    if not _cholesky(w, g, m, 0.0, rhs) and not _reference(j_mat, tolerance, info)[0]:
        return FAILED, RANK_DEFICIENT, float(m), t
    for i in range(size):
        w[rhs + i] = -p[i] if i < n else b[i - n]
    if _factor(q_mat, j_mat, q_mat, j_mat, 0.0, w, n, m):
        _solve(w, n, m, w, rhs)
    elif not _lapack(q_mat, j_mat, q_mat, j_mat, 0.0, w, rhs):
        return FAILED, KKT_SINGULAR, np.nan, t
    return OK, NO_REASON, np.nan, t


@_kernel
def _exact(tolerance, q_mat, p, j_mat, b, t, w, info):
    if q_mat.shape[0] == 6 and j_mat.shape[0] == 3:  # unrolled for a 6-joint arm
        return _exact_body(tolerance, q_mat, p, j_mat, b, t, w, info, 6, 3)
    return _exact_body(tolerance, q_mat, p, j_mat, b, t, w, info, q_mat.shape[0], j_mat.shape[0])


@_kernel
def _finish(result, w, x, lam, info, exact):
    """NaN x, lam and the info of a failed result; an exact solve's Y into x, lam."""
    status, n, m, y = result[0], x.size, lam.size, (x.size + lam.size) * (x.size + lam.size + 2)
    for i in range(n + m if status != OK or exact else 0):
        (x if i < n else lam)[i if i < n else i - n] = np.nan if status != OK else w[y + i]
    numbers = (float(result[1]), float(result[2]), float(result[3]))
    for i in range(min(3, info.size) if status != OK else 0):
        info[i] = numbers[i]
    return status


@_kernel
def step(
    code, params, q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db, t, h, state, work, x, lam, info
) -> int:
    """One control step (``code`` NEURAL or EXACT) at t [s] over the period h [s]: the
    solution into (x, lam), the status OK, DIVERGED or FAILED (info: module docstring)."""
    n, m, data = q_mat.shape[0], j_mat.shape[0], (q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db)
    if code == EXACT:
        result = _exact(params[0], q_mat, p, j_mat, b, t, work, info)
    elif n == 6 and m == 3:  # unrolled for a 6-joint arm
        result = _neural(params, data, t, h, state, work, x, lam, 6, 3)
    else:
        result = _neural(params, data, t, h, state, work, x, lam, n, m)
    return _finish(result, work, x, lam, info, code == EXACT)


@_kernel
def exact_solve(params, q_mat, p, j_mat, b, work, x_out, lam_out) -> int:
    """(x, lam) of the rank-checked KKT solve (EXACT params): OK, or FAILED and NaN."""
    result = _exact(params[0], q_mat, p, j_mat, b, np.nan, work, work[:0])
    return _finish(result, work, x_out, lam_out, work[:0], True)


@_kernel
def reset(code, params, q_mat, p, j_mat, b, y0_mode, y0, state, work, info) -> int:
    """Start a task on step0 (Q, p, J, b): Y = 0 (y0_mode 0), step0's exact solution (1;
    SINGULAR if none) or y0 (2; FAILED unless n + m finite numbers), integral 0 (exact: OK)."""
    size, neural = q_mat.shape[0] + j_mat.shape[0], code == NEURAL
    result, exact = (OK, NO_REASON, np.nan, np.nan), neural and y0_mode == 1
    result = _exact(RANK_TOLERANCE, q_mat, p, j_mat, b, np.nan, work, info) if exact else result
    good = not neural or y0_mode != 2 or y0.size == size
    for i in range(state.size if neural else 0):
        state[i] = np.nan if i in (_HALT_T, _HALT_VALUE, _STABLE_H) else 0.0
        if _HEADER <= i < _HEADER + size and good and y0_mode != 0:
            state[i] = work[size * (size + 2) + i - _HEADER] if y0_mode == 1 else y0[i - _HEADER]
            good = y0_mode == 1 or math.isfinite(state[i])
    result = (FAILED, BAD_Y0, float(size), np.nan) if result[0] == OK and not good else result
    if neural and result[0] == OK:
        state[_READY] = 1.0
    status = _finish(result, work, work[:0], work[:0], info, False)
    return SINGULAR if status != OK and result[1] != BAD_Y0 else status


@_kernel
def condition_number(j_mat) -> float:
    """sigma_max / sigma_min of J as ``QPStep.condition_j``: by the closed-form eigenvalues
    of J J' (m = 3, not near-degenerate, sigma ratio above 1e-4), else the reference's."""
    if j_mat.shape[0] == 3:
        a = b = c = d = e = f = 0.0
        for k in range(j_mat.shape[1]):
            u, v, z = j_mat[0, k], j_mat[1, k], j_mat[2, k]
            a, b, c, d, e, f = a + u * u, b + v * v, c + z * z, d + u * v, e + u * z, f + v * z
        q, off = (a + b + c) / 3, d * d + e * e + f * f
        p = math.sqrt(((a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2 * off) / 6) + 1e-300
        a, b, c, d, e, f = (a - q) / p, (b - q) / p, (c - q) / p, d / p, e / p, f / p
        r = (a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e)) / 2
        angle = math.acos(min(max(r, -1.0), 1.0)) / 3
        low = q + 2 * p * math.cos(angle + 2 * math.pi / 3)
        if abs(r) < 1 - 1e-6 and low > 1e-8 * max(3 * q, 1.0):
            return math.sqrt(q + 2 * p * math.cos(angle)) / math.sqrt(low)
    return _reference(j_mat, 0.0, j_mat[0, :0])[1]


def message(
    code: int, status: int, reason: int, t: float, info: np.ndarray, params: np.ndarray, name: str
) -> str:
    """The message of the reference's failed Result (after ``reset``: of the failed first
    step the harness records, "reset() raised ..."); ``t``: used where info has none."""
    when = float(info[2]) if len(info) > 2 and math.isfinite(info[2]) else float(t)
    value = float(info[1]) if len(info) > 1 else math.nan
    count = int(value) if reason in (RANK_DEFICIENT, BAD_Y0) else 0
    if reason == RANK_DEFICIENT and len(info) < 3 + count:  # no singular values: no message
        raise ValueError(f"info has {len(info)} entries; this message needs {3 + count}")
    head, rk4 = f"{name} diverged at t={when:.6g} s: ", code == NEURAL and params[_RK4] != 0.0
    raised = "reset() raised " if code == NEURAL else ""  # a neural solver: from reset only
    singular = f"{raised}SingularStepError: t={when:.6g} s: "
    texts = {
        UNSTABLE: f"{head}{'RK4' if rk4 else 'explicit Euler'} unstable, h nu1 phi'(0) = "
        f"{value:.3g} >= {2.785 if rk4 else 2.0:g} (use a shorter period, more substeps or rk4)",
        ERROR_BOUND: f"{head}||E|| = {value:.3g} > {float(params[_BOUND % len(params)]):g}",
        NON_FINITE: f"{head}non-finite state",
        NOT_RESET: f"{name}: reset() was not called before solve()",
        NON_FINITE_RHS: "LinAlgError: Array must not contain infs or NaNs.",
        LINALG_SINGULAR: "LinAlgError: Matrix is singular to machine precision.",
        KKT_SINGULAR: f"{singular}the KKT matrix is singular (Q is not positive definite on the "
        "null space of J)",
        RANK_DEFICIENT: f"{singular}J is rank deficient (singular values "
        f"{np.array(info[3 : 3 + count], dtype=float)}); the constraint rows are dependent, "
        "e.g. the arm is at a singular pose",
        BAD_Y0: f"{raised}ConfigError: solver {name!r}: y0 must be {count} finite numbers",
    }
    return texts.get(reason, f"{name}: compiled step failed (status {status}, reason {reason})")
