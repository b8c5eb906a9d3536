"""The compiled engine: closed-loop cells run whole in one compiled call.

``engine = "compiled"`` (a matrix setting, or ``ndqp run --engine compiled``) runs each
closed-loop cell whose solver has a compiled step (:meth:`solvers.base.Solver.compiled_step`:
z-rnn, ie-rnn, vp-ie-rnn, exact) and whose scheme, path and robot the compiled pose
expresses (:func:`problems.schemes.compiled.unsupported`) in
:func:`bench.engine_kernel.rollout`: posing, noise, the solver, the metrics and the
state update of every step in one numba call, and the seeds of a job (a batch of
scenarios that differ only in their seed, :meth:`bench.matrix.Matrix.jobs`) in one call.

Every other cell of such a matrix runs on the reference engine (:mod:`bench.job`), and
its summary row says why (``engine_note``); lockstep cells always do (they time every
solve). Both engines give the same results to roundoff (tests/bench/test_engine.py:
1e-10 in q over 1 s cells).

Timing honesty: the compiled engine cannot time each solve. Its cells' ``solve_s``,
``solve_us_*`` are NaN; ``rollout_us_per_step`` is the compiled call's wall time divided
by the steps it ran (the whole step: posing, noise, solver, metrics), averaged over the
seeds of the call. Solver-timing comparisons stay on the reference engine.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

import solvers as solver_registry
from bench import engine_kernel
from bench.assembly import Problem, build
from bench.matrix import Cell, Job, Scenario, SolverSpec
from bench.matrix_file import ENGINES  # noqa: F401  (one definition)
from bench.recording import CellOutput, _summarise, cell_keys, step_table
from problems.schemes import compiled as compiled_schemes
from solvers import compiled as compiled_solvers

_CHANNELS = {"rate": engine_kernel.RATE, "value": engine_kernel.VALUE, "state": engine_kernel.STATE}


def unsupported(scenario: Scenario, problem: Problem, solver: Any) -> str:
    """Why a cell cannot run on the compiled engine ("" if it can): the reason its summary
    row gives (``engine_note``) when it runs on the reference engine instead."""
    if scenario.mode != "closed-loop":
        return "lockstep cells time every solve: the reference engine runs them"
    if scenario.step_timeout > 0 or scenario.cell_timeout > 0:
        return "step_timeout and cell_timeout need the reference engine's clock"
    if solver.compiled_step() is None:
        return f"solver {solver.name!r} has no compiled step"
    return compiled_schemes.unsupported(problem.scheme)


def _noise(problem: Problem, scenario: Scenario) -> tuple[int, np.ndarray]:
    """(channel code, DeltaN at every step time (K, size)) of a scenario's noise."""
    signal = problem.noise
    times = np.arange(scenario.steps) * scenario.period
    if signal.perturbs_data:
        size = problem.scheme.n + problem.scheme.m
        return _CHANNELS[signal.channel], np.array(signal.samples(times, size), dtype=float)
    if signal.perturbs_state:
        return engine_kernel.STATE, np.array(signal.samples(times, problem.robot.n), dtype=float)
    return engine_kernel.NO_NOISE, np.zeros((1, 1))


def _y0(spec: SolverSpec, n: int) -> tuple[int, np.ndarray]:
    if spec.y0 is None:
        return 0, np.zeros(n)
    if isinstance(spec.y0, str):
        return 1, np.zeros(n)
    return 2, np.asarray(spec.y0, dtype=float).reshape(-1)


class _Rollout:
    """The output arrays of one cell's rollout."""

    def __init__(self, steps: int, n: int, record_every: int) -> None:
        self.scalars = np.full((steps, len(engine_kernel.SCALARS)), np.nan)
        self.status = np.zeros(steps, dtype=np.int64)
        self.info = np.zeros((steps, compiled_solvers.info_size(compiled_solvers.EXACT, n, 3)))
        rows = steps // record_every + 2
        self.vectors = tuple(np.full((rows, n), np.nan) for _ in range(4))  # q, dq, ddq, x


_WARM: set[tuple] = set()


def _warm_up(compiled_scheme, step, exact_params, q0) -> None:
    """One two-step rollout per kind of call in this process, so that loading the
    compiled code from numba's cache is not in the first cell's time."""
    key = (compiled_scheme.code, step.code)
    if key in _WARM:
        return
    q0 = np.array(q0, dtype=float)  # writable, as in the real calls: numba types differ
    out = _Rollout(2, q0.size, 1)
    engine_kernel.rollout(compiled_scheme, step.code, step.params, exact_params, 0,
                          np.zeros(q0.size + 3), np.zeros((2, q0.size + 3)), engine_kernel.RATE,
                          q0, 1e-3, 1, _limits_placeholder(q0.size), out.scalars, out.status,
                          out.info, *out.vectors)  # fmt: skip
    _WARM.add(key)


def precompile() -> None:
    """Compile (or load from numba's cache) the rollout in this process: the parent of a
    run calls it before its workers start, so that on a fresh checkout the kernels are
    compiled once, not by every worker at the same time (each would take half a minute
    and a few hundred MB); the workers then load them from the cache."""
    from problems import paths, robots, schemes

    robot = robots.load("jaco2")
    path = paths.load("starfish", duration=1.0, origin=robot.position(robot.q0))
    scheme = compiled_schemes.compile_scheme(schemes.load("repetitive-motion", robot, path))
    for name in ("ie-rnn", "exact"):  # the solver's code is a value: one compile serves all
        step = solver_registry.load(name).compiled_step()
        _warm_up(scheme, step, solver_registry.load("exact").compiled_step().params, robot.q0)


