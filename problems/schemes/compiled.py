"""The schemes' steps posed in compiled code, for the compiled engine (:mod:`bench.engine`).

The compiled engine runs a whole closed-loop task in one numba call, so it poses each
step here instead of through :meth:`Scheme.pose`. The arithmetic after the robot terms is
the reference's own: :func:`problems.schemes.repetitive_motion.terms`,
:func:`problems.schemes.hybrid_torque.terms` and ``rate_terms_from`` fill the same
buffers (layout :mod:`problems.layout`). Only the robot terms differ in origin: the
kernels of :mod:`problems.robots.kernels`, packed from the Pinocchio model's own
geometry, in place of Pinocchio's calls (equal within 1e-12, tested), with dM/dt and
dh/dt computed directly instead of from C + C' and the RNEA derivatives.

What is not compiled (the engine runs such a cell on the reference engine and says why,
:func:`compile_scheme`): joint limits posed as bounds, the relaxed variant, a path not
among :data:`problems.paths.CURVES`, a robot the kernels cannot express, a scheme other
than the two here.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from problems import paths
from problems.layout import square_views, views
from problems.robots import kernels as robot_kernels
from problems.schemes.base import Scheme
from problems.schemes.hybrid_torque import DRIFT_RATE_EPS, HybridTorque, rate_terms_from
from problems.schemes.hybrid_torque import terms as hybrid_torque_terms
from problems.schemes.repetitive_motion import RepetitiveMotion
from problems.schemes.repetitive_motion import terms as repetitive_motion_terms

#: Scheme codes of the compiled pose.
REPETITIVE_MOTION, HYBRID_TORQUE = 0, 1

_jit = numba.njit(cache=True, nogil=True)
#: Inlined into the caller: a call passing a tuple of arrays costs a reference count
#: operation per array, more than the arithmetic of a small step.
_inline = numba.njit(cache=True, nogil=True, inline="always")


class CompiledScheme(NamedTuple):
    """A scheme as the compiled pose takes it.

    Attributes
    ----------
    code
        :data:`REPETITIVE_MOTION` or :data:`HYBRID_TORQUE`.
    gains
        Repetitive Motion: [kappa, feedback W, drift_rate (1/0)]; Hybrid Torque:
        [mu, alpha, beta, xi1, xi2] (the scheme's own ``_gains``).
    q_ref
        theta0 (n,) [rad].
    path
        (curve code, duration T [s], size [m], curve start (2,), origin (3,) [m]): the
        arguments of the path's compiled table.
    robot
        The robot's packed arrays (:class:`problems.robots.kernels.RobotArrays`).
    """

    code: int
    gains: np.ndarray
    q_ref: np.ndarray
    path: tuple
    robot: tuple


def unsupported(scheme: Scheme) -> str:
    """Why the compiled pose cannot pose this scheme's steps ("" if it can)."""
    if type(scheme) not in (RepetitiveMotion, HybridTorque):
        return f"scheme {scheme.name!r} has no compiled pose"
    if scheme.limits is not None:
        return "joint limits posed as bounds are not compiled (bounded steps need the reference)"
    if scheme.relax is not None:
        return "the relaxed variant (limits.relax) is not compiled"
    path = scheme.path
    if path._code < 0:
        return f"path {path.name!r} is not one of the compiled curves ({', '.join(paths.CURVES)})"
    return robot_kernels.unsupported(scheme.robot)


def compile_scheme(scheme: Scheme) -> CompiledScheme:
    """The scheme packed for :func:`pose`.

    Raises
    ------
    ValueError
        With :func:`unsupported`'s reason, if it cannot be.
    """
    reason = unsupported(scheme)
    if reason:
        raise ValueError(reason)
    path = scheme.path
    path_args = (
        int(path._code), float(path.duration), float(path.size),
        np.array(path._start, dtype=float), np.array(path.origin, dtype=float),
    )  # fmt: skip
    if isinstance(scheme, RepetitiveMotion):
        code = REPETITIVE_MOTION
        gains = np.array([scheme.kappa, scheme.feedback, float(scheme.drift_rate)])
    else:
        code = HYBRID_TORQUE
        gains = np.array(scheme._gains, dtype=float)
    q_ref = np.array(scheme.q_ref, dtype=float)
    return CompiledScheme(code, gains, q_ref, path_args, robot_kernels.pack(scheme.robot))


class PoseBuffers(NamedTuple):
    """Where :func:`pose` writes one step: the layout's buffers and the robot terms.

    ``square`` = [Q; dQ; M] (3, n, n), ``rows`` = [p; dp; J; dJ] (2 + 2m, n),
    ``rhs`` = [b; db] (2, m) (:mod:`problems.layout`); ``position`` F(q) (3,) [m];
    ``table`` the path's R, dR, ddR, dddR (4, 3) at t; the rest are scratch.
    """

    square: np.ndarray
    rows: np.ndarray
    rhs: np.ndarray
    position: np.ndarray
    table: np.ndarray
    jac: np.ndarray
    jac_rate: np.ndarray
    bias: np.ndarray
    mass_rate: np.ndarray
    bias_rate: np.ndarray
    ahead: np.ndarray
    behind: np.ndarray
    shifted_q: np.ndarray
    shifted_dq: np.ndarray


@_jit
def pose_buffers(n, m):
    """New buffers for :func:`pose` (one set per posed step kept at a time)."""
    square = np.zeros((3, n, n))
    return PoseBuffers(
        square, np.zeros((2 + 2 * m, n)), np.zeros((2, m)), np.zeros(3), np.zeros((4, 3)),
        np.zeros((3, n)), np.zeros((3, n)), np.zeros(n), np.zeros((n, n)), np.zeros(n),
        np.zeros(3), np.zeros(3), np.zeros(n), np.zeros(n),
    )  # fmt: skip


@_inline
def path_table(path, t):
    """The path's (4, 3) table R, dR, ddR, dddR at t [s] (the reference's compiled one)."""
    code, duration, size, start, origin = path
    return paths._known_derivatives(code, t, duration, size, start, origin)


@_inline
def path_table_into(path, t, out):
    """:func:`path_table` into ``out`` (4, 3), allocation-free."""
    code, duration, size, start, origin = path
    paths.known_derivatives_into(code, t, duration, size, start, origin, out)


@_inline
def pose(scheme, t, q, dq, ddq, out):
    """Pose the step at (t [s], q [rad], dq [rad/s]) into ``out`` (:class:`PoseBuffers`);
    ``ddq`` [rad/s^2] is the applied acceleration the Hybrid Torque rates use. Repetitive
    Motion leaves ``square`` alone (Q = I, dQ = 0: the caller sets them once). False when
    the state is not finite (the reference raises ValueError there)."""
    code, gains, q_ref, path, robot = scheme
    path_table_into(path, t, out.table)
    if code == REPETITIVE_MOTION:
        robot_kernels.kinematics(robot, q, dq, out.position, out.jac, out.jac_rate)
        return repetitive_motion_terms(
            q, dq, q_ref, out.position, out.jac, out.jac_rate, out.table,
            gains[0], gains[1], gains[2] != 0.0, out.rows, out.rhs,
        )  # fmt: skip
    mass = square_views(out.square)[2][0]
    robot_kernels.dynamics(
        robot, q, dq, ddq, out.position, out.jac, out.jac_rate, mass, out.bias,
        out.mass_rate, out.bias_rate,
    )  # fmt: skip
    buffers = (out.square, out.rows, out.rhs)
    if not hybrid_torque_terms(
        q, dq, q_ref, out.position, out.jac, out.jac_rate, mass, out.bias, out.table, gains,
        buffers,
    ):  # fmt: skip
        return False
    eps = DRIFT_RATE_EPS
    n = q.size
    for i in range(n):
        out.shifted_q[i] = q[i] + eps * dq[i]
        out.shifted_dq[i] = dq[i] + eps * ddq[i]
    robot_kernels.drift(robot, out.shifted_q, out.shifted_dq, out.ahead)
    for i in range(n):
        out.shifted_q[i] = q[i] - eps * dq[i]
        out.shifted_dq[i] = dq[i] - eps * ddq[i]
    robot_kernels.drift(robot, out.shifted_q, out.shifted_dq, out.behind)
    rate_terms_from(
        q, dq, ddq, out.bias, out.mass_rate, out.bias_rate, out.ahead, out.behind, eps,
        out.table, gains, buffers,
    )  # fmt: skip
    return True


@_inline
def step_arrays(out):
    """(Q, p, J, b, dQ, dp, dJ, db) of a posed step, as views of ``out``'s buffers."""
    return step_arrays_of(out.square, out.rows, out.rhs)


@_inline
def step_arrays_of(square, rows, rhs):
    """:func:`step_arrays` of the buffers themselves (a noisy step may share its noise-free
    step's ``square``: rate and value noise leave Q and dQ alone)."""
    q_mat, dq_mat, _ = square_views(square)
    p, dp, j_mat, dj_mat, b, db = views(rows, rhs)
    return q_mat, p, j_mat, b, dq_mat, dp, dj_mat, db
