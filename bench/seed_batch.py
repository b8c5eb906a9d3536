"""Seed batches: the compiled engine's closed-loop cells of one solver whose scenarios
differ only in their seed run as one job, in one compiled call (:mod:`bench.engine`)."""

from __future__ import annotations

from dataclasses import replace

from bench.matrix import Job, Scenario

#: At most this many seeds of a scenario go into one job: few enough to spread a study
#: over the workers and keep Ctrl-C prompt (a job polls between seeds), many enough that
#: a job's fixed costs (building the problem, starting the call) are shared.
SEED_BATCH = 25


def seedless(scenario: Scenario) -> str:
    """What a scenario is but for its seed and name: the key of a seed batch (its repr:
    a scenario holds dicts, so it does not hash)."""
    return repr(replace(scenario, seed=0, name=""))


def batched(jobs: list[Job]) -> list[Job]:
    """The compiled engine's closed-loop jobs of one solver whose scenarios differ only in
    their seed, gathered into jobs of up to :data:`SEED_BATCH` scenarios (at the place of
    the group's first job, scenarios in matrix order); every other job as it is."""
    order: list[Job | tuple] = []
    groups: dict[tuple, list[Scenario]] = {}
    solvers_of: dict[tuple, tuple] = {}
    for job in jobs:
        scenario = job.scenario
        if scenario.engine != "compiled" or scenario.mode != "closed-loop" or job.batch:
            order.append(job)
            continue
        key = (seedless(scenario), repr(job.solvers))
        if key not in groups:
            groups[key] = []
            solvers_of[key] = job.solvers
            order.append(key)
        groups[key].append(scenario)
    out = []
    for item in order:
        if isinstance(item, Job):
            out.append(item)
            continue
        scenarios, solvers = groups[item], solvers_of[item]
        for start in range(0, len(scenarios), SEED_BATCH):
            chunk = scenarios[start : start + SEED_BATCH]
            out.append(Job(chunk[0], solvers, tuple(chunk[1:])))
    return out
