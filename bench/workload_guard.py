"""Runaway work refused before it starts: the steps and the memory a matrix asks for,
estimated from the matrix alone, against limits a user may lift (``ndqp run --yes``);
and ``--jobs`` capped to the cores this process may use.

A job keeps every posed step and every result of its cells until they end (the metrics
are computed over all steps at once, :mod:`bench.recording`), so its memory grows
linearly with its steps. The bytes per step below are measured: the peak RSS growth of
one job (``bench.executors.execute``: the cell and its encoded shards) over 8 000 to
32 000 steps, after a warm-up job, on Linux x86-64 with numpy 2.4 and pandas 3.1
(n: the unknowns x; "estimate": :func:`step_bytes` and :func:`solver_step_bytes`):

==========================================  ====  ==========  ==========
job                                          n    RSS / step  estimate
==========================================  ====  ==========  ==========
repetitive-motion, jaco2, closed-loop         6    5.9 kB      7.8 kB
hybrid-torque, jaco2-exp2, closed-loop        6    7.2 kB      7.8 kB
repetitive-motion, chain-12, closed-loop     12    9.9 kB     13.0 kB
repetitive-motion, chain-24, closed-loop     24   23.3 kB     30.4 kB
repetitive-motion, chain-48, closed-loop     48   71.1 kB     92.9 kB
lockstep, jaco2, 1 solver                     6    5.6 kB      7.8 kB
lockstep, jaco2, 7 solvers (quick)            6    8.9 kB     12.0 kB
lockstep, jaco2, 24 solvers, bounded          6   16.3 kB     24.0 kB
==========================================  ====  ==========  ==========

(The closed-loop fit is 3.7 kB + 0.22 kB n + 25 B n^2; the estimate takes about 1.3
times it, an upper bound for both schemes and modes; Python's own allocations,
``tracemalloc``, are about 0.9 times the RSS.) Each worker process starts at about
0.34 GB (the imports), and the parent reads every recorded step back when it
consolidates the tables: 3.4 kB per steps.parquet row (measured on results/latest,
80 202 rows, n = 6; :func:`row_bytes`).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

from bench.matrix import Job, Matrix, Scenario
from problems.errors import ConfigError

#: More control steps than this in all the matrix's cells (hours of work on a laptop).
MAX_TOTAL_STEPS = 10**8
#: More steps than this in one cell (a 10 000 s task at 1 kHz).
MAX_CELL_STEPS = 10**7
#: More memory than this for one job [bytes].
MAX_JOB_BYTES = 2e9
#: More than this fraction of the machine's memory at once.
MAX_MEMORY_FRACTION = 0.8
#: The RSS of a worker process before its first job [bytes].
WORKER_BYTES = 0.34e9

GB = 1e9


def step_bytes(n: int) -> float:
    """Memory of one step of a job [bytes] for n unknowns x (joints, and slacks)."""
    return 4800.0 + 300.0 * n + 32.0 * n * n


def solver_step_bytes(n: int) -> float:
    """What each solver of a lockstep job after the first adds per step [bytes]: its
    results (the posed steps are shared)."""
    return 512.0 + 32.0 * n


def row_bytes(n: int) -> float:
    """Memory of one steps.parquet row when the parent consolidates the tables [bytes]."""
    return 3000.0 + 64.0 * n


@functools.cache
def _joints(robot: str) -> int:
    from bench.matrix_file import JOINTS
    from problems import robots

    if robot in JOINTS:  # loaded when the matrix was
        return JOINTS[robot]
    try:
        return robots.load(robot).n
    except ConfigError:  # a plugin robot missing here: a typical arm
        return 7


def unknowns(scenario: Scenario) -> int:
    """The size of x: the robot's joints, and the task's 3 slacks when relaxed."""
    relaxed = bool(scenario.limits) and "relax" in scenario.limits
    return _joints(scenario.robot) + (3 if relaxed else 0)


def job_bytes(job: Job) -> float:
    """A job's peak memory beyond its worker's own [bytes] (see the module docstring)."""
    n = unknowns(job.scenario)
    per_step = step_bytes(n) + (len(job.solvers) - 1) * solver_step_bytes(n)
    return job.scenario.steps * per_step


def recorded_rows(scenario: Scenario) -> int:
    """The steps.parquet rows of one cell: every record_every-th step and the last one
    (failures add rows; a finished cell has few)."""
    return -(-scenario.steps // scenario.record_every) + 1


def physical_memory() -> float:
    """This machine's memory [bytes]; NaN where the OS does not say."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return math.nan


