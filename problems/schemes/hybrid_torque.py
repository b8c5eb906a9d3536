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

import numpy as np
import pinocchio as pin

from problems.paths import Path
from problems.robots import Robot
from problems.schemes.base import Scheme, check_gain
from problems.step import QPStep

#: Time step of the central difference of dJ dq along the motion [s].
DRIFT_RATE_EPS = 1e-6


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
        self._identity = np.eye(robot.n)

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
        pin.forwardKinematics(robot.model, robot.data, q, dq, np.zeros(robot.n))
        acc = pin.getFrameClassicalAcceleration(
            robot.model, robot.data, robot.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return acc.linear.copy()

    def pose(
        self, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None = None
    ) -> QPStep:
        """The QP at (t, q, dq). The rates need the joint acceleration: ``ddq`` when
        given, otherwise the exact solution of this step's own QP (the acceleration the
        scheme itself commands)."""
        q, dq = self._state(q, dq)
        robot, mu = self.robot, self.mu
        r, dr, ddr, dddr = self.path.derivatives(t)
        position, jac, jac_rate = robot.point_kinematics(q, dq)
        mass, mass_rate, bias, bias_dq, bias_ddq = robot.dynamics(q, dq)
        k1, k2 = self.xi1 + self.xi2, self.xi1 * self.xi2
        s = k1 * dq + k2 * (q - self.q_ref)
        drift = jac_rate @ dq
        mass_t = mass.T
        Q = mu * self._identity + (1 - mu) * (mass_t @ mass)
        p = mu * s + (1 - mu) * (mass_t @ bias)
        velocity_error = dr - jac @ dq
        b = ddr - drift + self.alpha * velocity_error + self.beta * (r - position)
        if ddq is None:
            zeros_n, zeros_mn = np.zeros_like(Q), np.zeros_like(jac)
            ddq = QPStep(t, Q, p, jac, b, zeros_n, p * 0, zeros_mn, b * 0).exact()[0]
        else:
            ddq = robot._q(ddq)

        bias_rate = bias_dq @ dq + bias_ddq @ ddq
        ds = k1 * ddq + k2 * dq
        eps = DRIFT_RATE_EPS
        drift_rate = (
            self._drift(q + eps * dq, dq + eps * ddq) - self._drift(q - eps * dq, dq - eps * ddq)
        ) / (2 * eps)
        cross = mass_rate.T @ mass
        dQ = (1 - mu) * (cross + cross.T)
        dp = mu * ds + (1 - mu) * (mass_rate.T @ bias + mass_t @ bias_rate)
        db = dddr - drift_rate + self.alpha * (ddr - drift - jac @ ddq) + self.beta * velocity_error
        return QPStep(
            t=float(t), Q=Q, p=p, J=jac, b=b, dQ=dQ, dp=dp, dJ=jac_rate, db=db,
            finite_difference=("db: d(dJ dq)/dt",),
        )  # fmt: skip

    def advance(
        self, q: np.ndarray, dq: np.ndarray, x: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Semi-implicit Euler: dq + h x, then q + h (dq + h x)."""
        dq_next = dq + h * x
        return q + h * dq_next, dq_next
