"""Numba kernels of a Robot's kinematics and dynamics, packed from its own Pinocchio model.

:func:`pack` copies the model's geometry (joint placements, joint axes, body inertias, the
end-effector frame's parent joint and placement, gravity, armature) into a
:class:`RobotArrays`; the ``njit`` kernels take it as their first argument and write into
output arrays given to them:

* :func:`position` F(q), :func:`kinematics` F, J = dF/dq and dJ/dt, :func:`drift` dJ dq;
* :func:`dynamics` all that and M(q), h(q, dq) = RNEA(q, dq, 0), dM/dt and dh/dt.

All in the world frame, spatial vectors at the world origin (angular part first).
Kinematics is analytic in real arithmetic; :func:`dynamics` runs one CRBA + RNEA pass in
complex arithmetic at q + i eps dq, dq + i eps ddq (complex step): real parts are the
values, imaginary parts over eps the exact time derivatives along the motion. Units:
angles [rad], lengths [m], time [s], masses [kg], torques [N m].
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from problems.robots.robot import Robot

Array = np.ndarray
#: Complex-step size: the derivative is Im/EPS, exact while |EPS * rate| << 1e-8.
EPS = 1e-30
#: Local unit axes of the axis-aligned revolute joints.
_AXES = dict(zip(("JointModelRX", "JointModelRY", "JointModelRZ"), np.eye(3), strict=True))
#: Columns of a geometry row (one per joint): placement rotation (row major) and
#: translation [m] in the parent joint frame, unit axis, body mass [kg], centre of mass
#: [m] and rotational inertia about it [kg m^2] in the joint frame, armature [kg m^2].
G_ROT, G_POS, G_AXIS, G_MASS, G_COM, G_INERTIA, G_ARMATURE, G_WIDTH = 0, 9, 12, 15, 16, 19, 28, 29
# Columns of a work row (one per joint, row 0 the base): world rotation R (row major),
# origin O, axis Z, O x Z, angular W and linear V velocity (of the origin in kinematics,
# at the world origin in dynamics), accelerations AW, AL; in dynamics the (composite)
# inertia about the world origin IC, first moment HC, mass MC, the spatial force FN, FF.
R, O, Z, OZ, W, V, AW, AL = 0, 9, 12, 15, 18, 21, 24, 27
IC, HC, MC, FN, FF, WIDTH = 30, 39, 42, 43, 46, 49


class RobotArrays(NamedTuple):
    """A robot's Pinocchio model as a few arrays for the kernels (N joints, n = N).

    Row 0 of the per-joint arrays is the fixed base (Pinocchio's universe). Few arrays,
    because numba reference-counts each one at every call. The work buffers make one
    RobotArrays, like one Robot, not thread safe: give each job its own.

    Attributes
    ----------
    joints
        (N+1, 3) int64: parent joint, velocity index, 1 if the joint moves the end effector.
    geometry
        (N+1, G_WIDTH) float64: the joint's columns G_ROT ... G_ARMATURE (units there).
    frame
        (9,): the end-effector point in its parent joint's frame [m], then ``model.gravity``
        angular [rad/s^2] and linear [m/s^2] parts.
    frame_joint
        The end-effector frame's parent joint.
    work, cwork, cstate
        Buffers: (N+1, WIDTH) float64, (N+1, WIDTH) complex128, (2, n) complex128.
    """

    joints: np.ndarray
    geometry: np.ndarray
    frame: np.ndarray
    frame_joint: int
    work: np.ndarray
    cwork: np.ndarray
    cstate: np.ndarray


#: What a joint type that is not a plain revolute joint is, for the reason given.
_KINDS = {"Planar": "planar", "Prismatic": "prismatic", "JointModelP": "prismatic",
          "FreeFlyer": "free-flyer", "Spherical": "spherical", "Translation": "translation",
          "Unbounded": "continuous, nq=2", "RUB": "continuous, nq=2", "Mimic": "mimic",
          "Composite": "composite", "Helical": "helical", "Universal": "universal"}  # fmt: skip


def unsupported(robot: Robot) -> str:
    """Why the kernels cannot express ``robot``'s model, or ``""`` when they can.

    Parameters
    ----------
    robot
        The robot whose Pinocchio model to check.

    Returns
    -------
    str
        A one-line reason; empty when every joint is a revolute joint (RX, RY, RZ or
        RevoluteUnaligned) with nq = nv = 1 and there are no mimic joints.
    """
    model = robot.model
    if len(getattr(model, "mimicking_joints", ())) or model.nvExtended != model.nv:
        return f"robot {robot.name!r} has mimic joints: the compiled kernels do not express them"
    for i in range(1, model.njoints):
        name = model.joints[i].shortname()
        if name not in _AXES and name != "JointModelRevoluteUnaligned":
            kind = next((v for k, v in _KINDS.items() if k in name), "not plain revolute")
            return (
                f"joint {model.names[i]!r} is {name} ({kind}): "
                "the compiled kernels express revolute joints only"
            )
    if model.nq != model.nv:
        return f"robot {robot.name!r}: nq={model.nq} != nv={model.nv}"
    return ""


def pack(robot: Robot) -> RobotArrays:
    """The arrays of ``robot``'s Pinocchio model for the kernels.

    Parameters
    ----------
    robot
        A robot that :func:`unsupported` accepts.

    Returns
    -------
    RobotArrays
        Fresh arrays, with their own work buffers.

    Raises
    ------
    ValueError
        With :func:`unsupported`'s reason when the model cannot be expressed.
    """
    reason = unsupported(robot)
    if reason:
        raise ValueError(reason)
    model = robot.model
    frame = model.frames[robot.frame_id]
    joints = np.zeros((model.njoints, 3), dtype=np.int64)
    joints[0, :2] = -1
    geometry = np.zeros((model.njoints, G_WIDTH))
    for i in range(1, model.njoints):
        joint, inertia, place = model.joints[i], model.inertias[i], model.jointPlacements[i]
        joints[i] = model.parents[i], model.idx_vs[i], i in model.supports[frame.parentJoint]
        axis = _AXES.get(joint.shortname())
        axis = np.asarray(joint.extract().axis if axis is None else axis, dtype=float)
        geometry[i] = np.concatenate([
            place.rotation.ravel(), place.translation, axis / np.linalg.norm(axis), [inertia.mass],
            inertia.lever, inertia.inertia.ravel(), [model.armature[model.idx_vs[i]]],
        ])  # fmt: skip
    work = np.zeros((model.njoints, WIDTH))
    work[0, R : R + 9] = np.eye(3).ravel()
    tip = np.concatenate([frame.placement.translation, model.gravity.angular, model.gravity.linear])
    cstate = np.zeros((2, model.nv), dtype=complex)
    return RobotArrays(joints, geometry, tip, frame.parentJoint, work, work.astype(complex), cstate)


# -- compiled helpers ----------------------------------------------------------------------

_jit = numba.njit(cache=True, nogil=True)
# Helpers that take the RobotArrays are inlined: a call would reference-count its arrays.
_inline = numba.njit(cache=True, nogil=True, inline="always")


@_jit
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@_jit
def _dot(x, y, z, m, i, col, step):
    return x * m[i, col] + y * m[i, col + step] + z * m[i, col + 2 * step]


@_jit
def _mat(m, i, col, x, y, z):
    """The 3x3 matrix stored row major at m[i, col:col + 9] times (x, y, z)."""
    return (
        _dot(x, y, z, m, i, col, 1),
        _dot(x, y, z, m, i, col + 3, 1),
        _dot(x, y, z, m, i, col + 6, 1),
    )


@_jit
def _col(m, k, scale, x, y, z):
    m[0, k], m[1, k], m[2, k] = scale * x, scale * y, scale * z


@_jit
def _get(w, i, col):
    return w[i, col], w[i, col + 1], w[i, col + 2]


@_jit
def _put(w, i, col, x, y, z):
    w[i, col], w[i, col + 1], w[i, col + 2] = x, y, z


@_inline
def _forward(a, q, w):
    """Joint rotations R, origins O and world axes Z into w, for q (n,) real or complex."""
    J, G = a.joints, a.geometry
    for i in range(1, len(J)):
        p = J[i, 0]
        c, s = np.cos(q[J[i, 1]]), np.sin(q[J[i, 1]])
        ax, ay, az = _get(G, i, G_AXIS)
        for r in range(3):
            e0, e1, e2 = _get(w, p, R + 3 * r)
            w[i, O + r] = w[p, O + r] + _dot(e0, e1, e2, G, i, G_POS, 1)
            b0 = _dot(e0, e1, e2, G, i, G_ROT, 3)  # row r of R_p times the placement
            b1 = _dot(e0, e1, e2, G, i, G_ROT + 1, 3)
            b2 = _dot(e0, e1, e2, G, i, G_ROT + 2, 3)
            d = b0 * ax + b1 * ay + b2 * az
            w[i, Z + r] = d
            # times Rot(axis, q) = c 1 + s [axis]x + (1 - c) axis axis'
            cx, cy, cz = _cross(b0, b1, b2, ax, ay, az)
            w[i, R + 3 * r] = c * b0 + s * cx + (1 - c) * d * ax
            w[i, R + 3 * r + 1] = c * b1 + s * cy + (1 - c) * d * ay
            w[i, R + 3 * r + 2] = c * b2 + s * cz + (1 - c) * d * az


@_inline
def _tip(a, w):
    """The end-effector point F = O_f + R_f p in the world frame."""
    f, p = a.frame_joint, a.frame
    x, y, z = _mat(w, f, R, p[0], p[1], p[2])
    return w[f, O] + x, w[f, O + 1] + y, w[f, O + 2] + z


@_inline
def _velocities(a, dq, w, accelerations):
    """Angular velocity W and origin velocity V of each joint frame (and, if asked, the
    angular AW and classical linear AL accelerations at zero joint acceleration)."""
    J = a.joints
    for i in range(1, len(J)):
        p, v = J[i, 0], dq[J[i, 1]]
        wx, wy, wz = _get(w, p, W)
        rx, ry, rz = w[i, O] - w[p, O], w[i, O + 1] - w[p, O + 1], w[i, O + 2] - w[p, O + 2]
        ux, uy, uz = _cross(wx, wy, wz, rx, ry, rz)
        _put(w, i, V, w[p, V] + ux, w[p, V + 1] + uy, w[p, V + 2] + uz)
        zx, zy, zz = w[i, Z] * v, w[i, Z + 1] * v, w[i, Z + 2] * v
        _put(w, i, W, wx + zx, wy + zy, wz + zz)
        if accelerations:
            bx, by, bz = _get(w, p, AW)
            cx, cy, cz = _cross(wx, wy, wz, zx, zy, zz)
            _put(w, i, AW, bx + cx, by + cy, bz + cz)
            cx, cy, cz = _cross(bx, by, bz, rx, ry, rz)
            ex, ey, ez = _cross(wx, wy, wz, ux, uy, uz)
            _put(w, i, AL, w[p, AL] + cx + ex, w[p, AL + 1] + cy + ey, w[p, AL + 2] + cz + ez)


# -- kernels --------------------------------------------------------------------------------


@_jit
def position(arrays: RobotArrays, q: Array, out: Array) -> None:
    """End-effector position F(q) into out (3,) [m], for q (n,) [rad]."""
    _forward(arrays, q, arrays.work)
    out[0], out[1], out[2] = _tip(arrays, arrays.work)


@_jit
def kinematics(
    arrays: RobotArrays, q: Array, dq: Array, position: Array, jac: Array, jac_rate: Array
) -> None:
    """F(q) into position (3,) [m], J = dF/dq into jac (3, n) [m/rad] and dJ/dt along dq
    into jac_rate (3, n) [m/(rad s)], world-aligned, at q [rad], dq [rad/s]."""
    a, w, J = arrays, arrays.work, arrays.joints
    _forward(a, q, w)
    _velocities(a, dq, w, False)
    fx, fy, fz = _tip(a, w)
    position[0], position[1], position[2] = fx, fy, fz
    f = a.frame_joint
    rx, ry, rz = fx - w[f, O], fy - w[f, O + 1], fz - w[f, O + 2]
    gx, gy, gz = _cross(w[f, W], w[f, W + 1], w[f, W + 2], rx, ry, rz)
    gx, gy, gz = gx + w[f, V], gy + w[f, V + 1], gz + w[f, V + 2]  # dF/dt
    for i in range(1, len(J)):
        p, k = J[i, 0], J[i, 1]
        zx, zy, zz = _get(w, i, Z)
        dx, dy, dz = fx - w[i, O], fy - w[i, O + 1], fz - w[i, O + 2]
        jx, jy, jz = _cross(zx, zy, zz, dx, dy, dz)
        ux, uy, uz = _cross(w[p, W], w[p, W + 1], w[p, W + 2], zx, zy, zz)  # dZ/dt
        ax, ay, az = _cross(ux, uy, uz, dx, dy, dz)
        bx, by, bz = _cross(zx, zy, zz, gx - w[i, V], gy - w[i, V + 1], gz - w[i, V + 2])
        on = 1.0 if J[i, 2] else 0.0  # 0: the joint does not move the end effector
        _col(jac, k, on, jx, jy, jz)
        _col(jac_rate, k, on, ax + bx, ay + by, az + bz)


@_jit
def drift(arrays: RobotArrays, q: Array, dq: Array, out: Array) -> None:
    """dJ(q, dq) dq into out (3,) [m/s^2]: the end effector's acceleration at zero joint
    acceleration, at q [rad], dq [rad/s]."""
    a, w = arrays, arrays.work
    _forward(a, q, w)
    _velocities(a, dq, w, True)
    fx, fy, fz = _tip(a, w)
    f = a.frame_joint
    rx, ry, rz = fx - w[f, O], fy - w[f, O + 1], fz - w[f, O + 2]
    wx, wy, wz = _get(w, f, W)
    ax, ay, az = _cross(w[f, AW], w[f, AW + 1], w[f, AW + 2], rx, ry, rz)
    ux, uy, uz = _cross(wx, wy, wz, rx, ry, rz)
    bx, by, bz = _cross(wx, wy, wz, ux, uy, uz)
    out[0], out[1], out[2] = w[f, AL] + ax + bx, w[f, AL + 1] + ay + by, w[f, AL + 2] + az + bz


@_jit
def _apply(c, i, wx, wy, wz, vx, vy, vz):
    """The (composite) inertia in row i of c times the motion (w, v): (moment, force)."""
    m, hx, hy, hz = c[i, MC], c[i, HC], c[i, HC + 1], c[i, HC + 2]
    nx, ny, nz = _cross(hx, hy, hz, vx, vy, vz)
    fx, fy, fz = _cross(hx, hy, hz, wx, wy, wz)
    ux, uy, uz = _mat(c, i, IC, wx, wy, wz)
    return nx + ux, ny + uy, nz + uz, m * vx - fx, m * vy - fy, m * vz - fz


@_jit
def dynamics(
    arrays: RobotArrays, q: Array, dq: Array, ddq: Array, position: Array, jac: Array,
    jac_rate: Array, mass: Array, bias: Array, mass_rate: Array, bias_rate: Array,
) -> None:  # fmt: skip
    """Every term Hybrid Torque needs at q [rad], dq [rad/s], ddq [rad/s^2].

    position, jac, jac_rate as :func:`kinematics`; mass (n, n) the full symmetric M(q)
    [kg m^2] (armature on the diagonal); bias (n,) h(q, dq) = RNEA(q, dq, 0) [N m]
    (Coriolis, centrifugal, gravity); mass_rate (n, n) dM/dt along dq [kg m^2/s];
    bias_rate (n,) dh/dt = dh/dq dq + dh/ddq ddq [N m/s].
    """
    a, c, x, J, G = arrays, arrays.cwork, arrays.cstate, arrays.joints, arrays.geometry
    for k in range(len(q)):
        x[0, k] = complex(q[k], EPS * dq[k])
        x[1, k] = complex(dq[k], EPS * ddq[k])
        for j in range(len(q)):
            mass[k, j] = mass_rate[k, j] = 0.0
    _forward(a, x[0], c)
    fx, fy, fz = _tip(a, c)
    position[0], position[1], position[2] = fx.real, fy.real, fz.real
    for r in range(3):  # the base accelerates against gravity
        c[0, AW + r], c[0, AL + r] = -a.frame[3 + r], -a.frame[6 + r]
    for i in range(1, len(J)):
        p, k = J[i, 0], J[i, 1]
        v = x[1, k]
        zx, zy, zz = _get(c, i, Z)
        ox, oy, oz = _get(c, i, O)
        jx, jy, jz = _cross(zx, zy, zz, fx - ox, fy - oy, fz - oz)
        on = 1.0 if J[i, 2] else 0.0
        _col(jac, k, on, jx.real, jy.real, jz.real)
        _col(jac_rate, k, on / EPS, jx.imag, jy.imag, jz.imag)
        sx, sy, sz = _cross(ox, oy, oz, zx, zy, zz)  # linear part of the joint's motion axis
        _put(c, i, OZ, sx, sy, sz)
        # spatial velocity and acceleration: V_i = V_p + S v, A_i = A_p + V_i x (S v)
        wx, wy, wz = c[p, W] + zx * v, c[p, W + 1] + zy * v, c[p, W + 2] + zz * v
        vx, vy, vz = c[p, V] + sx * v, c[p, V + 1] + sy * v, c[p, V + 2] + sz * v
        _put(c, i, W, wx, wy, wz)
        _put(c, i, V, vx, vy, vz)
        ux, uy, uz = _cross(wx, wy, wz, zx * v, zy * v, zz * v)
        _put(c, i, AW, c[p, AW] + ux, c[p, AW + 1] + uy, c[p, AW + 2] + uz)
        ux, uy, uz = _cross(wx, wy, wz, sx * v, sy * v, sz * v)
        ex, ey, ez = _cross(vx, vy, vz, zx * v, zy * v, zz * v)
        _put(c, i, AL, c[p, AL] + ux + ex, c[p, AL + 1] + uy + ey, c[p, AL + 2] + uz + ez)
        # the body's inertia about the world origin: R I R' + m (|g|^2 - g g'), h = m g
        m, lx, ly, lz = G[i, G_MASS], G[i, G_COM], G[i, G_COM + 1], G[i, G_COM + 2]
        gx, gy, gz = _mat(c, i, R, lx, ly, lz)
        gx, gy, gz = ox + gx, oy + gy, oz + gz
        gg = gx * gx + gy * gy + gz * gz
        c[i, MC] = m
        _put(c, i, HC, m * gx, m * gy, m * gz)
        for r in range(3):
            e0, e1, e2 = _get(c, i, R + 3 * r)
            b0 = _dot(e0, e1, e2, G, i, G_INERTIA, 3)
            b1 = _dot(e0, e1, e2, G, i, G_INERTIA + 1, 3)
            b2 = _dot(e0, e1, e2, G, i, G_INERTIA + 2, 3)
            gr = gx if r == 0 else gy if r == 1 else gz
            for s in range(r, 3):
                gs = gx if s == 0 else gy if s == 1 else gz
                val = _dot(b0, b1, b2, c, i, R + 3 * s, 1) - m * gr * gs
                c[i, IC + 3 * r + s] = c[i, IC + 3 * s + r] = val + m * gg if r == s else val
        # the body's force f = I A + V x* (I V)
        nx, ny, nz, hx, hy, hz = _apply(c, i, wx, wy, wz, vx, vy, vz)
        ax, ay, az, bx, by, bz = _apply(c, i, *_get(c, i, AW), *_get(c, i, AL))
        ux, uy, uz = _cross(wx, wy, wz, nx, ny, nz)
        ex, ey, ez = _cross(vx, vy, vz, hx, hy, hz)
        _put(c, i, FN, ax + ux + ex, ay + uy + ey, az + uz + ez)
        ux, uy, uz = _cross(wx, wy, wz, hx, hy, hz)
        _put(c, i, FF, bx + ux, by + uy, bz + uz)
    for i in range(len(J) - 1, 0, -1):  # leaves first: tau = S'f, M_ij = S_j' (I^c_i S_i)
        p, k = J[i, 0], J[i, 1]
        zx, zy, zz = _get(c, i, Z)
        sx, sy, sz = _get(c, i, OZ)
        tau = _dot(zx, zy, zz, c, i, FN, 1) + _dot(sx, sy, sz, c, i, FF, 1)
        bias[k], bias_rate[k] = tau.real, tau.imag / EPS
        nx, ny, nz, hx, hy, hz = _apply(c, i, zx, zy, zz, sx, sy, sz)
        j = i
        while j > 0:
            e = _dot(nx, ny, nz, c, j, Z, 1) + _dot(hx, hy, hz, c, j, OZ, 1)
            mass[k, J[j, 1]] = mass[J[j, 1], k] = e.real
            mass_rate[k, J[j, 1]] = mass_rate[J[j, 1], k] = e.imag / EPS
            j = J[j, 0]
        mass[k, k] += G[i, G_ARMATURE]
        if p > 0:  # add the subtree's inertia and force into the parent's
            for col in range(IC, WIDTH):
                c[p, col] += c[i, col]
