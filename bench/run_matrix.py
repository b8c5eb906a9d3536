"""Run a matrix into a run directory: resumable, parallel, nothing lost on interruption."""

from __future__ import annotations

import resource
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import pandas as pd

from bench import executors, run_files, run_lock, versions
from bench import meta as run_meta
from bench.estimate import cost_table, job_cost
from bench.interrupts import Terminated
from bench.matrix import Matrix
from bench.memory_probe import TreeMemory
from bench.progress import Progress
from bench.store import RunDirectory


@dataclass
class RunReport:
    """What a run did.

    Attributes
    ----------
    directory
        The run directory.
    ran, skipped
        Cells run now, and cells found finished (``--resume``).
    lost
        Cell id -> reason, for cells that could not be completed (a worker died, or the
        harness itself raised); ``--resume`` runs them again.
    summary, steps
        The consolidated tables.
    set_aside
        Shard files resume could not use (another run's, damaged), moved to
        ``shards/set-aside/``.
    engine_notes
        Cell id -> why a cell of a scenario asking for the compiled engine ran on the
        reference engine (also meta.json's ``reference_engine_cells``).
    """

    directory: Path
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    lost: dict[str, str] = field(default_factory=dict)
    summary: pd.DataFrame | None = None
    steps: pd.DataFrame | None = None
    set_aside: list[str] = field(default_factory=list)
    engine_notes: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not self.lost


def run(
    matrix: Matrix,
    out: str | Path,
    executor: str = "process",
    jobs: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    progress: TextIO | None = sys.stderr,
    overwrite: bool = False,
    connect_timeout: float = 10.0,
    mixed_versions: bool = False,
) -> RunReport:
    """Run every unfinished cell of ``matrix`` into ``out`` and consolidate the tables.

    Raises
    ------
    ConfigError
        If ``out`` may not be written (see :meth:`RunDirectory.open`), the executor is
        unknown or unreachable, or a resume would mix the results of other code or
        solvers (:func:`bench.versions.check_resume`; ``mixed_versions`` allows it);
        nothing is written then.
    KeyboardInterrupt, bench.interrupts.Terminated
        On Ctrl-C or SIGTERM (the caller installs :func:`bench.interrupts.handle_termination`),
        after keeping every finished cell and updating meta.json; the caller says how to
        resume.
    """
    session_started = time.perf_counter()
    if executor not in executors.EXECUTORS:
        from problems.errors import ConfigError

        raise ConfigError(
            f"unknown executor {executor!r}; valid executors: {', '.join(executors.EXECUTORS)}"
        )
    directory = RunDirectory(Path(out))
    with run_lock.hold(directory.path, "run"), run_files.tracking(directory.path), \
            TreeMemory() as memory:  # fmt: skip
        return _run_locked(matrix, directory, executor, jobs, scheduler, resume, progress,
                           overwrite, connect_timeout, session_started, mixed_versions,
                           memory)  # fmt: skip


