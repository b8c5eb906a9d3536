"""Command-line filters and overrides of a matrix (``ndqp run --solvers ... --engine ...``)."""

from __future__ import annotations

import math
from dataclasses import replace

from bench.config_errors import Errors, suggest, timing_problem
from bench.matrix import Matrix
from problems.errors import ConfigError


def select(
    matrix: Matrix,
    solvers: list[str] | None = None,
    schemes: list[str] | None = None,
    noises: list[str] | None = None,
    modes: list[str] | None = None,
    duration: float | None = None,
    period: float | None = None,
    engine: str | None = None,
) -> Matrix:
    """A sub-matrix (command-line filters and overrides: ``engine`` for every
    scenario), validated again."""
    errors = Errors(matrix.source)
    for flag, wanted, valid in (
        ("--solvers", solvers, _labels(matrix.solvers)),
        ("--schemes", schemes, sorted({s.scheme for s in matrix.scenarios})),
        ("--noises", noises, sorted({s.noise for s in matrix.scenarios})),
        ("--modes", modes, sorted({s.mode for s in matrix.scenarios})),
    ):
        for item in wanted or []:
            if item not in valid:
                errors.add(
                    flag,
                    f"{item!r} is not in this matrix{suggest(item, valid)}; it has: {', '.join(valid)}",
                )
    for flag, value in (("--duration", duration), ("--period", period)):
        if value is not None and not (math.isfinite(value) and value > 0):
            errors.add(flag, f"must be a positive number of seconds, got {value}")
    errors.raise_if_any()
    scenarios = [
        s for s in matrix.scenarios
        if (not schemes or s.scheme in schemes) and (not noises or s.noise in noises)
        and (not modes or s.mode in modes)
    ]  # fmt: skip
    scenarios = [
        replace(
            s,
            duration=duration or s.duration,
            period=period or s.period,
            engine=engine or s.engine,
        )
        for s in scenarios
    ]
    # Most steps first: one line for an override that breaks several timings.
    pairs = sorted({(s.period, s.duration) for s in scenarios}, key=lambda p: (-p[1] / p[0], p[0]))
    problems = [problem for pair in pairs if (problem := timing_problem(*pair))]
    if problems:
        more = f" (and {len(problems) - 1} other timings)" if len(problems) > 1 else ""
        errors.add("--period/--duration", problems[0] + more)
    errors.raise_if_any()
    chosen = [
        s for s in matrix.solvers
        if not solvers or s.label in solvers or s.label.split("@")[0] in solvers
    ]  # fmt: skip
    result = replace(matrix, scenarios=tuple(scenarios), solvers=tuple(chosen))
    result = replace(result, scenarios=tuple(s for s in scenarios if result.solvers_of(s)))
    if not result.scenarios:
        raise ConfigError(f"{matrix.source}: the filters leave no cell to run")
    return result


def _labels(specs) -> list[str]:
    """The solver labels a filter may name: each label, and the base label of a grid's
    points ("ie-rnn" for "ie-rnn@nu1=100")."""
    labels = [s.label for s in specs]
    return labels + sorted({x.split("@")[0] for x in labels if "@" in x} - set(labels))
