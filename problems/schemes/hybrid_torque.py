"""Hybrid Torque scheme (joint-acceleration level), docs/model.md section 3.

    x = ddq,  cost 1/2 (mu ||ddq + S||^2 + (1 - mu) ||tau||^2),  tau = M ddq + h
    S = (xi1 + xi2) dq + xi1 xi2 (q - q0)
    Q = mu I + (1 - mu) M'M,   p = mu S + (1 - mu) M'h
    J = J(q),   b = ddR - dJ dq + alpha (dR - J dq) + beta (R - F(q))

Rates: dM = C + C' (Pinocchio's Coriolis matrix), dh from the RNEA derivatives,
dS = (xi1 + xi2) ddq + xi1 xi2 dq; all analytic except d(dJ dq)/dt inside db, which
is a central difference along the motion (q +- eps dq, dq +- eps ddq) with eps = 1e-6 s
and is named in ``QPStep.finite_difference``.

With ``limits`` (off by default), the bounds lb = max(-ddq_max, k (-dq_max - dq),
k^2 (q_min - q) - 2 k dq), ub likewise, and their rates (docs/model.md section 11.4).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from problems.layout import StepLayout, square_views, views
from problems.limits import DEFAULT_LIMIT_GAIN, JointLimits, acceleration_bounds
from problems.paths import Path
from problems.robots import Robot
from problems.schemes.base import Scheme, check_gain
from problems.schemes.repetitive_motion import packed_path, path_table
from problems.step import QPStep

#: Time step of the central difference of dJ dq along the motion [s].
DRIFT_RATE_EPS = 1e-6
#: The rate term obtained by that difference (``QPStep.finite_difference``).
_FINITE_DIFFERENCE = ("db: d(dJ dq)/dt",)


_jit = numba.njit(cache=True, nogil=True)


@_jit
def _matvec(a, x):
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            out[i] += a[i, k] * x[k]
    return out


@_jit
def _tmatmul(a, b):
    """a' b."""
    out = np.zeros((a.shape[1], b.shape[1]))
    for i in range(a.shape[1]):
        for j in range(b.shape[1]):
            for k in range(a.shape[0]):
                out[i, j] += a[k, i] * b[k, j]
    return out


@_jit
def _shifted(q, dq, ddq, eps):
    """[q + eps dq; dq + eps ddq; q - eps dq; dq - eps ddq] (4, n): the states ahead of and
    behind (q, dq) along the motion, as numpy's q + eps * dq etc. give them."""
    out = np.empty((4, q.size))
    for i in range(q.size):
        out[0, i] = q[i] + eps * dq[i]
        out[1, i] = dq[i] + eps * ddq[i]
        out[2, i] = q[i] - eps * dq[i]
        out[3, i] = dq[i] - eps * ddq[i]
    return out


@_jit
def terms(q, dq, q_ref, position, jac6, jac6_rate, mass_upper, bias, path, gains, out):
    """Fill Q, p, J, b, dJ and the full M (out: a StepLayout's square = [Q; dQ; M], rows
    and rhs) from Pinocchio's outputs (RNEA fills only M's upper triangle; the first m
    rows of the frame Jacobian and its rate are the position's); False when the state
    is not finite."""
    square, rows, rhs = out
    Q, _, scratch = square_views(square)
    p, _, J, dJ, b, _ = views(rows, rhs)
    n, m, mass = q.size, b.size, scratch[0]
    if not math.isfinite(q.sum() + dq.sum()):
        return False
    mu, alpha, beta, xi1, xi2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    for i in range(n):
        for k in range(n):
            mass[i, k] = mass_upper[i, k] if k >= i else mass_upper[k, i]
    J[:] = jac6[:m]
    dJ[:] = jac6_rate[:m]
    Q[:] = (1 - mu) * _tmatmul(mass, mass)
    for i in range(n):
        Q[i, i] += mu
    s = (xi1 + xi2) * dq + xi1 * xi2 * (q - q_ref)
    p[:] = mu * s + (1 - mu) * _matvec(mass.T, bias)
    velocity_error = path[1] - _matvec(J, dq)
    b[:] = path[2] - _matvec(dJ, dq) + alpha * velocity_error + beta * (path[0] - position)
    return True


