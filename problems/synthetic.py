"""Synthetic time-varying QPs with analytic rates, to test solver theory without a robot.

"zhang-li" is the classic two-variable problem of the zeroing-neural-network literature
(Zhang and Li, 2009 and later):

    Q(t) = [[0.5 sin t + 2, cos t], [cos t, 0.5 cos t + 2]],  p(t) = [sin 3t, cos 3t]
    J(t) = [sin 4t, cos 4t],  b(t) = cos 2t
"""

from __future__ import annotations

import numpy as np

from problems.registry import Registry
from problems.step import QPStep


class ZhangLi:
    """The "zhang-li" problem: n = 2 variables, m = 1 constraint, Q positive definite."""

    name = "zhang-li"
    n = 2
    m = 1

    def pose(
        self,
        t: float,
        q: np.ndarray | None = None,
        dq: np.ndarray | None = None,
        ddq: np.ndarray | None = None,
    ) -> QPStep:
        """The QP at time t [s]; the state arguments are accepted and ignored, so that
        the problem can stand in for a scheme."""
        t = float(t)
        s, c = np.sin(t), np.cos(t)
        return QPStep(
            t=t,
            Q=np.array([[0.5 * s + 2, c], [c, 0.5 * c + 2]]),
            p=np.array([np.sin(3 * t), np.cos(3 * t)]),
            J=np.array([[np.sin(4 * t), np.cos(4 * t)]]),
            b=np.array([np.cos(2 * t)]),
            dQ=np.array([[0.5 * c, -s], [-s, -0.5 * s]]),
            dp=np.array([3 * np.cos(3 * t), -3 * np.sin(3 * t)]),
            dJ=np.array([[4 * np.cos(4 * t), -4 * np.sin(4 * t)]]),
            db=np.array([-2 * np.sin(2 * t)]),
        )


REGISTRY: Registry[ZhangLi] = Registry("synthetic problem")
REGISTRY.register(ZhangLi.name, ZhangLi, "2-variable time-varying QP of the ZNN literature")


def load(name: str) -> ZhangLi:
    """A synthetic problem by name."""
    return REGISTRY.load(name)


def names() -> list[str]:
    """All synthetic problem names."""
    return REGISTRY.names()
