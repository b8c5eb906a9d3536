"""Schemes: pose each time step's QP for a robot following a path.

>>> from problems import robots, paths, schemes
>>> robot = robots.load("jaco2")
>>> path = paths.load("starfish", origin=robot.position(robot.q0))
>>> scheme = schemes.load("repetitive-motion", robot, path, kappa=6.0)
>>> step = scheme.pose(0.0, robot.q0, 0 * robot.q0)
"""

from __future__ import annotations

from problems.paths import Path
from problems.registry import Registry
from problems.robots import Robot
from problems.schemes.base import Scheme
from problems.schemes.hybrid_torque import HybridTorque
from problems.schemes.repetitive_motion import RepetitiveMotion

__all__ = ["REGISTRY", "HybridTorque", "RepetitiveMotion", "Scheme", "load", "names"]

REGISTRY: Registry[Scheme] = Registry("scheme")
REGISTRY.register(
    RepetitiveMotion.name, RepetitiveMotion, "joint-velocity level, Q = I (paper eq. QP-RM)"
)
REGISTRY.register(
    HybridTorque.name, HybridTorque, "joint-acceleration level, torque-weighted (paper eq. QP-HT)"
)


def load(name: str, robot: Robot, path: Path, **params: float) -> Scheme:
    """A scheme by name for ``robot`` along ``path``; ``params`` are its gains."""
    return REGISTRY.load(name, robot=robot, path=path, **params)


def names() -> list[str]:
    """All scheme names."""
    return REGISTRY.names()
