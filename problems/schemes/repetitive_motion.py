"""Repetitive Motion scheme (joint-velocity level), REFERENCE.md section 2.

    x = dq,  Q = I,  p = kappa (q - q0),  J = J(q),  b = dR + W (R - F(q))

Rates: dQ = 0, dp = kappa dq, dJ from Pinocchio, db = ddR + W (dR - J dq); all analytic.
(``drift_rate=False`` leaves kappa dq out of dp, as the authors' experiment-1 code does.)
"""

from __future__ import annotations

import numpy as np

from problems.errors import ConfigError
from problems.paths import Path
from problems.robots import Robot
from problems.schemes.base import Scheme, check_gain
from problems.step import QPStep


class RepetitiveMotion(Scheme):
    """Velocity-level tracking that pulls the joints back to theta0.

    Parameters
    ----------
    robot, path
        The arm and the desired end-effector path [m].
    kappa
        Weight of the joint drift term p = kappa (q - q0) [1/s]; the paper uses 6
        (starfish) and 5 (butterfly).
    feedback
        Position-feedback gain W [1/s] (a scalar times I); the paper's code uses 0.
    q_ref
        theta0; default ``robot.q0``.
    drift_rate
        Whether dp contains kappa dq (True, the correct rate); False reproduces the
        authors' experiment-1 MATLAB code (REFERENCE.md section 8).
    """

    name = "repetitive-motion"
    level = "velocity"

    def __init__(
        self,
        robot: Robot,
        path: Path,
        kappa: float = 6.0,
        feedback: float = 0.0,
        q_ref: np.ndarray | None = None,
        drift_rate: bool = True,
    ) -> None:
        super().__init__(robot, path, q_ref)
        if not isinstance(drift_rate, bool):
            raise ConfigError(
                f"scheme {self.name!r}: drift_rate must be true or false, got {drift_rate!r}"
            )
        self.drift_rate = drift_rate
        self.kappa = check_gain(self.name, "kappa", kappa)
        self.feedback = check_gain(self.name, "feedback", feedback)
        self._identity = np.eye(robot.n)
        self._zero = np.zeros((robot.n, robot.n))
        self._identity.setflags(write=False)
        self._zero.setflags(write=False)

    def params(self) -> dict[str, float]:
        return {"kappa": self.kappa, "feedback": self.feedback, "drift_rate": self.drift_rate}

    def pose(
        self, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None = None
    ) -> QPStep:
        q, dq = self._state(q, dq)
        r, dr, ddr = self.path(t)
        position, jac, jac_rate = self.robot.point_kinematics(q, dq)
        w = self.feedback
        return QPStep(
            t=float(t),
            Q=self._identity,
            p=self.kappa * (q - self.q_ref),
            J=jac,
            b=dr + w * (r - position),
            dQ=self._zero,
            dp=self.kappa * dq if self.drift_rate else np.zeros(self.n),
            dJ=jac_rate,
            db=ddr + w * (dr - jac @ dq),
        )

    def advance(
        self, q: np.ndarray, dq: np.ndarray, x: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Explicit Euler on the joint angles: q + h x, the new velocity being x."""
        return q + h * x, np.array(x, dtype=float)
