"""Run one job (a closed-loop cell, or a lockstep scenario with its solvers).

The runner poses steps with problems/, hands them to solvers/ through the Solver
interface only, and times nothing but the ``solve`` call (perf_counter_ns around it).
Posing, noise, conversion (``prepare``) and metrics are outside the timer.

* lockstep: a noise-free reference rollout driven by the exact solution gives the
  robot states; each step is posed once, the noise applied once, and that same object
  goes to every solver in turn. Accuracy is measured against the noise-free step.
* closed-loop: the solver drives its own copy of the robot (the paper's experiments);
  the noise is the same function of time for every solver. For the acceleration-level
  scheme the rates use the previous applied acceleration (zero at rest at t = 0).
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

import solvers as solver_registry
from bench import metrics, schema
from bench.matrix import Cell, Job, Scenario, SolverSpec
from problems import noise as noise_registry
from problems import paths, robots, schemes
from problems.errors import SingularStepError
from problems.step import QPStep
from solvers.base import Result


@dataclass
class CellOutput:
    """What one cell produced: the recorded steps and the summary row."""

    cell_id: str
    steps: pd.DataFrame
    summary: dict[str, Any]


@dataclass
class _Problem:
    robot: robots.Robot
    scheme: schemes.Scheme
    noise: noise_registry.Noise
    q0: np.ndarray


def _build(scenario: Scenario) -> _Problem:
    robot = robots.load(scenario.robot)
    q0 = np.array(scenario.q0) if scenario.q0 is not None else robot.q0.copy()
    path = paths.load(
        scenario.path,
        duration=scenario.duration,
        size=scenario.path_size,
        origin=robot.position(q0),
    )
    scheme = schemes.load(scenario.scheme, robot, path, q_ref=q0, **scenario.gains)
    signal = noise_registry.load(
        scenario.noise, scale=scenario.scale, channel=scenario.channel,
        duration=scenario.duration, seed=scenario.seed, vector=scenario.noise_vector,
    )  # fmt: skip
    return _Problem(robot, scheme, signal, q0)


class _Recorder:
    """The steps of one cell: what the loop saw, kept per step in lists (cheap to append);
    the metrics are computed for all steps at once when the cell ends."""

    def __init__(self, cell: Cell, solver_kind: str) -> None:
        self.cell = cell
        self.kind = solver_kind
        self.wall_start = time.perf_counter()
        self.results: list[Result] = []
        self.elapsed: list[float] = []

    def add(self, result: Result, elapsed: float) -> None:
        self.results.append(result)
        self.elapsed.append(elapsed)

    def output(self, clean: list[QPStep], columns: dict[str, Any], x_star=None) -> CellOutput:
        """The cell's tables from its results on the noise-free steps ``clean`` and the
        per-step ``columns`` the loop kept (step, t, q, dq, ddq, drift, ...). The summary
        uses every step; only the recorded steps become table rows."""
        cell, scenario, results = self.cell, self.cell.scenario, self.results
        count = len(results)
        status = np.array([r.status for r in results], dtype=object)
        ok = status == "ok"
        x = np.array([r.x for r in results], dtype=float).reshape(count, -1)
        lam = np.array([r.lam for r in results], dtype=float).reshape(count, -1)
        values = {name: column[:count] for name, column in columns.items()}
        star = None if x_star is None else x_star[:count]
        values.update(metrics.accuracy(clean[:count], x, lam, ok, star))
        values.update(
            solve_s=np.array(self.elapsed, dtype=float), status=status,
            message=np.array([r.message for r in results], dtype=object),
            backend_solve_s=np.array([r.solve_s for r in results], dtype=float),
            iterations=np.array([r.iterations for r in results], dtype=float),
            x=np.where(ok[:, None], x, np.nan),
        )  # fmt: skip
        summary = _summarise(values, count, ok)
        summary.update(
            cell=cell.id, solver=cell.solver.label, solver_name=cell.solver.name, kind=self.kind,
            wall_s=time.perf_counter() - self.wall_start, **scenario.keys(),
        )  # fmt: skip
        keep = np.asarray(values["step"]) % scenario.record_every == 0
        keep[-1] = True  # always keep the last step
        keep |= ~ok  # and every failure
        rows = np.flatnonzero(keep)
        data = {}
        for name in _STEP_VALUES:
            column = values.get(name)
            if column is None:
                data[name] = np.full(len(rows), np.nan)
            elif isinstance(column, list):  # per-step arrays (q, dq, ddq)
                data[name] = [column[k] for k in rows]
            elif name in _LIST_VALUES:  # a (steps, n) array: one array per row
                data[name] = list(column[rows])
            else:
                data[name] = column[rows]
        keys = {"cell": cell.id, "solver": cell.solver.label, **scenario.keys()}
        for name, value in keys.items():  # in the dict: adding columns to a frame costs more
            data[name] = np.full(len(rows), value, dtype=object if isinstance(value, str) else None)
        frame = pd.DataFrame(data)
        return CellOutput(cell.id, schema.conform(frame, schema.STEP_COLUMNS), summary)


_STEP_VALUES = [c.name for c in schema.STEP_COLUMNS if c.name not in schema.KEY_NAMES]
_LIST_VALUES = {c.name for c in schema.STEP_COLUMNS if c.dtype == "list"}


def _nan_reduce(function, values: np.ndarray) -> float:
    """function over the non-NaN values, NaN when there are none."""
    values = np.asarray(values, dtype=float)
    valid = values[~np.isnan(values)]
    return float(function(valid)) if valid.size else np.nan


def _last(values: np.ndarray) -> float:
    return _nan_reduce(lambda valid: valid[-1], values)


def _summarise(values: dict[str, Any], count: int, ok: np.ndarray) -> dict[str, Any]:
    """The summary row from every step's values (arrays of length ``count``)."""
    nan = np.full(count, np.nan)
    pos_err, x_err = values.get("pos_err", nan), values["x_err"]
    times_us = values["solve_s"][ok] * 1e6
    percentiles = np.percentile(times_us, [50, 90, 99]) if len(times_us) else [np.nan] * 3
    bad = np.flatnonzero(~ok)
    return {
        "steps": count,
        "failures": len(bad),
        "pos_err_max": _nan_reduce(np.max, pos_err),
        "pos_err_final": float(pos_err[-1]) if count else np.nan,
        "x_err_max": _nan_reduce(np.max, x_err),
        "x_err_final": _last(x_err),
        "x_err_median": _nan_reduce(np.median, x_err),
        "residual_final": _last(values["residual"]),
        "residual_median": _nan_reduce(np.median, values["residual"]),
        "drift_final": float(values["drift"][-1]) if count else np.nan,
        "solve_us_median": float(percentiles[0]),
        "solve_us_p90": float(percentiles[1]),
        "solve_us_p99": float(percentiles[2]),
        "status": str(values["status"][bad[0]]) if len(bad) else "ok",
        "message": str(values["message"][bad[0]]) if len(bad) else "",
    }


