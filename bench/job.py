"""Run one job: a closed-loop cell, or a lockstep scenario with its solvers.

The job poses steps with problems/ (through :mod:`bench.assembly`), hands them to
solvers/ through the Solver interface only, and times nothing but the ``solve`` call
(:func:`bench.interrupts.timed_solve`). Posing, noise, conversion (``prepare``) and
metrics are outside the timer.

The whole job runs inside one :class:`~bench.interrupts.HeldInterrupt`: Ctrl-C and SIGTERM
reach it only where it polls (between two steps), so that whatever a solver's ``reset``,
``prepare`` or ``solve`` raises, SystemExit and KeyboardInterrupt included, is that
solver's failure, recorded as a ``failed`` step with the message, and the job goes on.

* lockstep: a noise-free reference rollout driven by the exact solution gives the
  robot states; each step is posed once, the noise applied once, and that same object
  goes to every solver in turn. Accuracy is measured against the noise-free step.
* closed-loop: the solver drives its own copy of the robot (the paper's experiments);
  the noise is the same function of time for every solver. For the acceleration-level
  scheme the rates use the previous applied acceleration (zero at rest at t = 0).
"""

from __future__ import annotations

import functools
import gc
import time

import numpy as np

import solvers as solver_registry
from bench.assembly import Problem, build, noise_samples, pose
from bench.interrupts import (
    HeldInterrupt,
    cell_timed_out,
    cell_timeout_result,
    reset_failure,
    timed_solve,
)
from bench.matrix import Cell, Job, Scenario, SolverSpec
from bench.recording import CellOutput, Recorder, cell_keys
from problems.errors import SingularStepError


def _keys(cell: Cell, problem: Problem, solver) -> dict:
    kind = solver_registry.info(cell.solver.name)[0].kind
    return cell_keys(cell, kind, problem.scheme.params(), solver.params())


def _new_solver(spec: SolverSpec):
    return solver_registry.load(spec.name, **spec.params)


def _warm_up(spec: SolverSpec, problem: Problem, scenario: Scenario, held: HeldInterrupt) -> None:
    """Unrecorded solves on a throwaway instance (imports, caches, allocations). A solver
    that fails here fails again in the recorded run, which reports it; there is no step
    alarm here, so that a slow first solve (a compilation) is not cut short."""
    if scenario.warmup_steps == 0:
        return
    solver = _new_solver(spec)
    n = problem.robot.n
    q, dq = problem.q0.copy(), np.zeros(n)
    _, first = pose(problem, 0.0, q, dq, np.zeros(n))
    if reset_failure(solver, first, spec.y0) is not None:
        return
    for k in range(min(scenario.warmup_steps, scenario.steps)):
        held.poll()
        _, step = pose(problem, k * scenario.period, q, dq, np.zeros(n))
        timed_solve(solver, step, scenario.period)


def _gc_paused(function):
    """``function`` with Python's cyclic garbage collector paused while it runs: a cell
    keeps every step it posed until its tables are made, and the collector's passes over
    them (a few percent of a cell) fall anywhere, inside solve timers too. A cell makes
    no reference cycles of its own; whatever garbage there is goes at the next pass."""

    @functools.wraps(function)
    def paused(*args):
        enabled = gc.isenabled()
        gc.disable()
        try:
            return function(*args)
        finally:
            if enabled:
                gc.enable()

    return paused


@_gc_paused
def _closed_loop(job: Job, held: HeldInterrupt) -> list[CellOutput]:
    scenario = job.scenario
    (spec,) = job.solvers
    problem = build(scenario)
    _warm_up(spec, problem, scenario, held)
    cell = Cell(scenario, spec)
    solver = _new_solver(spec)
    recorder = Recorder(cell, _keys(cell, problem, solver))
    robot, scheme, h = problem.robot, problem.scheme, scenario.period
    acceleration_level = scheme.level == "acceleration"
    q, dq = problem.q0.copy(), np.zeros(robot.n)
    ddq = np.zeros(robot.n)
    clean_steps, qs, dqs, ddqs = [], [], [], []
    deltas = noise_samples(problem, scenario)
    timeout, step_timeout = scenario.cell_timeout > 0, scenario.step_timeout
    for k in range(scenario.steps):
        held.poll()
        t = k * h
        delta = None if deltas is None else deltas[k]
        clean, noisy = pose(problem, t, q, dq, ddq if acceleration_level else None, delta)
        if k == 0 and (failed := reset_failure(solver, noisy, spec.y0)) is not None:
            result, elapsed = failed, np.nan
        elif timeout and cell_timed_out(scenario, recorder.wall_start):
            result, elapsed = cell_timeout_result(noisy, scenario), np.nan
        else:
            result, elapsed = timed_solve(solver, noisy, h, step_timeout)
        recorder.add(result, elapsed)
        clean_steps.append(clean)
        qs.append(q)
        dqs.append(dq)
        if not result.ok:
            # The robot cannot be driven without a solution: the cell ends here.
            dq = None  # no velocity after it: its acceleration is NaN
            break
        q_next, dq_next = scheme.advance(q, dq, result.x, h)
        if acceleration_level:  # the next step's rates need it now
            ddq = (dq_next - dq) / h
            ddqs.append(ddq)
        q, dq = q_next, dq_next
    if acceleration_level:
        if dq is None:
            ddqs.append(np.full(robot.n, np.nan))
    else:  # not needed in the loop: all at once, with the same arithmetic
        ddqs = _accelerations(dqs, dq, h)
    count = len(qs)
    times = np.arange(count) * h
    states = np.array(qs)
    error = robot.positions(states) - scheme.path.positions(times)
    columns = {
        "step": np.arange(count), "t": times, "q": qs, "dq": dqs, "ddq": ddqs,
        "pos_err_x": error[:, 0], "pos_err_y": error[:, 1], "pos_err_z": error[:, 2],
        "pos_err": np.linalg.norm(error, axis=1),
        "drift": np.linalg.norm(states - problem.q0, axis=1),
        **_limit_violations(robot, states, np.array(dqs)),
    }  # fmt: skip
    return [recorder.output(clean_steps, columns)]