@dataclass(frozen=True)
class Workload:
    """What a matrix asks for, estimated.

    Attributes
    ----------
    cells, steps
        The cells, and their control steps in all.
    longest
        The scenario of the cell with the most steps (None without cells).
    job_bytes
        The largest job's memory [bytes].
    peak_bytes
        The memory at once [bytes]: the ``workers`` largest jobs side by side and the
        workers themselves, or the parent consolidating the tables, whichever is more.
    workers
        The worker processes that run at once.
    rows
        steps.parquet rows.
    """

    cells: int
    steps: int
    longest: Scenario | None
    job_bytes: float
    peak_bytes: float
    workers: int
    rows: int

    def exceeded(self, memory: float | None = None) -> list[str]:
        """The limits this workload is above, as phrases ([] when none); ``memory``:
        the machine's memory [bytes] (default :func:`physical_memory`)."""
        memory = physical_memory() if memory is None else memory
        out = []
        if self.steps > MAX_TOTAL_STEPS:
            out.append(f"{MAX_TOTAL_STEPS:.0e} steps in all")
        if self.longest is not None and self.longest.steps > MAX_CELL_STEPS:
            out.append(f"{MAX_CELL_STEPS:.0e} steps in a cell")
        if self.job_bytes > MAX_JOB_BYTES:
            out.append(f"{MAX_JOB_BYTES / GB:.1f} GB for a job")
        if math.isfinite(memory) and self.peak_bytes > MAX_MEMORY_FRACTION * memory:
            out.append(
                f"{MAX_MEMORY_FRACTION * memory / GB:.1f} GB at once "
                f"({MAX_MEMORY_FRACTION:.0%} of this machine's memory)"
            )
        return out

    def describe(self) -> str:
        """One line: the steps, the longest cell and the memory."""
        longest = self.longest
        if longest is None:
            return "the matrix asks for no cell"
        return (
            f"the matrix asks for {_count(self.steps)} steps in {self.cells} cells (the longest "
            f"{_count(longest.steps)} steps: {longest.duration:g} s at period {longest.period:g} s) "
            f"and about {_gb(self.peak_bytes)} of memory (the largest job {_gb(self.job_bytes)}, "
            f"{self.workers} worker(s) at once)"
        )


def _count(steps: int) -> str:
    return f"{steps:,}" if steps < 10**6 else f"{steps:.3g}"


def _gb(size: float) -> str:
    return f"{size / GB:.2g} GB" if size < 10 * GB else f"{size / GB:.0f} GB"


def estimate(matrix: Matrix, jobs: int) -> Workload:
    """The :class:`Workload` of running every cell of ``matrix`` on ``jobs`` workers."""
    cells = matrix.cells
    sizes = sorted((job_bytes(job) for job in matrix.jobs()), reverse=True)
    workers = max(1, min(jobs, len(sizes)))
    rows = sum(recorded_rows(cell.scenario) for cell in cells)
    consolidation = sum(
        recorded_rows(cell.scenario) * row_bytes(unknowns(cell.scenario)) for cell in cells
    )
    side_by_side = sum(sizes[:workers]) + workers * WORKER_BYTES
    return Workload(
        cells=len(cells),
        steps=sum(cell.scenario.steps for cell in cells),
        longest=max((cell.scenario for cell in cells), key=lambda s: s.steps, default=None),
        job_bytes=sizes[0] if sizes else 0.0,
        peak_bytes=max(side_by_side, consolidation + WORKER_BYTES),
        workers=workers,
        rows=rows,
    )


def check_workload(matrix: Matrix, jobs: int, memory: float | None = None) -> list[str]:
    """The reasons to refuse running ``matrix`` on ``jobs`` workers: [] when it is
    within every limit, else one line to print, with the numbers.

    Parameters
    ----------
    matrix
        The matrix as it will run (after ``Matrix.select``: filters and overrides).
    jobs
        The workers that run at once (after :func:`cap_jobs`).
    memory
        The machine's memory [bytes]; default :func:`physical_memory`.
    """
    workload = estimate(matrix, jobs)
    limits = workload.exceeded(memory)
    if not limits:
        return []
    return [
        f"{workload.describe()}; that is more than {_join(limits)}; refusing: pass --yes "
        "to run it anyway"
    ]


def _join(items: list[str]) -> str:
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


class WorkloadTooLarge(ConfigError):
    """A matrix above the limits of :func:`check_workload`, not confirmed (a user error:
    ``ndqp`` prints its line and exits with status 2)."""


def guard(matrix: Matrix, jobs: int, confirmed: bool = False, memory: float | None = None) -> None:
    """Raise :class:`WorkloadTooLarge` when ``matrix`` on ``jobs`` workers is above the
    limits and the user did not confirm it (``--yes``). ``memory``: as for
    :func:`check_workload` (NaN: the workers' memory is not this machine's, as on a
    remote Dask cluster; the limit of the memory at once is then not checked)."""
    reasons = [] if confirmed else check_workload(matrix, jobs, memory)
    if reasons:
        raise WorkloadTooLarge("\n".join(reasons))


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one, as in
    a container or under taskset), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def cap_jobs(jobs: int, cores: int | None = None) -> tuple[int, str | None]:
    """``jobs`` capped to the usable cores (``cores``, default :func:`usable_cores`),
    and the warning to print when it was capped (None when not): workers that share
    a core time each other, not the solvers."""
    cores = usable_cores() if cores is None else cores
    if jobs <= cores:
        return jobs, None
    return cores, (
        f"--jobs {jobs} is more than the {cores} core(s) this process may use; running "
        f"{cores} worker(s): oversubscribed workers would time each other, not the solvers"
    )
