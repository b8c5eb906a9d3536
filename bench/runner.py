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
from bench import schema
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
    """Per-step metrics of one cell, kept for every step (the summary uses all)."""

    def __init__(self, cell: Cell, solver_kind: str) -> None:
        self.cell = cell
        self.kind = solver_kind
        self.rows: dict[str, list] = {
            c.name: [] for c in schema.STEP_COLUMNS if c.name not in schema.KEY_NAMES
        }
        self.wall_start = time.perf_counter()

    def add(self, **values: Any) -> None:
        for name, column in self.rows.items():
            column.append(values.get(name, np.nan))

    def output(self) -> CellOutput:
        cell, scenario = self.cell, self.cell.scenario
        frame = pd.DataFrame(self.rows)
        summary = _summarise(frame)
        summary.update(
            cell=cell.id, solver=cell.solver.label, solver_name=cell.solver.name, kind=self.kind,
            wall_s=time.perf_counter() - self.wall_start, **scenario.keys(),
        )  # fmt: skip
        keep = frame["step"] % scenario.record_every == 0
        keep.iloc[-1] = True  # always keep the last step
        keep |= frame["status"] != "ok"  # and every failure
        thinned = frame.loc[keep].reset_index(drop=True)
        for name, value in {
            "cell": cell.id,
            "solver": cell.solver.label,
            **scenario.keys(),
        }.items():
            thinned[name] = value
        return CellOutput(cell.id, schema.conform(thinned, schema.STEP_COLUMNS), summary)


def _last(series: pd.Series) -> float:
    valid = series.dropna()
    return float(valid.iloc[-1]) if len(valid) else np.nan


def _max(series: pd.Series) -> float:
    return float(series.max()) if series.notna().any() else np.nan


def _median(series: pd.Series) -> float:
    return float(series.median()) if series.notna().any() else np.nan


def _summarise(frame: pd.DataFrame) -> dict[str, Any]:
    bad = frame[frame["status"] != "ok"]
    times_us = frame.loc[frame["status"] == "ok", "solve_s"].to_numpy() * 1e6
    percentiles = np.percentile(times_us, [50, 90, 99]) if len(times_us) else [np.nan] * 3
    return {
        "steps": len(frame),
        "failures": len(bad),
        "pos_err_max": _max(frame["pos_err"]),
        "pos_err_final": float(frame["pos_err"].iloc[-1]) if len(frame) else np.nan,
        "x_err_max": _max(frame["x_err"]),
        "x_err_final": _last(frame["x_err"]),
        "x_err_median": _median(frame["x_err"]),
        "residual_final": _last(frame["residual"]),
        "residual_median": _median(frame["residual"]),
        "drift_final": float(frame["drift"].iloc[-1]) if len(frame) else np.nan,
        "solve_us_median": float(percentiles[0]),
        "solve_us_p90": float(percentiles[1]),
        "solve_us_p99": float(percentiles[2]),
        "status": str(bad["status"].iloc[0]) if len(bad) else "ok",
        "message": str(bad["message"].iloc[0]) if len(bad) else "",
    }


class StepTimeout(BaseException):
    """Raised by the step alarm; a BaseException so that Solver.solve lets it through."""


def _on_alarm(signum, frame):
    raise StepTimeout


def _timed_solve(solver, step: QPStep, h: float, limit: float = 0.0):
    """(checked result, solve time [s]). With a limit [s] a solve that runs past it is
    interrupted by SIGALRM where signals can be used (a worker's main thread) and is
    a "timeout"; elsewhere a solve that returns after the limit is one."""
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


def _accuracy(clean: QPStep, result) -> dict[str, float]:
    """Metrics of a result against the noise-free step."""
    out = {"cond_j": clean.condition_j()}
    if not result.ok:
        return out
    primal, dual = clean.residuals(result.x, result.lam)
    out.update(primal_res=primal, dual_res=dual, residual=clean.kkt_residual(result.x, result.lam))
    try:
        x_star, _ = clean.exact()
        out["x_err"] = float(np.linalg.norm(result.x - x_star))
    except SingularStepError:
        pass  # no exact reference at a singular step: x_err stays NaN
    return out