class StepTimeout(BaseException):
    """Raised by the step alarm; a BaseException so that Solver.solve lets it through."""


def _on_alarm(signum, frame):
    raise StepTimeout


_SIGINT = {signal.SIGINT}


class _HeldInterrupt:
    """Holds Ctrl-C (SIGINT) over a loop of solves and lets it through between two of
    them (:meth:`poll`, at most every ``interval`` seconds): some backends (OSQP, SCS)
    catch SIGINT during a solve and return a status instead, so the run would go on.
    One mask for the loop, not two system calls around every solve, which would cost
    more than the cheapest solve."""

    def __init__(self, interval: float = 0.05) -> None:
        self.interval = interval
        self._mask: set | None = None
        self._last = 0.0

    def __enter__(self) -> _HeldInterrupt:
        self._mask = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGINT)
        self._last = time.perf_counter()
        return self

    def poll(self) -> None:
        """Deliver a pending Ctrl-C now (as KeyboardInterrupt) if one is waiting."""
        now = time.perf_counter()
        if now - self._last < self.interval:
            return
        self._last = now
        if signal.SIGINT in signal.sigpending():
            signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)  # the handler raises
            signal.pthread_sigmask(signal.SIG_BLOCK, _SIGINT)  # if it did not (ignored)

    def __exit__(self, *exc_info) -> None:
        signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)