def _limits_placeholder(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)


def run(job: Job, held, reference_cell) -> list[CellOutput]:
    """Run a closed-loop job (one solver, one or more scenarios differing only in their
    seed) on the compiled engine, or each of its cells on the reference engine
    (``reference_cell(scenario, spec, held)``) when the compiled engine cannot run them,
    with the reason in the summary's ``engine_note``."""
    (spec,) = job.solvers
    first = job.scenario
    problem = build(first)
    solver = solver_registry.load(spec.name, **spec.params)
    reason = unsupported(first, problem, solver)
    if reason:
        outputs = []
        for scenario in job.scenarios:
            held.poll()
            (output,) = reference_cell(scenario, spec, held)
            output.summary.update(
                engine="reference", engine_note=reason, rollout_us_per_step=np.nan
            )
            outputs.append(output)
        return outputs
    step = solver.compiled_step()
    compiled_scheme = compiled_schemes.compile_scheme(problem.scheme)
    exact_params = solver_registry.load("exact").compiled_step().params
    robot = problem.robot
    limits = robot.limits
    limit_arrays = (
        np.array(limits.q_min, dtype=float), np.array(limits.q_max, dtype=float),
        np.array(limits.dq_max, dtype=float),
    )  # fmt: skip
    y0_mode, y0 = _y0(spec, problem.scheme.n + problem.scheme.m)
    _warm_up(compiled_scheme, step, exact_params, problem.q0)
    outputs = []
    for scenario in job.scenarios:
        held.poll()
        wall_start = time.perf_counter()
        # The scenarios of a batch differ only in their seed: so do their noises.
        seeded = dataclasses.replace(
            problem, noise=dataclasses.replace(problem.noise, seed=scenario.seed)
        )
        channel, noise = _noise(seeded, scenario)
        out = _Rollout(scenario.steps, robot.n, scenario.record_every)
        start = time.perf_counter()
        count = engine_kernel.rollout(
            compiled_scheme, step.code, step.params, exact_params, y0_mode, y0, noise, channel,
            np.array(problem.q0, dtype=float), scenario.period, scenario.record_every,
            limit_arrays, out.scalars, out.status, out.info, *out.vectors,
        )  # fmt: skip
        rollout_s = time.perf_counter() - start
        outputs.append(_output(scenario, spec, problem, solver, step, out, count, rollout_s,
                               wall_start))  # fmt: skip
    return outputs


def _output(scenario, spec, problem, solver, step, out: _Rollout, count: int, rollout_s: float,
            wall_start: float) -> CellOutput:  # fmt: skip
    """The cell's tables from its rollout, as the reference engine makes them."""
    cell = Cell(scenario, spec)
    kind = solver_registry.info(spec.name)[0].kind
    keys = cell_keys(cell, kind, problem.scheme.params(), solver.params())
    codes = out.status[:count]
    status = np.array([_STATUS.get(int(c), "failed") for c in codes], dtype=object)
    messages = np.array(
        [_message(c, out.info[k], scenario.period * k, step, solver, problem) for k, c in
         enumerate(codes)], dtype=object,
    )  # fmt: skip
    ok = status == "ok"
    values: dict[str, Any] = {
        name: out.scalars[:count, column] for column, name in enumerate(engine_kernel.SCALARS)
    }
    values.update(
        step=np.arange(count), t=np.arange(count) * scenario.period,
        solve_s=np.full(count, np.nan), backend_solve_s=np.full(count, np.nan),
        iterations=np.where(ok, float(solver.params().get("substeps", np.nan)), np.nan),
        status=status, message=messages,
        bound_violation=np.where(ok, 0.0, np.nan), active_bounds=np.where(ok, 0.0, np.nan),
        active_match=np.full(count, np.nan),
    )  # fmt: skip
    recorded = _recorded_steps(count, scenario.record_every)
    slots = np.where(recorded % scenario.record_every == 0, recorded // scenario.record_every, -1)
    slots[-1] = -1  # the last step's vectors are in the last row
    for name, vectors in zip(("q", "dq", "ddq", "x"), out.vectors, strict=True):
        per_step: list = [None] * count  # the kernel kept the recorded steps' vectors only
        for k, row in zip(recorded, vectors[slots], strict=True):
            per_step[k] = row
        values[name] = per_step
    rollout_us = rollout_s / max(count, 1) * 1e6
    summary = _summarise(values, count, ok)
    summary.update(wall_s=time.perf_counter() - wall_start, **keys, engine="compiled",
                   engine_note="", rollout_us_per_step=rollout_us)  # fmt: skip
    return CellOutput(cell.id, step_table(values, recorded, keys), summary)


def _recorded_steps(count: int, record_every: int) -> np.ndarray:
    """The steps the tables keep: every ``record_every``-th, and the last."""
    steps = np.arange(0, count, record_every)
    if count and steps[-1] != count - 1:
        steps = np.append(steps, count - 1)
    return steps


def _message(code: int, info: np.ndarray, t: float, step, solver, problem) -> str:
    if code == compiled_solvers.OK:
        return ""
    if code == engine_kernel.NOT_FINITE:
        return f"{problem.scheme.name}: the joint state is not finite at t={t:.6g} s"
    return compiled_solvers.message(step.code, code, int(info[0]), t, info, step.params,
                                    solver.name)  # fmt: skip


#: Status code -> the tables' status (the engine's own NOT_FINITE is a failed step).
_STATUS = {compiled_solvers.OK: "ok", compiled_solvers.DIVERGED: "diverged"}
