"""Noise-free QPSteps for solver tests: both schemes on the JACO2 at seeded random
states, the synthetic problem, and random well-conditioned QPs."""

from __future__ import annotations

import numpy as np

from problems import paths, robots, schemes, synthetic
from problems.step import QPStep


def random_qp(rng: np.random.Generator, n: int, m: int, t: float = 0.0) -> QPStep:
    """A random QP with Q = R R' + I (condition number below about 1e3) and J of full
    row rank with singular values in [0.5, 2]."""
    root = rng.standard_normal((n, n))
    u, _, vt = np.linalg.svd(rng.standard_normal((m, n)), full_matrices=False)
    jac = (u * rng.uniform(0.5, 2.0, m)) @ vt
    zeros = np.zeros
    return QPStep(
        t, root @ root.T / n + np.eye(n), rng.standard_normal(n), jac, rng.standard_normal(m),
        zeros((n, n)), zeros(n), zeros((m, n)), zeros(m),
    )  # fmt: skip


def step_sequences(seed: int = 5) -> dict[str, list[QPStep]]:
    """Named sequences of steps (a warm solver is reset on the first of each)."""
    rng = np.random.default_rng(seed)
    sequences: dict[str, list[QPStep]] = {}
    for scheme_name, robot_name, path_name in (
        ("repetitive-motion", "jaco2", "starfish"),
        ("hybrid-torque", "jaco2-exp2", "butterfly"),
    ):
        robot = robots.load(robot_name)
        scheme = schemes.load(
            scheme_name, robot, paths.load(path_name, origin=robot.position(robot.q0))
        )
        steps = []
        for k in range(6):
            q = robot.q0 + rng.uniform(-0.3, 0.3, robot.n)
            dq = rng.uniform(-0.5, 0.5, robot.n)
            steps.append(scheme.pose(0.5 + k, q, dq))
        sequences[scheme_name] = steps
    problem = synthetic.load("zhang-li")
    sequences["zhang-li"] = [problem.pose(t) for t in np.linspace(0.0, 6.0, 6)]
    sequences["random"] = [
        random_qp(rng, int(rng.integers(3, 10)), int(rng.integers(1, 4))) for _ in range(6)
    ]
    return sequences