def _timed_solve(solver, step: QPStep, h: float, limit: float = 0.0):
    """(checked result, solve time [s]). With a limit [s] a solve that runs past it is
    interrupted by SIGALRM where signals can be used (a worker's main thread) and is
    a "timeout"; elsewhere a solve that returns after the limit is one. Call it inside
    a :class:`_HeldInterrupt`."""
    prepared = solver.prepare(step)
    armed = limit > 0 and threading.current_thread() is threading.main_thread()
    if armed:
        previous = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        start = time.perf_counter_ns()
        result = solver.solve(step, h, prepared)
        elapsed = (time.perf_counter_ns() - start) * 1e-9
    except StepTimeout:
        result, elapsed = None, limit
    finally:
        if armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    if result is None or (limit > 0 and elapsed > limit):
        result = Result.failure(
            step, f"the solve ran past step_timeout = {limit:g} s", status="timeout"
        )
    return result.checked(step), elapsed


def _cell_timed_out(scenario: Scenario, start: float) -> bool:
    return scenario.cell_timeout > 0 and time.perf_counter() - start > scenario.cell_timeout


def _cell_timeout(step: QPStep, scenario: Scenario) -> Result:
    message = f"the cell ran past cell_timeout = {scenario.cell_timeout:g} s"
    return Result.failure(step, message, status="timeout")


def _pose(
    problem: _Problem, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None,
    delta: np.ndarray | None = None,
):  # fmt: skip
    """(clean step at the true state, noisy step the solvers receive); ``delta``: the
    rate or value noise at t, when already sampled."""
    scheme, signal = problem.scheme, problem.noise
    clean = scheme.pose(t, q, dq, ddq)
    if signal.perturbs_state:
        return clean, scheme.pose(t, signal.perturb_state(q, t), dq, ddq)
    return clean, signal.apply(clean, delta=delta)


def _noise_samples(problem: _Problem, scenario: Scenario) -> np.ndarray | None:
    """The rate or value noise at every step time, sampled at once (None for none and
    for state noise)."""
    signal = problem.noise
    if not signal.perturbs_data:
        return None
    size = problem.scheme.n + problem.scheme.m
    return signal.samples(np.arange(scenario.steps) * scenario.period, size)


def _new_solver(spec: SolverSpec):
    return solver_registry.load(spec.name, **spec.params)


def _warm_up(spec: SolverSpec, problem: _Problem, scenario: Scenario) -> None:
    """Unrecorded solves on a throwaway instance (imports, caches, allocations)."""
    if scenario.warmup_steps == 0:
        return
    solver = _new_solver(spec)
    n = problem.robot.n
    q, dq = problem.q0.copy(), np.zeros(n)
    _, first = _pose(problem, 0.0, q, dq, np.zeros(n))
    solver.reset(first, y0=spec.y0)
    with _HeldInterrupt() as held:
        for k in range(min(scenario.warmup_steps, scenario.steps)):
            _, step = _pose(problem, k * scenario.period, q, dq, np.zeros(n))
            solver.solve(step, scenario.period, solver.prepare(step))
            held.poll()


