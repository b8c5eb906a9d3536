"""Hybrid Torque scheme (joint-acceleration level), REFERENCE.md section 3.

    x = ddq,  cost 1/2 (mu ||ddq + S||^2 + (1 - mu) ||tau||^2),  tau = M ddq + h
    S = (xi1 + xi2) dq + xi1 xi2 (q - q0)
    Q = mu I + (1 - mu) M'M,   p = mu S + (1 - mu) M'h
    J = J(q),   b = ddR - dJ dq + alpha (dR - J dq) + beta (R - F(q))

Rates: dM = C + C' (Pinocchio's Coriolis matrix), dh from the RNEA derivatives,
dS = (xi1 + xi2) ddq + xi1 xi2 dq; all analytic except d(dJ dq)/dt inside db, which
is a central difference along the motion (q +- eps dq, dq +- eps ddq) with eps = 1e-6 s
and is named in ``QPStep.finite_difference``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pinocchio as pin

from problems.paths import Path
from problems.robots import Robot
from problems.schemes.base import Scheme, check_gain
from problems.step import QPStep, exact_solution, new_buffers

#: Time step of the central difference of dJ dq along the motion [s].
DRIFT_RATE_EPS = 1e-6


_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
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
def _terms(q, dq, q_ref, position, jac6, jac6_rate, mass_upper, bias, path, gains, out):
    """Fill Q, p, J, b, dJ (out: square, rows, rhs as in QPStep.from_buffers, and the full
    M in square[2]) from Pinocchio's outputs (crba/RNEA fill only M's upper triangle);
    False when the state is not finite."""
    square, rows, rhs = out
    n = q.size
    if not math.isfinite(q.sum() + dq.sum()):
        return False
    mu, alpha, beta, xi1, xi2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    mass = square[2]
    for i in range(n):
        for k in range(n):
            mass[i, k] = mass_upper[i, k] if k >= i else mass_upper[k, i]
    J, dJ = rows[2:5], rows[5:8]
    J[:] = jac6[:3]
    dJ[:] = jac6_rate[:3]
    square[0] = (1 - mu) * _tmatmul(mass, mass)
    for i in range(n):
        square[0, i, i] += mu
    s = (xi1 + xi2) * dq + xi1 * xi2 * (q - q_ref)
    rows[0] = mu * s + (1 - mu) * _matvec(mass.T, bias)
    velocity_error = path[1] - _matvec(J, dq)
    rhs[0] = path[2] - _matvec(dJ, dq) + alpha * velocity_error + beta * (path[0] - position)
    return True


@_jit
def _rate_terms(
    q, dq, ddq, bias, bias_dq, bias_ddq, coriolis, ahead, behind, eps, path, gains, out
):
    """Fill dQ, dp, db (out as in _terms, which filled the rest); dM = C + C', dh =
    dh/dq dq + dh/ddq ddq, d(dJ dq)/dt from the two drift evaluations ahead and behind
    along the motion."""
    square, rows, rhs = out
    mass, J, dJ = square[2], rows[2:5], rows[5:8]
    mu, alpha, beta, xi1, xi2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    mass_rate = coriolis + coriolis.T
    bias_rate = _matvec(bias_dq, dq) + _matvec(bias_ddq, ddq)
    ds = (xi1 + xi2) * ddq + xi1 * xi2 * dq
    cross = _tmatmul(mass_rate, mass)
    square[1] = (1 - mu) * (cross + cross.T)
    rows[1] = mu * ds + (1 - mu) * (_matvec(mass_rate.T, bias) + _matvec(mass.T, bias_rate))
    drift = _matvec(dJ, dq)
    velocity_error = path[1] - _matvec(J, dq)
    drift_rate = (ahead - behind) / (2 * eps)
    rhs[1] = (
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
    ) -> None:
        super().__init__(robot, path, q_ref)
        self.mu = check_gain(self.name, "mu", mu, upper=1.0)
        self.alpha = check_gain(self.name, "alpha", alpha)
        self.beta = check_gain(self.name, "beta", beta)
        self.xi1 = check_gain(self.name, "xi1", xi1)
        self.xi2 = check_gain(self.name, "xi2", xi2)
        self._gains = np.array([self.mu, self.alpha, self.beta, self.xi1, self.xi2])

    def params(self) -> dict[str, float]:
        return {
            "mu": self.mu,
            "alpha": self.alpha,
            "beta": self.beta,
            "xi1": self.xi1,
            "xi2": self.xi2,
        }

    def _drift(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """dJ dq: the end-effector acceleration at zero joint acceleration [m/s^2]."""
        robot = self.robot
        pin.forwardKinematics(robot.model, robot.data, q, dq, robot._zero)
        return pin.getFrameClassicalAcceleration(
            robot.model, robot.data, robot.frame_id, _LWA
        ).linear

    def pose(
        self, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None = None
    ) -> QPStep:
        """The QP at (t, q, dq). The rates need the joint acceleration: ``ddq`` when
        given, otherwise the exact solution of this step's own QP (the acceleration the
        scheme itself commands)."""
        robot = self.robot
        model, data = robot.model, robot.data
        q, dq = robot._q(q), robot._q(dq)
        path = self.path.table(t)
        position, jac, jac_rate = robot._point_kinematics(q, dq)
        bias_dq, bias_ddq, mass = pin.computeRNEADerivatives(model, data, q, dq, robot._zero)
        bias = data.tau
        coriolis = pin.computeCoriolisMatrix(model, data, q, dq)
        n = robot.n
        rows, rhs = new_buffers(n, 3)
        out = (np.empty((3, n, n)), rows, rhs)  # square = [Q; dQ; M]
        args = (position, jac, jac_rate, mass, bias, path, self._gains, out)
        if not _terms(q, dq, self.q_ref, *args):
            raise ValueError(f"{self.name}: the joint state is not finite (q={q}, dq={dq})")
        square, exact = out[0], None
        if ddq is None:
            # The step's own exact solution (Q, p, J, b are filled): kept in the step.
            exact = exact_solution(t, square[0], rows[0], rows[2:5], rhs[0])
            ddq = exact[0]
        else:
            ddq = robot._q(ddq)
        eps = DRIFT_RATE_EPS
        ahead = self._drift(q + eps * dq, dq + eps * ddq).copy()
        behind = self._drift(q - eps * dq, dq - eps * ddq)
        _rate_terms(
            q, dq, ddq, bias, bias_dq, bias_ddq, coriolis, ahead, behind, eps, path,
            self._gains, out,
        )  # fmt: skip
        square.setflags(write=False)
        return QPStep.from_buffers(
            float(t), square[0], square[1], rows, rhs, finite_difference=("db: d(dJ dq)/dt",),
            exact=exact,
        )  # fmt: skip

    def advance(
        self, q: np.ndarray, dq: np.ndarray, x: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Semi-implicit Euler: dq + h x, then q + h (dq + h x)."""
        dq_next = dq + h * x
        return q + h * dq_next, dq_next