def _run_locked(matrix, directory, executor, jobs, scheduler, resume, progress, overwrite,
                connect_timeout, session_started, mixed_versions, memory) -> RunReport:  # fmt: skip
    """:func:`run` with the directory's lock held."""
    matrix_hash = matrix.hash
    done = directory.open(matrix_hash, matrix.name, resume, overwrite, matrix)
    report = RunReport(directory.path, skipped=sorted(done), set_aside=directory.set_aside)
    # Longest first (by steps): the last jobs to finish are then short ones, which keeps
    # the workers busy until the end.
    pending = sorted(matrix.jobs(done), key=lambda job: job.steps, reverse=True)
    table = cost_table() if progress is not None else pd.Series(dtype=float)
    costs = {_job_key(j): job_cost(j, table) for j in pending}
    bar = Progress(sum(len(j.cells) for j in pending), sum(j.steps for j in pending), progress,
                   total_cost=sum(costs.values()))  # fmt: skip

    def one_pass(submit_all, jobs_to_run):
        lost_jobs = []
        for job, outcome in submit_all(jobs_to_run, matrix_hash):
            if isinstance(outcome, Exception):
                lost_jobs.append(job)
                for cell in job.cells:
                    report.lost[cell.id] = f"{type(outcome).__name__}: {outcome}"
                continue
            for cell in outcome:
                directory.write_encoded(cell)
                for cell_id in cell.cells or (cell.cell_id,):
                    report.ran.append(cell_id)
                    report.lost.pop(cell_id, None)
            bar.update(len(job.cells), job.steps, costs[_job_key(job)])
        return lost_jobs

    if any(j.scenario.engine == "compiled" and j.scenario.mode == "closed-loop" for j in pending):
        from bench import engine

        engine.precompile()  # once here, not in every worker at once (time and memory)
    # The executor is started before anything is written: an unreachable scheduler
    # leaves no run directory behind.
    with executors.executor(executor, jobs, scheduler, connect_timeout) as submit_all:
        # Collected before --overwrite clears the directory: clearing a run committed in
        # the repository would make the source tree look modified ("-dirty").
        fresh = run_meta.collect(matrix, executor, jobs)
        meta = (directory.read_meta() if done else None) or fresh
        if meta is not fresh:
            versions.check_resume(directory.path, meta, fresh, mixed_versions)
        if overwrite:
            directory.clear()
        meta.update(executor=executor, jobs=jobs, complete=False, resumed=bool(done), finished=None)
        earlier_s = float(meta.get("elapsed_s") or 0.0)  # the sessions before a --resume
        directory.path.mkdir(parents=True, exist_ok=True)
        directory.write_meta(meta)
        try:
            lost_jobs = one_pass(submit_all, pending)
        except (KeyboardInterrupt, Terminated):
            meta.update(elapsed_s=earlier_s + time.perf_counter() - session_started)
            directory.write_meta(meta)
            raise
    # A dead worker breaks its whole pool, losing the jobs in flight beside it: each lost
    # job gets one more try in a fresh pool of its own, so that a job that kills its
    # worker again loses only itself.
    try:
        for job in lost_jobs:
            with executors.executor(executor, 1, scheduler, connect_timeout) as submit_all:
                one_pass(submit_all, [job])
    except (KeyboardInterrupt, Terminated):
        meta.update(elapsed_s=earlier_s + time.perf_counter() - session_started)
        directory.write_meta(meta)
        raise
    report.steps, report.summary = directory.consolidate(matrix_hash)
    # Complete: the consolidated rows are the matrix's cells, no more and no fewer.
    missing = {c.id for c in matrix.cells} - set(report.summary["cell"])
    for cell in sorted(missing - set(report.lost)):
        report.lost[cell] = "its shards are missing from the run directory"
    summary = report.summary
    if "engine_note" in summary:
        noted = summary[summary["engine_note"].astype(str) != ""]
        report.engine_notes = dict(zip(noted["cell"], noted["engine_note"], strict=True))
    meta.update(
        peak_rss_mb=_peak_rss_mb(jobs, memory),
        reference_engine_cells=report.engine_notes,
        finished=run_meta.now(), complete=report.complete, lost_cells=sorted(report.lost),
        elapsed_s=earlier_s + time.perf_counter() - session_started,
    )  # fmt: skip
    directory.write_meta(meta)
    return report


def _peak_rss_mb(jobs: int, memory: TreeMemory) -> dict[str, float]:
    """This session's peak resident memory [MB]: the parent's and its workers' together,
    sampled (``sampled``, :class:`bench.memory_probe.TreeMemory`); the parent's own peak,
    the largest finished worker's (Linux reports only the largest child's), and their
    upper bound, parent + jobs x largest worker (the peaks need not coincide)."""
    memory.sample()
    parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    worker = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"sampled": round(memory.peak_mb, 1), "parent": round(parent, 1),
            "largest_worker": round(worker, 1), "bound": round(parent + jobs * worker, 1)}  # fmt: skip


def _job_key(job) -> tuple:
    """A job's identity across executors (which may hand back copies of the job)."""
    return (tuple(s.id for s in job.scenarios), tuple(spec.label for spec in job.solvers))
