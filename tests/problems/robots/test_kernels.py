"""Compiled robot kernels (problems.robots.kernels) against the Robot's own Pinocchio
terms at seeded random states, against finite differences, and their refusals."""

from __future__ import annotations

import re

import numba
import numpy as np
import pinocchio as pin
import pytest

from problems import robots
from problems.robots import kernels
from problems.robots.erd import ARMS
from problems.robots.robot import Robot
from tests.conftest import central_difference

#: Seeded states per robot (the big chains get one).
STATES = {"chain-24": 1, "chain-48": 1}


def tree_robot() -> Robot:
    """A branched 5-joint model the built-in robots do not cover: an unaligned axis,
    armature, random placements and inertias, the end effector on one branch only."""
    rng = np.random.default_rng(11)
    model = pin.Model()

    def place() -> pin.SE3:
        return pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-2, 2, 3)), rng.uniform(-0.3, 0.3, 3))

    axis = np.array([0.3, -0.5, 0.8])
    j1 = model.addJoint(
        0, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), place(), "j1"
    )
    j2 = model.addJoint(j1, pin.JointModelRX(), place(), "j2")  # a branch off the tip's path
    j3 = model.addJoint(j2, pin.JointModelRZ(), place(), "j3")
    j4 = model.addJoint(j1, pin.JointModelRY(), place(), "j4")
    j5 = model.addJoint(j4, pin.JointModelRZ(), place(), "j5")
    for joint in (j1, j2, j3, j4, j5):
        root = rng.uniform(-0.2, 0.2, (3, 3))
        inertia = pin.Inertia(rng.uniform(0.2, 2), rng.uniform(-0.2, 0.2, 3), root @ root.T)
        model.appendBodyToJoint(joint, inertia, place())
    model.armature = rng.uniform(0.0, 0.1, model.nv)
    model.addFrame(pin.Frame("tip", j5, place(), pin.FrameType.OP_FRAME))
    return Robot("tree", model, "tip", np.zeros(model.nv))


def load(name: str) -> Robot:
    if name == "tree":
        return tree_robot()
    if name in ARMS:
        pytest.importorskip("example_robot_data")
    return robots.load(name)


def compiled(arrays: kernels.RobotArrays, q, dq, ddq) -> dict[str, np.ndarray]:
    """Every kernel output at (q, dq, ddq), in arrays first filled with NaN."""
    n = len(q)
    shapes = {"position": 3, "jac": (3, n), "jac_rate": (3, n), "mass": (n, n), "bias": n}
    out = {key: np.full(shape, np.nan) for key, shape in shapes.items()}
    out |= {"mass_rate": np.full((n, n), np.nan), "bias_rate": np.full(n, np.nan)}
    kernels.dynamics(arrays, q, dq, ddq, *out.values())
    kin = {key: np.full(shape, np.nan) for key, shape in list(shapes.items())[:3]}
    kernels.kinematics(arrays, q, dq, *kin.values())
    out |= {f"kinematics {key}": value for key, value in kin.items()}
    out["drift"], out["position(q)"] = np.full(3, np.nan), np.full(3, np.nan)
    kernels.drift(arrays, q, dq, out["drift"])
    kernels.position(arrays, q, out["position(q)"])
    return out


def expected(robot: Robot, q, dq, ddq) -> dict[str, np.ndarray]:
    """The same quantities from the Robot's Pinocchio calls (copies)."""
    position, jac6, jac6_rate = (np.array(term) for term in robot.kinematics_terms(q, dq))
    kin = {"position": position, "jac": jac6[:3], "jac_rate": jac6_rate[:3]}
    return (
        kin
        | {f"kinematics {key}": value for key, value in kin.items()}
        | {
            "mass": robot.mass(q),
            "bias": robot.nonlinear(q, dq),
            "mass_rate": robot.mass_rate(q, dq),
            "bias_rate": robot.nonlinear_rate(q, dq, ddq),
            "drift": robot.drift(q, dq).copy(),
            "position(q)": robot.position(q),
        }
    )


@pytest.mark.parametrize("name", [*robots.names(), "tree"])
def test_kernels_match_the_robot(name):
    robot = load(name)
    reason = kernels.unsupported(robot)
    if reason:
        pytest.skip(reason)
    arrays = kernels.pack(robot)
    rng = np.random.default_rng(20261213)
    for _ in range(STATES.get(name, 3)):
        q, dq, ddq = (rng.uniform(-3.0, 3.0, robot.n) for _ in range(3))
        got, want = compiled(arrays, q, dq, ddq), expected(robot, q, dq, ddq)
        assert got.keys() == want.keys()
        for key, value in want.items():
            atol = 1e-12 * max(1.0, np.abs(value).max())
            np.testing.assert_allclose(got[key], value, rtol=0, atol=atol, err_msg=key)
        assert np.array_equal(got["mass"], got["mass"].T)


@pytest.mark.parametrize("name", ["jaco2", "tree"])
def test_kernels_against_finite_differences(name):
    """J against central differences of F, and each rate against central differences of
    its value along the motion q(s) = q + s dq + s^2/2 ddq."""
    robot = load(name)
    arrays = kernels.pack(robot)
    rng = np.random.default_rng(5)
    q, dq, ddq = (rng.uniform(-2.0, 2.0, robot.n) for _ in range(3))
    out = compiled(arrays, q, dq, ddq)

    def along(key: str, s: float) -> np.ndarray:
        return compiled(arrays, q + s * dq + s**2 / 2 * ddq, dq + s * ddq, ddq)[key]

    def position(q: np.ndarray) -> np.ndarray:
        out = np.empty(3)
        kernels.position(arrays, q, out)
        return out

    jac = [central_difference(lambda s, e=e: position(q + s * e), 0.0) for e in np.eye(robot.n)]
    np.testing.assert_allclose(out["jac"], np.column_stack(jac), rtol=0, atol=1e-8)
    for value, rate in (("jac", "jac_rate"), ("mass", "mass_rate"), ("bias", "bias_rate")):
        numeric = central_difference(lambda s, key=value: along(key, s), 0.0)
        np.testing.assert_allclose(out[rate], numeric, rtol=0, atol=1e-6, err_msg=rate)
    np.testing.assert_allclose(out["drift"], out["jac_rate"] @ dq, rtol=0, atol=1e-12)


def test_a_prismatic_joint_is_refused():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    joint = model.addJoint(joint, pin.JointModelPZ(), pin.SE3.Identity(), "slider")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    robot = Robot("slider", model, "tip", np.zeros(2))
    reason = kernels.unsupported(robot)
    assert "'slider'" in reason and "JointModelPZ" in reason and "prismatic" in reason
    with pytest.raises(ValueError, match=re.escape(reason)):
        kernels.pack(robot)


@numba.njit
def _drift_sum(arrays, q, dq, out, steps):
    """The way the compiled engine calls a kernel: from nopython code, in a loop."""
    total = 0.0
    for _ in range(steps):
        kernels.drift(arrays, q, dq, out)
        total += out[0]
    return total


def test_kernels_run_inside_nopython_code():
    robot = robots.load("jaco2")
    arrays, out = kernels.pack(robot), np.empty(3)
    q, dq = robot.q0, np.linspace(-1.0, 1.0, robot.n)
    assert _drift_sum(arrays, q, dq, out, 3) == pytest.approx(3 * robot.drift(q, dq)[0], abs=1e-12)
