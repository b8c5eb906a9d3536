"""Pose the paper's Repetitive Motion QP along the starfish and track it with the exact
KKT solution (no noise): the tracking error left is the integrator's.

Run: .venv/bin/python examples/track_starfish_exact.py
"""

from __future__ import annotations

import numpy as np

from problems import noise, paths, robots, schemes

robot = robots.load("jaco2")
path = paths.load("starfish", origin=robot.position(robot.q0))
scheme = schemes.load("repetitive-motion", robot, path, kappa=6.0)
harmonic = noise.load("harmonic", channel="rate")  # what a neural solver would see

h = 1e-3  # control period [s]
q, dq = robot.q0.copy(), np.zeros(robot.n)
worst = 0.0
for k in range(8000):
    step = scheme.pose(k * h, q, dq)
    noisy = harmonic.apply(step)  # rate-channel noise leaves Z, hence the exact x, unchanged
    x, _ = noisy.exact()
    q, dq = scheme.advance(q, dq, x, h)
    worst = max(worst, float(np.linalg.norm(robot.position(q) - path((k + 1) * h)[0])))

start = np.round(robot.position(robot.q0), 6)
print(f"robot {robot.name}: n = {robot.n}, start F(theta0) = {start} m")
print(f"max position error over 8 s with the exact solution: {worst:.3e} m")
print(f"final joint drift ||theta - theta0||: {np.linalg.norm(q - robot.q0):.3e} rad")