def _accelerations(dqs: list[np.ndarray], last: np.ndarray | None, h: float) -> list:
    """(dq_{k+1} - dq_k) / h [rad/s^2] after each of the steps' velocities ``dqs``, as
    one array each, computed at once (the same elementwise arithmetic as step by step);
    ``last``: the velocity after the final step, None when the cell ended there without
    one (its acceleration NaN)."""
    following = dqs[1:] if last is None else [*dqs[1:], last]
    rows = list((np.array(following) - np.array(dqs[: len(following)])) / h) if following else []
    if last is None:
        rows.append(np.full(dqs[0].shape, np.nan))
    return rows


def _limit_violations(robot, qs: np.ndarray, dqs: np.ndarray) -> dict[str, np.ndarray]:
    """How far each state (K, n) lies outside the robot's own joint angle [rad] and speed
    [rad/s] limits, whether or not the scheme poses them (0 inside)."""
    limits = robot.limits
    return {"q_violation": limits.violation(qs), "dq_violation": limits.speed_violation(dqs)}


@_gc_paused
def _lockstep(job: Job, held: HeldInterrupt) -> list[CellOutput]:
    """The reference rollout first (posing every step once, noise applied once), then
    each solver over all of its steps, then the metrics of each cell in one batch."""
    scenario = job.scenario
    problem = build(scenario)
    for spec in job.solvers:
        _warm_up(spec, problem, scenario, held)
    robot, scheme, h = problem.robot, problem.scheme, scenario.period
    started = time.perf_counter()
    q, dq = problem.q0.copy(), np.zeros(robot.n)
    signal = problem.noise
    measured = signal.perturbs_state
    clean_steps, noisy_steps, x_star, qs, dqs = [], [], [], [], []
    timeout = scenario.cell_timeout > 0
    for k in range(scenario.steps):
        held.poll()
        # The reference rollout is driven by the exact solution of the noise-free step.
        if measured:  # the state noise changes the posed data: posed step by step
            clean, noisy = pose(problem, k * h, q, dq, None)
            noisy_steps.append(noisy)
        else:
            clean = scheme.pose(k * h, q, dq)
        clean_steps.append(clean)
        qs.append(q)
        dqs.append(dq)
        try:
            x = clean.exact()[0]
        except SingularStepError:
            x_star.append(np.full(scheme.n, np.nan))
            dq = None  # no velocity after it: its acceleration is NaN
            break  # the reference cannot go on past a singular step
        x_star.append(x)
        q, dq = scheme.advance(q, dq, x, h)
        if timeout and cell_timed_out(scenario, started):
            break  # no solver could finish the steps posed so far in time anyway
    ddqs = _accelerations(dqs, dq, h)  # all at once, with the same arithmetic
    if not measured:  # rate and value noise: added to all posed steps at once
        noisy_steps = signal.apply_all(clean_steps)
    count = len(qs)
    columns = {
        "step": np.arange(count), "t": np.arange(count) * h, "q": qs, "dq": dqs, "ddq": ddqs,
        "drift": np.linalg.norm(np.array(qs) - problem.q0, axis=1),
    }  # fmt: skip
    outputs = []
    for spec in job.solvers:
        solver = _new_solver(spec)
        cell = Cell(scenario, spec)
        recorder = Recorder(cell, _keys(cell, problem, solver))
        failed = reset_failure(solver, noisy_steps[0], spec.y0)
        if failed is not None:  # a solver that could not start: the cell ends there
            recorder.add(failed, np.nan)
        else:
            step_timeout, add = scenario.step_timeout, recorder.add
            for noisy in noisy_steps:
                held.poll()
                if timeout and cell_timed_out(scenario, recorder.wall_start):
                    add(cell_timeout_result(noisy, scenario), np.nan)
                    break  # the cell ends at its first step past the limit
                add(*timed_solve(solver, noisy, h, step_timeout))
        outputs.append(recorder.output(clean_steps, columns, np.array(x_star)))
    return outputs


def _reference_cell(scenario: Scenario, spec: SolverSpec, held: HeldInterrupt) -> list[CellOutput]:
    return _closed_loop(Job(scenario, (spec,)), held)


def run_job(job: Job) -> list[CellOutput]:
    """Run a job and return one CellOutput per cell (the caller writes the shards).

    A closed-loop job of a scenario whose ``engine`` is "compiled" goes to the compiled
    engine (:func:`bench.engine.run`), which runs the cells it cannot on this module's
    reference loop and says why in each summary's ``engine_note``.

    Raises KeyboardInterrupt (or :class:`bench.interrupts.Terminated`) only for a real
    signal, between two steps."""
    with HeldInterrupt() as held:
        if job.scenario.mode == "lockstep":
            outputs = _lockstep(job, held)
            note = "lockstep cells time every solve: the reference engine runs them"
        elif job.scenario.engine == "compiled":
            from bench import engine  # numba-compiled kernels: loaded only when asked for

            return engine.run(job, held, _reference_cell)
        else:
            outputs = [
                o
                for scenario in job.scenarios
                for o in _reference_cell(scenario, job.solvers[0], held)
            ]
            note = ""
    for output in outputs:
        output.summary.update(
            engine="reference", rollout_us_per_step=np.nan,
            engine_note=note if job.scenario.engine == "compiled" else "",
        )  # fmt: skip
    return outputs