@_jit
def _rate_terms(
    q, dq, ddq, bias, bias_dq, bias_ddq, coriolis, ahead, behind, eps, path, gains, out
):
    """Fill dQ, dp, db (out as in terms, which filled the rest); dM = C + C', dh =
    dh/dq dq + dh/ddq ddq, d(dJ dq)/dt from the two drift evaluations ahead and behind
    along the motion."""
    mass_rate = coriolis + coriolis.T
    bias_rate = _matvec(bias_dq, dq) + _matvec(bias_ddq, ddq)
    rate_terms_from(q, dq, ddq, bias, mass_rate, bias_rate, ahead, behind, eps, path, gains, out)
    return True


@_jit
def rate_terms_from(q, dq, ddq, bias, mass_rate, bias_rate, ahead, behind, eps, path, gains, out):
    """:func:`_rate_terms` given dM/dt (n, n) and dh/dt (n,) themselves: the compiled
    engine (:mod:`problems.schemes.compiled`) computes them in its own kernels and shares
    the rest of the arithmetic with the reference engine through this function."""
    square, rows, rhs = out
    _, dQ, scratch = square_views(square)
    _, dp, J, dJ, _, db = views(rows, rhs)
    mass = scratch[0]
    mu, alpha, beta, xi1, xi2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    ds = (xi1 + xi2) * ddq + xi1 * xi2 * dq
    cross = _tmatmul(mass_rate, mass)
    dQ[:] = (1 - mu) * (cross + cross.T)
    dp[:] = mu * ds + (1 - mu) * (_matvec(mass_rate.T, bias) + _matvec(mass.T, bias_rate))
    drift = _matvec(dJ, dq)
    velocity_error = path[1] - _matvec(J, dq)
    drift_rate = (ahead - behind) / (2 * eps)
    db[:] = (
        path[3] - drift_rate + alpha * (path[2] - drift - _matvec(J, ddq)) + beta * velocity_error
    )
    return True


