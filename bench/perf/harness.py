"""The harness figures: what running a job costs beyond the solves.

* harness overhead per lockstep step: the lockstep job's wall time per step (one solver,
  exact) minus the reference rollout's exact solve and minus the timed solve calls (what
  is left: posing, noise, the loops, recording, metrics and tables) / the exact solve,
* a closed-loop task with ie-rnn: wall time / the task's simulated time.

Both time whole ``run_job`` calls, the path ``ndqp run`` takes.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from bench.job import run_job
from bench.perf.targets import CLOSED_LOOP_TASK_S
from bench.perf.timing import Figure, interleaved
from bench.perf.workload import closed_loop_job, cycling, fresh_steps, job

#: The keys of the figures this module makes, in order.
FIGURES = ("harness-overhead", "closed-loop-real-time")

#: Length [s] of the lockstep task whose overhead per step is measured.
LOCKSTEP_TASK_S = 2.0


def reference_solve() -> float:
    """The reference rollout's solve of one step [s]: ``QPStep.solve_exact`` (what the
    rollout's ``exact()`` computes once a step) on fresh steps of the same task, the
    median of interleaved rounds."""
    next_step = cycling(fresh_steps())
    return interleaved({"reference": lambda: next_step().solve_exact()})["reference"]


def lockstep_overhead(output, wall: float, reference: float) -> float:
    """The harness's own time per step [s] of a lockstep cell that took ``wall`` [s]: the
    wall time per step minus the reference solve [s] and minus the solver's timed calls
    (their mean over the table's recorded steps, an even sample of all)."""
    steps = output.summary["steps"]
    solve = float(np.nanmean(output.steps["solve_s"].to_numpy(dtype=float)))
    return wall / steps - reference - solve


def harness_figures(repeat: int = 5) -> list[Figure]:
    """Medians over ``repeat`` lockstep runs and ``repeat // 2`` closed-loop runs (the
    first run of a job in a process pays for imports and compilation caches: one
    unrecorded run first); the overhead's baseline is the exact solver's median solve."""
    lockstep = job("lockstep", ["exact"], LOCKSTEP_TASK_S)
    closed_loop = closed_loop_job(CLOSED_LOOP_TASK_S)
    run_job(lockstep)
    reference = reference_solve()
    overheads, solves, walls = [], [], []
    for _ in range(repeat):
        start = time.perf_counter()
        (output,) = run_job(lockstep)
        wall = time.perf_counter() - start
        overheads.append(lockstep_overhead(output, wall, reference))
        solves.append(output.summary["solve_us_median"] * 1e-6)
    for _ in range(max(repeat // 2, 1)):
        start = time.perf_counter()
        run_job(closed_loop)
        walls.append(time.perf_counter() - start)
    median = statistics.median
    return [
        Figure("harness-overhead", median(overheads), median(solves)),
        Figure("closed-loop-real-time", median(walls), CLOSED_LOOP_TASK_S),
    ]
