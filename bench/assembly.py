"""A job's problem, assembled from its scenario: robot, scheme along the path, noise.

Posing a step gives two objects: the clean step at the true state (what accuracy is
measured against) and the noisy step the solvers receive (the same object when the
noise does not perturb the data).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.matrix import LIMIT_ARRAYS, LIMIT_SCALES, Scenario
from problems import noise as noise_registry
from problems import paths, robots, schemes


@dataclass
class Problem:
    """What a scenario is run on: the robot, the scheme posing its steps, the noise and
    the start configuration q0 [rad]."""

    robot: robots.Robot
    scheme: schemes.Scheme
    noise: noise_registry.Noise
    q0: np.ndarray


def limit_options(robot: robots.Robot, spec: dict[str, Any] | None) -> dict[str, Any]:
    """The scheme's options for a scenario's ``limits`` table (see
    :data:`bench.matrix.LIMIT_KEYS`): the robot's own limits with the explicit arrays in
    their place, then scaled; the conversion gain; the relaxed variant's slack weight.
    {} for no limits.

    Raises
    ------
    ConfigError
        If an array has the wrong length or the limits are invalid (from JointLimits).
    """
    if spec is None:
        return {}
    arrays = {name: np.array(spec[name], dtype=float) for name in LIMIT_ARRAYS if name in spec}
    scales = {name: spec[name] for name in LIMIT_SCALES if name in spec}
    limits = robot.limits.replaced(**arrays).scaled(**scales)
    options = {"limits": limits}
    if "gain" in spec:
        options["limit_gain"] = spec["gain"]
    if "relax" in spec:
        options["relax"] = spec["relax"]
    return options


def build(scenario: Scenario) -> Problem:
    """The scenario's problem (a new Robot: one per job, Robots are not thread safe)."""
    robot = robots.load(scenario.robot)
    q0 = np.array(scenario.q0) if scenario.q0 is not None else robot.q0.copy()
    path = paths.load(
        scenario.path,
        duration=scenario.duration,
        size=scenario.path_size,
        origin=robot.position(q0),
    )
    options = limit_options(robot, scenario.limits)
    scheme = schemes.load(scenario.scheme, robot, path, q_ref=q0, **scenario.gains, **options)
    signal = noise_registry.load(
        scenario.noise, scale=scenario.scale, channel=scenario.channel,
        duration=scenario.duration, seed=scenario.seed, vector=scenario.noise_vector,
        period=scenario.period,
    )  # fmt: skip
    return Problem(robot, scheme, signal, q0)


def pose(
    problem: Problem, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None,
    delta: np.ndarray | None = None,
):  # fmt: skip
    """(clean step at the true state, noisy step the solvers receive); ``delta``: the
    rate or value noise at t, when already sampled."""
    scheme, signal = problem.scheme, problem.noise
    clean = scheme.pose(t, q, dq, ddq)
    if signal.perturbs_state:
        return clean, scheme.pose(t, signal.perturb_state(q, t), dq, ddq)
    return clean, signal.apply(clean, None, delta)


def noise_samples(problem: Problem, scenario: Scenario) -> np.ndarray | None:
    """The rate or value noise at every step time, sampled at once (None for none and
    for state noise)."""
    signal = problem.noise
    if not signal.perturbs_data:
        return None
    size = problem.scheme.n + problem.scheme.m
    return signal.samples(np.arange(scenario.steps) * scenario.period, size)
