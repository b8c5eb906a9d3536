"""Repetitive Motion scheme (joint-velocity level), docs/model.md section 2.

    x = dq,  Q = I,  p = kappa (q - q0),  J = J(q),  b = dR + W (R - F(q))

Rates: dQ = 0, dp = kappa dq, dJ from Pinocchio, db = ddR + W (dR - J dq); all analytic.
(``drift_rate=False`` leaves kappa dq out of dp, as the authors' experiment-1 code does.)

With ``limits`` (off by default), the bounds lb = max(-dq_max, k (q_min - q)),
ub = min(dq_max, k (q_max - q)) and their rates (docs/model.md section 11.3).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from problems import paths
from problems.errors import ConfigError
from problems.layout import StepLayout, views
from problems.limits import DEFAULT_LIMIT_GAIN, JointLimits, velocity_bounds
from problems.paths import Path
from problems.robots import Robot
from problems.schemes.base import Scheme, check_gain
from problems.step import QPStep


@numba.njit(cache=True, nogil=True)
def terms(q, dq, q_ref, position, jac6, jac6_rate, path, kappa, w, drift_rate, rows, rhs):
    """Fill p, dp, J, dJ, b, db in a StepLayout's rows and rhs from Pinocchio's outputs
    (the first m rows of the frame Jacobian and its rate are the position's) and the
    path's (4, 3) table; False when the state is not finite. One compiled call: in
    numpy each 3-vector operation would cost more than the arithmetic, and filling
    given buffers avoids boxing six returned arrays."""
    p, dp, J, dJ, b, db = views(rows, rhs)
    n, m = q.size, b.size
    total = 0.0
    for k in range(n):
        total += q[k] + dq[k]
        p[k] = kappa * (q[k] - q_ref[k])
        dp[k] = kappa * dq[k] if drift_rate else 0.0
    if not math.isfinite(total):  # a NaN or inf propagates into the sum
        return False
    for i in range(m):
        drift = 0.0
        for k in range(n):
            J[i, k], dJ[i, k] = jac6[i, k], jac6_rate[i, k]
            drift += jac6[i, k] * dq[k]
        r, dr, ddr = path[0, i], path[1, i], path[2, i]
        b[i] = dr + w * (r - position[i])
        db[i] = ddr + w * (dr - drift)
    return True


@numba.njit(cache=True, nogil=True)
def _terms_at(t, q, dq, position, jac6, jac6_rate, params, path, rows, rhs):
    """:func:`terms` with the path's table computed here, at t [s] (one compiled call in
    place of two): ``params`` = [q_ref (n), kappa, W, drift_rate (1 or 0)] and ``path`` =
    [curve code, duration, size, start (2), origin (3)], the arguments of the path's
    compiled table (a path among :data:`problems.paths.CURVES`)."""
    n = q.size
    table = path_table(t, path)
    kappa, w, drift_rate = params[n], params[n + 1], params[n + 2] != 0.0
    return terms(q, dq, params[:n], position, jac6, jac6_rate, table, kappa, w, drift_rate,
                 rows, rhs)  # fmt: skip


def packed_path(path: Path) -> np.ndarray | None:
    """[curve code, duration, size, start (2), origin (3)] of a path whose table is
    compiled (:func:`_terms_at`'s and :func:`path_table`'s ``path``); None for any other
    path. Both schemes pose with it."""
    if path._code < 0:
        return None
    return np.concatenate([[path._code, path.duration, path.size], path._start, path.origin])


@numba.njit(cache=True, nogil=True)
def path_table(t, path):
    """``Path.table(t)``, the (4, 3) table R, dR, ddR, dddR at t [s], of a path packed by
    :func:`packed_path` (the same compiled table, in a call of two arguments)."""
    return paths._known_derivatives(int(path[0]), t, path[1], path[2], path[3:5], path[5:8])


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
        authors' experiment-1 MATLAB code (docs/model.md section 9).
    limits
        Joint limits to pose as bounds on x = dq (e.g. ``robot.limits``, or scaled);
        None (default): no bounds, every step exactly as without this option.
    limit_gain
        k [1/s] > 0 of the angle-limit bound k (q_min - q): a joint may approach its
        limit no faster than k times its distance to it (default 20, the authors' code's
        mu_p; docs/model.md section 11.3).
    relax
        The relaxed variant's slack weight w > 0 (docs/model.md section 11.6): x becomes
        [x; s] with J x - s = b and the cost w/2 s's added, so that tracking degrades
        instead of the step being infeasible; None (default): hard task constraints.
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
        limits: JointLimits | None = None,
        limit_gain: float = DEFAULT_LIMIT_GAIN,
        relax: float | None = None,
    ) -> None:
        super().__init__(robot, path, q_ref)
        self._init_limits(limits, limit_gain, relax)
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
        self._layout = StepLayout(robot.n, self.m)  # Q = I and dQ = 0 are shared
        # The kernel's arguments, packed once (the scheme's parameters are fixed once made).
        self._params = np.concatenate(
            [self.q_ref, [self.kappa, self.feedback, 1.0 if drift_rate else 0.0]]
        )
        self._path = packed_path(path)

    def params(self) -> dict[str, float]:
        return {
            "kappa": self.kappa,
            "feedback": self.feedback,
            "drift_rate": self.drift_rate,
            **self._limit_params(),
        }

    def pose(
        self, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None = None
    ) -> QPStep:
        robot, layout, t = self.robot, self._layout, float(t)
        q, dq = robot.joint_vector(q), robot.joint_vector(dq)
        position, jac, jac_rate = robot.kinematics_terms(q, dq)
        buffers = layout.buffers()
        _, rows, rhs = buffers
        if self._path is not None:
            params, path = self._params, self._path
            finite = _terms_at(t, q, dq, position, jac, jac_rate, params, path, rows, rhs)
        else:  # a path of the user's: its table from Python
            finite = terms(
                q, dq, self.q_ref, position, jac, jac_rate, self.path.table(t),
                self.kappa, self.feedback, self.drift_rate, rows, rhs,
            )  # fmt: skip
        if not finite:
            raise ValueError(f"{self.name}: the joint state is not finite (q={q}, dq={dq})")
        if self.limits is None:  # the call as it was before limits existed
            step = layout.step(t, buffers, self._identity, self._zero)
            return step if self.relax is None else self._posed(step)
        bounds = velocity_bounds(self.limits, self.limit_gain, q, dq)
        step = layout.step(t, buffers, self._identity, self._zero, bounds=bounds)
        return self._posed(step)

    def advance(
        self, q: np.ndarray, dq: np.ndarray, x: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Explicit Euler on the joint angles: q + h x, the new velocity being x (without
        the relaxed variant's slacks)."""
        x = self._joints(x)
        return q + h * x, np.array(x, dtype=float)