def _closed_loop(job: Job) -> list[CellOutput]:
    scenario = job.scenario
    (spec,) = job.solvers
    problem = _build(scenario)
    _warm_up(spec, problem, scenario)
    cell = Cell(scenario, spec)
    solver = _new_solver(spec)
    recorder = _Recorder(cell, solver_registry.info(spec.name)[0].kind)
    robot, scheme, h = problem.robot, problem.scheme, scenario.period
    acceleration_level = scheme.level == "acceleration"
    q, dq = problem.q0.copy(), np.zeros(robot.n)
    ddq = np.zeros(robot.n)
    clean_steps, qs, dqs, ddqs = [], [], [], []
    deltas = _noise_samples(problem, scenario)
    with _HeldInterrupt() as held:
        for k in range(scenario.steps):
            held.poll()
            t = k * h
            delta = None if deltas is None else deltas[k]
            clean, noisy = _pose(problem, t, q, dq, ddq if acceleration_level else None, delta)
            if k == 0:
                solver.reset(noisy, y0=spec.y0)
            if _cell_timed_out(scenario, recorder.wall_start):
                result, elapsed = _cell_timeout(noisy, scenario), np.nan
            else:
                result, elapsed = _timed_solve(solver, noisy, h, scenario.step_timeout)
            recorder.add(result, elapsed)
            clean_steps.append(clean)
            qs.append(q)
            dqs.append(dq)
            if not result.ok:
                # The robot cannot be driven without a solution: the cell ends here.
                ddqs.append(np.full(robot.n, np.nan))
                break
            q_next, dq_next = scheme.advance(q, dq, result.x, h)
            ddq = (dq_next - dq) / h
            ddqs.append(ddq)
            q, dq = q_next, dq_next
    count = len(qs)
    times = np.arange(count) * h
    error = robot.positions(np.array(qs)) - scheme.path.positions(times)
    columns = {
        "step": np.arange(count), "t": times, "q": qs, "dq": dqs, "ddq": ddqs,
        "pos_err_x": error[:, 0], "pos_err_y": error[:, 1], "pos_err_z": error[:, 2],
        "pos_err": np.linalg.norm(error, axis=1),
        "drift": np.linalg.norm(np.array(qs) - problem.q0, axis=1),
    }  # fmt: skip
    return [recorder.output(clean_steps, columns)]


def _lockstep(job: Job) -> list[CellOutput]:
    """The reference rollout first (posing every step once, noise applied once), then
    each solver over all of its steps, then the metrics of each cell in one batch."""
    scenario = job.scenario
    problem = _build(scenario)
    for spec in job.solvers:
        _warm_up(spec, problem, scenario)
    robot, scheme, h = problem.robot, problem.scheme, scenario.period
    started = time.perf_counter()
    q, dq = problem.q0.copy(), np.zeros(robot.n)
    signal = problem.noise
    measured = signal.perturbs_state
    clean_steps, noisy_steps, x_star, qs, dqs, ddqs = [], [], [], [], [], []
    for k in range(scenario.steps):
        # The reference rollout is driven by the exact solution of the noise-free step.
        if measured:  # the state noise changes the posed data: posed step by step
            clean, noisy = _pose(problem, k * h, q, dq, None)
            noisy_steps.append(noisy)
        else:
            clean = scheme.pose(k * h, q, dq)
        clean_steps.append(clean)
        qs.append(q)
        dqs.append(dq)
        try:
            x = clean.exact()[0]
        except SingularStepError:
            x_star.append(np.full(robot.n, np.nan))
            ddqs.append(np.full(robot.n, np.nan))
            break  # the reference cannot go on past a singular step
        x_star.append(x)
        q_next, dq_next = scheme.advance(q, dq, x, h)
        ddqs.append((dq_next - dq) / h)
        q, dq = q_next, dq_next
        if _cell_timed_out(scenario, started):
            break  # no solver could finish the steps posed so far in time anyway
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
        recorder = _Recorder(Cell(scenario, spec), solver_registry.info(spec.name)[0].kind)
        solver.reset(noisy_steps[0], y0=spec.y0)
        with _HeldInterrupt() as held:
            for noisy in noisy_steps:
                held.poll()
                if _cell_timed_out(scenario, recorder.wall_start):
                    recorder.add(_cell_timeout(noisy, scenario), np.nan)
                    break  # the cell ends at its first step past the limit
                recorder.add(*_timed_solve(solver, noisy, h, scenario.step_timeout))
        outputs.append(recorder.output(clean_steps, columns, np.array(x_star)))
    return outputs


def run_job(job: Job) -> list[CellOutput]:
    """Run a job and return one CellOutput per cell (the caller writes the shards)."""
    if job.scenario.mode == "lockstep":
        return _lockstep(job)
    return _closed_loop(job)
