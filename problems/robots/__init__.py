"""Robots: Pinocchio models with one end-effector point.

>>> from problems import robots
>>> robot = robots.load("jaco2")
>>> robot.position(robot.q0)  # [m]
array([ 0.24463422, -0.370223  , -0.00804468])
"""

from __future__ import annotations

from functools import partial

from problems.registry import Registry
from problems.robots.chain import load_chain
from problems.robots.erd import _DESCRIPTIONS, ARMS, load_arm
from problems.robots.jaco2 import load_jaco2
from problems.robots.robot import PointKinematics, Robot

__all__ = ["REGISTRY", "PointKinematics", "Robot", "describe", "load", "names"]

REGISTRY: Registry[Robot] = Registry("robot")
REGISTRY.register("jaco2", partial(load_jaco2, 1), "Kinova JACO2, experiment-1 DH table (starfish)")
REGISTRY.register(
    "jaco2-exp2", partial(load_jaco2, 2), "Kinova JACO2, experiment-2 DH table (butterfly)"
)
for _n in (12, 24, 48):
    REGISTRY.register(
        f"chain-{_n}", partial(load_chain, _n), f"synthetic {_n}-joint serial chain (scaling)"
    )
for _name in ARMS:
    REGISTRY.register(_name, partial(load_arm, _name), _DESCRIPTIONS[_name] + " [extra: robots]")


def load(name: str) -> Robot:
    """Load a robot by name; an unknown name raises ConfigError listing the valid ones."""
    return REGISTRY.load(name)


def names() -> list[str]:
    """All robot names (the example-robot-data ones need the ``robots`` extra)."""
    return REGISTRY.names()


def describe(name: str) -> str:
    """One-line description of a robot."""
    return REGISTRY.describe(name)
