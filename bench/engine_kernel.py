"""The compiled engine's rollout: a whole closed-loop task in one numba call.

Per control step k (t = k h), as the reference engine's closed loop does
(:func:`bench.job._closed_loop`):

1. pose the noise-free step at the true state (q, dq, and the previous applied ddq for
   the acceleration-level scheme): :func:`problems.schemes.compiled.pose`;
2. the step the solver receives: rate noise added to dZ = [-dp; db], value noise to
   Z = [-p; b] (DeltaN's first n components subtract from p), or the step posed again at
   the measured angles q + DeltaN[:n] (state noise);
3. at k = 0 reset the solver on that step, then one solver step
   (:func:`solvers.compiled.step`);
4. the metrics on the noise-free step (:mod:`bench.metrics`' definitions): x* by the
   rank-checked exact KKT solve, ||x - x*||, the residuals, cond(J), F(q) - R(t), the
   drift ||q - q0|| and the robot's own limit violations;
5. if the solver failed the cell ends; else the scheme's state update (explicit Euler for
   the velocity level, semi-implicit Euler for the acceleration level) and ddq =
   (dq_next - dq) / h.

Every step's scalar metrics are kept (the summary reduces them); the vectors q, dq,
ddq, x only at the recorded steps (k a multiple of ``record_every``, and the last).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from problems.schemes import compiled as compiled_schemes
from solvers import compiled as compiled_solvers

_jit = numba.njit(cache=True, nogil=True)
#: Inlined: a call passing tuples of arrays costs a reference count operation per array.
_inline = numba.njit(cache=True, nogil=True, inline="always")

#: Columns of the per-step scalar table the rollout fills.
SCALARS = (
    "x_err", "residual", "primal_res", "dual_res", "cond_j", "pos_err_x", "pos_err_y",
    "pos_err_z", "pos_err", "drift", "q_violation", "dq_violation",
)  # fmt: skip
(_XERR, _RES, _PRIMAL, _DUAL, _COND, _PEX, _PEY, _PEZ, _POS, _DRIFT, _QV, _DQV) = range(
    len(SCALARS)
)
#: Noise channel codes.
NO_NOISE, RATE, VALUE, STATE = 0, 1, 2, 3
#: Step status codes beyond the solver's own (:mod:`solvers.compiled`): the state was not
#: finite when posing (the reference raises there: a "failed" step).
NOT_FINITE = 100


@_inline
def _copy_rows(src, dst):
    """Copy a posed step's rows and rhs from src into dst (rate and value noise change
    only them: the noisy step shares the noise-free step's square)."""
    dst.rows[:] = src.rows
    dst.rhs[:] = src.rhs


@_inline
def _perturb(rows, rhs, delta, top, bottom):
    """Rows ``top`` (p or dp) and ``bottom`` (b or db) of a step: Z = [-p; b], so
    DeltaN's first n components subtract from p (dp), the rest add to b (db)."""
    n, m = rows.shape[1], rhs.shape[1]
    for i in range(n):
        rows[top, i] = rows[top, i] - delta[i]
    for i in range(m):
        rhs[bottom, i] = rhs[bottom, i] + delta[n + i]


@_inline
def _metrics(clean, x, lam, exact_params, exact_work, x_star, lam_star, row):
    """Write the accuracy metrics of (x, lam) on the noise-free step into ``row``."""
    q_mat, p, j_mat, b, _, _, _, _ = compiled_schemes.step_arrays(clean)
    n, m = p.size, b.size
    status = compiled_solvers.exact_solve(exact_params, q_mat, p, j_mat, b, exact_work,
                                          x_star, lam_star)  # fmt: skip
    primal = 0.0
    for i in range(m):
        value = -b[i]
        for k in range(n):
            value += j_mat[i, k] * x[k]
        primal += value * value
    dual = 0.0
    for k in range(n):
        value = p[k]
        for j in range(n):
            value += q_mat[k, j] * x[j]
        for i in range(m):
            value += j_mat[i, k] * lam[i]
        dual += value * value
    row[_PRIMAL], row[_DUAL] = math.sqrt(primal), math.sqrt(dual)
    row[_RES] = math.hypot(row[_PRIMAL], row[_DUAL])
    if status != compiled_solvers.OK:
        row[_XERR] = np.nan
        return
    error = 0.0
    for k in range(n):
        error += (x[k] - x_star[k]) ** 2
    row[_XERR] = math.sqrt(error)