class HybridTorque(Scheme):
    """Acceleration-level tracking that trades joint torque against a return to theta0.

    The paper gives no values for the gains; the defaults below are ours, chosen before
    any result was seen: critically damped task-error dynamics with natural frequency
    10 rad/s (alpha = 20 [1/s], beta = 100 [1/s^2]), a return to theta0 with poles
    -4 and -6 [1/s], and equal weight on the two cost terms (mu = 0.5).

    Parameters
    ----------
    robot, path
        The arm and the desired end-effector path [m].
    mu
        Weight in [0, 1] of the acceleration term against the torque term.
    alpha, beta
        Velocity [1/s] and position [1/s^2] feedback gains of the task error.
    xi1, xi2
        Poles of the joint return to theta0, ddq = -S [1/s].
    q_ref
        theta0; default ``robot.q0``.
    limits
        Joint limits to pose as bounds on x = ddq (e.g. ``robot.limits``, or scaled);
        None (default): no bounds, every step exactly as without this option.
    limit_gain
        k [1/s] > 0: the velocity limit is approached with rate k and the angle limit
        with the critically damped poles -k, -k (default 20; docs/model.md section 11.4).
    relax
        The relaxed variant's slack weight w > 0 (docs/model.md section 11.6): x becomes
        [x; s] with J x - s = b and the cost w/2 s's added, so that tracking degrades
        instead of the step being infeasible; None (default): hard task constraints.
    """

    name = "hybrid-torque"
    level = "acceleration"

    def __init__(
        self,
        robot: Robot,
        path: Path,
        mu: float = 0.5,
        alpha: float = 20.0,
        beta: float = 100.0,
        xi1: float = 4.0,
        xi2: float = 6.0,
        q_ref: np.ndarray | None = None,
        limits: JointLimits | None = None,
        limit_gain: float = DEFAULT_LIMIT_GAIN,
        relax: float | None = None,
    ) -> None:
        super().__init__(robot, path, q_ref)
        self._init_limits(limits, limit_gain, relax)
        self.mu = check_gain(self.name, "mu", mu, upper=1.0)
        self.alpha = check_gain(self.name, "alpha", alpha)
        self.beta = check_gain(self.name, "beta", beta)
        self.xi1 = check_gain(self.name, "xi1", xi1)
        self.xi2 = check_gain(self.name, "xi2", xi2)
        self._gains = np.array([self.mu, self.alpha, self.beta, self.xi1, self.xi2])
        self._layout = StepLayout(robot.n, self.m, squares=3)  # [Q; dQ; M]
        self._path = packed_path(path)
        # Whether the limits bound x at all (a chain's own limits do not): if not, the
        # step's unbounded solution is still its exact one.
        self._bounding = limits is not None and bool(
            np.isfinite([limits.q_min, limits.q_max, limits.dq_max, limits.ddq_max]).any()
        )

    def params(self) -> dict[str, float]:
        return {
            "mu": self.mu,
            "alpha": self.alpha,
            "beta": self.beta,
            "xi1": self.xi1,
            "xi2": self.xi2,
            **self._limit_params(),
        }

    def pose(
        self, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None = None
    ) -> QPStep:
        """The QP at (t, q, dq). The rates need the joint acceleration: ``ddq`` when
        given, otherwise the exact solution of this step's own QP without its bounds
        (the acceleration the scheme itself commands while no bound is active; kept as
        the step's exact solution only when the step has no finite bound)."""
        robot, layout = self.robot, self._layout
        q, dq = robot.joint_vector(q), robot.joint_vector(dq)
        packed = self._path  # the path's compiled table in one short call, where it has one
        path = self.path.table(t) if packed is None else path_table(float(t), packed)
        position, jac, jac_rate = robot.kinematics_terms(q, dq)
        mass, bias, bias_dq, bias_ddq, coriolis = robot.dynamics_terms(q, dq)
        out = layout.buffers()
        args = (position, jac, jac_rate, mass, bias, path, self._gains, out)
        if not terms(q, dq, self.q_ref, *args):
            raise ValueError(f"{self.name}: the joint state is not finite (q={q}, dq={dq})")
        exact = None
        if ddq is None:
            # The step's own exact solution (Q, p, J, b are filled): kept in the step.
            exact = layout.solve(t, out)
            ddq = exact[0]
        else:
            ddq = robot.joint_vector(ddq)
        eps = DRIFT_RATE_EPS
        shifted = _shifted(q, dq, ddq, eps)  # q +- eps dq, dq +- eps ddq in one call
        ahead = robot.drift(shifted[0], shifted[1]).copy()
        behind = robot.drift(shifted[2], shifted[3])
        _rate_terms(
            q, dq, ddq, bias, bias_dq, bias_ddq, coriolis, ahead, behind, eps, path,
            self._gains, out,
        )  # fmt: skip
        fd = _FINITE_DIFFERENCE
        if self.limits is None:  # the call as it was before limits existed
            return self._posed(layout.step(float(t), out, finite_difference=fd, exact=exact))
        bounds = acceleration_bounds(self.limits, self.limit_gain, q, dq, ddq)
        if self._bounding:
            exact = None  # the unbounded solution need not be this bounded step's
        step = layout.step(float(t), out, finite_difference=fd, exact=exact, bounds=bounds)
        return self._posed(step)

    def advance(
        self, q: np.ndarray, dq: np.ndarray, x: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Semi-implicit Euler: dq + h x, then q + h (dq + h x) (x without the relaxed
        variant's slacks)."""
        dq_next = dq + h * self._joints(x)
        return q + h * dq_next, dq_next