def _pose(problem: _Problem, t: float, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None):
    """(clean step at the true state, noisy step the solvers receive)."""
    scheme, signal = problem.scheme, problem.noise
    clean = scheme.pose(t, q, dq, ddq)
    if signal.channel == "state" and signal.kind != "none":
        measured = scheme.pose(t, signal.perturb_state(q, t), dq, ddq)
        return clean, measured
    return clean, signal.apply(clean)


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
    for k in range(min(scenario.warmup_steps, scenario.steps)):
        _, step = _pose(problem, k * scenario.period, q, dq, np.zeros(n))
        solver.solve(step, scenario.period, solver.prepare(step))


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
    for k in range(scenario.steps):
        t = k * h
        clean, noisy = _pose(problem, t, q, dq, ddq if acceleration_level else None)
        if k == 0:
            solver.reset(noisy, y0=spec.y0)
        if _cell_timed_out(scenario, recorder.wall_start):
            message = f"the cell ran past cell_timeout = {scenario.cell_timeout:g} s"
            result, elapsed = Result.failure(noisy, message, status="timeout"), np.nan
        else:
            result, elapsed = _timed_solve(solver, noisy, h, scenario.step_timeout)
        error = robot.position(q) - scheme.path(t)[0]
        base = {
            "step": k, "t": t, "solve_s": elapsed, "status": result.status, "message": result.message,
            "backend_solve_s": result.solve_s, "iterations": result.iterations,
            "pos_err_x": error[0], "pos_err_y": error[1], "pos_err_z": error[2],
            "pos_err": float(np.linalg.norm(error)), "drift": float(np.linalg.norm(q - problem.q0)),
            "q": q.copy(), "dq": dq.copy(), **_accuracy(clean, result),
        }  # fmt: skip
        if not result.ok:
            # The robot cannot be driven without a solution: the cell ends here.
            recorder.add(**base, ddq=np.full(robot.n, np.nan), x=np.full(robot.n, np.nan))
            break
        q_next, dq_next = scheme.advance(q, dq, result.x, h)
        ddq = (dq_next - dq) / h
        recorder.add(**base, ddq=ddq, x=result.x.copy())
        q, dq = q_next, dq_next
    return [recorder.output()]


def _lockstep(job: Job) -> list[CellOutput]:
    scenario = job.scenario
    problem = _build(scenario)
    for spec in job.solvers:
        _warm_up(spec, problem, scenario)
    chosen = [(spec, _new_solver(spec)) for spec in job.solvers]
    recorders = [
        _Recorder(Cell(scenario, spec), solver_registry.info(spec.name)[0].kind)
        for spec, _ in chosen
    ]
    robot, scheme, h = problem.robot, problem.scheme, scenario.period
    q, dq = problem.q0.copy(), np.zeros(robot.n)
    for k in range(scenario.steps):
        t = k * h
        # The reference rollout is driven by the exact solution of the noise-free step.
        clean, noisy = _pose(problem, t, q, dq, None)
        try:
            x_star, _ = clean.exact()
            q_next, dq_next = scheme.advance(q, dq, x_star, h)
            ddq = (dq_next - dq) / h
        except SingularStepError:
            x_star, ddq = None, np.full(robot.n, np.nan)
        shared = {
            "step": k, "t": t, "drift": float(np.linalg.norm(q - problem.q0)),
            "q": q.copy(), "dq": dq.copy(), "ddq": ddq,
        }  # fmt: skip
        out_of_time = _cell_timed_out(scenario, recorders[0].wall_start)
        for (spec, solver), recorder in zip(chosen, recorders, strict=True):
            if k == 0:
                solver.reset(noisy, y0=spec.y0)
            if out_of_time:
                message = f"the cell ran past cell_timeout = {scenario.cell_timeout:g} s"
                result, elapsed = Result.failure(noisy, message, status="timeout"), np.nan
            else:
                result, elapsed = _timed_solve(solver, noisy, h, scenario.step_timeout)
            recorder.add(
                **shared, solve_s=elapsed, status=result.status, message=result.message,
                backend_solve_s=result.solve_s, iterations=result.iterations,
                x=result.x.copy(), **_accuracy(clean, result),
            )  # fmt: skip
        if x_star is None or out_of_time:
            break  # the reference cannot go on past a singular step, nor past the time limit
        q, dq = q_next, dq_next
    return [recorder.output() for recorder in recorders]


def run_job(job: Job) -> list[CellOutput]:
    """Run a job and return one CellOutput per cell (the caller writes the shards)."""
    if job.scenario.mode == "lockstep":
        return _lockstep(job)
    return _closed_loop(job)