@_jit
def rollout(
    scheme, solver_code, solver_params, exact_params, y0_mode, y0, noise, channel, q0, h,
    record_every, limits, scalars, status, info, recorded_q, recorded_dq, recorded_ddq,
    recorded_x,
):  # fmt: skip
    """Run one closed-loop cell of ``scalars.shape[0]`` steps; return the number of
    steps run (the cell ends at its first failed step, whose status is kept).

    ``scheme``: :class:`problems.schemes.compiled.CompiledScheme`; ``solver_code``,
    ``solver_params``: the solver's :class:`solvers.compiled.CompiledStep`; ``y0_mode``,
    ``y0``: how the solver starts (:func:`solvers.compiled.reset`); ``noise`` (K, size):
    DeltaN at every step time (size n + m on the rate and value channels, n on the state
    channel); ``limits`` = (q_min, q_max, dq_max) of the robot [rad, rad/s]. Outputs:
    ``scalars`` (K, len(SCALARS)), ``status`` (K,) and ``info`` (K, 2) per step, and the
    recorded vectors (K // record_every + 2, n): row j holds step j * record_every, the
    last row the last step run.
    """
    steps = scalars.shape[0]
    n, m = q0.size, 3
    acceleration_level = scheme[0] == compiled_schemes.HYBRID_TORQUE
    clean = compiled_schemes.pose_buffers(n, m)
    noisy = compiled_schemes.pose_buffers(n, m)
    if not acceleration_level:  # Q = I, dQ = 0 at every step
        for buffers in (clean, noisy):
            for i in range(n):
                buffers.square[0, i, i] = 1.0
    state = np.zeros(compiled_solvers.state_size(solver_code, n, m))
    work = np.zeros(compiled_solvers.work_size(solver_code, n, m))
    exact_work = np.zeros(compiled_solvers.work_size(compiled_solvers.EXACT, n, m))
    x, lam = np.zeros(n), np.zeros(m)
    x_star, lam_star = np.zeros(n), np.zeros(m)
    q, dq, ddq = q0.copy(), np.zeros(n), np.zeros(n)
    measured = np.zeros(n)
    q_min, q_max, dq_max = limits
    last = recorded_q.shape[0] - 1
    count = 0
    for k in range(steps):
        t = k * h
        count = k + 1
        row = scalars[k]
        if not compiled_schemes.pose(scheme, t, q, dq, ddq, clean):
            status[k] = NOT_FINITE
            row[:] = np.nan
            break
        # F(q) - R(t), the drift and the limit violations at the true state
        total = 0.0
        for i in range(3):
            row[_PEX + i] = clean.position[i] - clean.table[0, i]
            total += row[_PEX + i] ** 2
        row[_POS] = math.sqrt(total)
        drift, q_violation, dq_violation = 0.0, -np.inf, -np.inf
        for i in range(n):
            drift += (q[i] - q0[i]) ** 2
            q_violation = max(q_violation, q_min[i] - q[i], q[i] - q_max[i])
            dq_violation = max(dq_violation, abs(dq[i]) - dq_max[i])
        row[_DRIFT] = math.sqrt(drift)
        row[_QV], row[_DQV] = max(q_violation, 0.0), max(dq_violation, 0.0)
        if channel == STATE:
            for i in range(n):
                measured[i] = q[i] + noise[k, i]
            if not compiled_schemes.pose(scheme, t, measured, dq, ddq, noisy):
                status[k] = NOT_FINITE
                break
        else:
            _copy_rows(clean, noisy)
            if channel == RATE:
                _perturb(noisy.rows, noisy.rhs, noise[k], 1, 1)
            elif channel == VALUE:
                _perturb(noisy.rows, noisy.rhs, noise[k], 0, 0)
        square = noisy.square if channel == STATE else clean.square
        q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db = compiled_schemes.step_arrays_of(
            square, noisy.rows, noisy.rhs
        )
        code = compiled_solvers.OK
        if k == 0:
            code = compiled_solvers.reset(solver_code, solver_params, q_mat, p, j_mat, b,
                                          y0_mode, y0, state, work, info[k])  # fmt: skip
        if code == compiled_solvers.OK:
            code = compiled_solvers.step(
                solver_code, solver_params, q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db, t, h,
                state, work, x, lam, info[k],
            )  # fmt: skip
        status[k] = code
        slot = k // record_every if k % record_every == 0 else -1
        # cond(J) is a column of the recorded steps only: computed there (and at the last)
        if slot >= 0 or k == steps - 1 or code != compiled_solvers.OK:
            row[_COND] = compiled_solvers.condition_number(compiled_schemes.step_arrays(clean)[2])
        for target in (slot, last):
            if target >= 0:
                recorded_q[target] = q
                recorded_dq[target] = dq
        if code != compiled_solvers.OK:
            row[_XERR] = row[_RES] = row[_PRIMAL] = row[_DUAL] = np.nan
            for target in (slot, last):
                if target >= 0:
                    recorded_ddq[target] = np.nan
                    recorded_x[target] = np.nan
            break
        _metrics(clean, x, lam, exact_params, exact_work, x_star, lam_star, row)
        # the scheme's state update
        for i in range(n):
            if acceleration_level:
                dq_next = dq[i] + h * x[i]
                q[i] = q[i] + h * dq_next
            else:
                dq_next = x[i]
                q[i] = q[i] + h * x[i]
            ddq[i] = (dq_next - dq[i]) / h
            dq[i] = dq_next
        for target in (slot, last):
            if target >= 0:
                recorded_ddq[target] = ddq
                recorded_x[target] = x
    return count
