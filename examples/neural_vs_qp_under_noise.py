"""Z-RNN, IE-RNN and OSQP on the same noisy steps of the paper's first experiment.

Lockstep for 2 s: the robot follows the exact solution (noise free), each step is posed
once, harmonic noise is added once on the rate channel, and that same step goes to every
solver. Rate noise reaches only the neural solvers, which integrate dZ.

Run: .venv/bin/python examples/neural_vs_qp_under_noise.py
"""

from __future__ import annotations

import numpy as np

import solvers
from problems import noise, paths, robots, schemes

robot = robots.load("jaco2")
path = paths.load("starfish", origin=robot.position(robot.q0))
scheme = schemes.load("repetitive-motion", robot, path, kappa=6.0)
harmonic = noise.load("harmonic", scale=1.5, channel="rate")

h = 1e-3
names = ["z-rnn", "ie-rnn", "osqp"]
chosen = {name: solvers.load(name) for name in names}
q, dq = robot.q0.copy(), np.zeros(robot.n)
first = scheme.pose(0.0, q, dq)
for solver in chosen.values():
    solver.reset(first)
worst = dict.fromkeys(names, 0.0)
for k in range(2000):
    clean = scheme.pose(k * h, q, dq)
    noisy = harmonic.apply(clean)
    x_star, _ = clean.exact()
    for name, solver in chosen.items():
        result = solver.solve(noisy, h).checked(noisy)
        if k >= 500:  # after the neural solvers' start-up transient from Y(0) = 0
            worst[name] = max(worst[name], float(np.linalg.norm(result.x - x_star)))
    q, dq = scheme.advance(q, dq, x_star, h)

for name in names:
    print(f"{name:8s} max ||x - x*|| over 0.5-2 s: {worst[name]:.2e} rad/s")
