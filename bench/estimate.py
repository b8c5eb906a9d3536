"""What a matrix will cost before it runs (``ndqp run --dry-run``).

The cost table is measured, not guessed: each solver's wall time per step (the whole
cell: posing, noise, the solve and the metrics, ``wall_s / steps``), the median over the
cells of the committed runs (``results/latest``, ``results/limits``, ``results/montecarlo``)
by scheme, solver name and engine (a compiled-engine cell costs what the committed
compiled cells of its scheme and solver did; a cell the compiled engine would not run,
what the reference's did). A solver or scheme that no committed run has gets the median
of the table, and the estimate says how many cells that was.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd

from bench.matrix import Job, Matrix

#: The committed runs the cost table is measured on, relative to the repository root.
RUNS = ("results/latest", "results/limits", "results/montecarlo")
_ROOT = Path(__file__).resolve().parents[1]


def cost_table(runs: tuple[str, ...] = RUNS, root: Path = _ROOT) -> pd.Series:
    """Median wall time per step [s] by (scheme, solver name, engine); empty without the
    runs."""
    frames = []
    for run in runs:
        path = root / run / "summary.parquet"
        if path.is_file():
            frame = pd.read_parquet(path)
            if "engine" not in frame:  # a run from before the compiled engine
                frame["engine"] = "reference"
            frames.append(frame[["scheme", "solver_name", "engine", "wall_s", "steps"]])
    if not frames:
        return pd.Series(dtype=float)
    cells = pd.concat(frames, ignore_index=True)
    cells = cells[(cells["steps"] > 0) & cells["wall_s"].notna()]
    per_step = cells["wall_s"] / cells["steps"]
    return per_step.groupby([cells["scheme"], cells["solver_name"], cells["engine"]]).median()


def _key(scenario, solver_name: str, table: pd.Series) -> tuple[str, str, str]:
    """The cost table's key of a cell: its engine the compiled one where the scenario asks
    for it and the table has compiled cells of that scheme and solver."""
    compiled = (scenario.scheme, solver_name, "compiled")
    if scenario.engine == "compiled" and scenario.mode == "closed-loop" and compiled in table:
        return compiled
    return (scenario.scheme, solver_name, "reference")


def dry_run(matrix: Matrix, jobs: int, table: pd.Series | None = None) -> list[str]:
    """The lines ``ndqp run --dry-run`` prints: cells by scheme and solver, and the
    estimated wall time on ``jobs`` workers (nothing is run or written)."""
    table = cost_table() if table is None else table
    cells = matrix.cells
    counts = Counter((c.scenario.scheme, c.solver.label) for c in cells)
    index = set(table.index)
    fallback = float(table.median()) if len(table) else float("nan")
    total, guessed = 0.0, 0
    lines = [f"{matrix.name}: {len(cells)} cells, {len(matrix.scenarios)} problems, "
             f"{len(matrix.solvers)} solvers"]  # fmt: skip
    lines.append(f"  {'scheme':<20} {'solver':<28} {'cells':>5} {'steps':>9} {'est. [s]':>9}")
    for (scheme, label), count in sorted(counts.items()):
        mine = [c for c in cells if c.scenario.scheme == scheme and c.solver.label == label]
        known = all(_key(c.scenario, c.solver.name, index) in index for c in mine)
        guessed += 0 if known else count
        seconds = sum(
            c.scenario.steps * float(table.get(_key(c.scenario, c.solver.name, index), fallback))
            for c in mine
        )
        steps = sum(c.scenario.steps for c in mine)
        total += seconds
        mark = "" if known else " *"
        lines.append(f"  {scheme:<20} {label:<28} {count:>5} {steps:>9} {seconds:>9.1f}{mark}")
    if not len(table):
        lines.append("no cost table (no committed run found): no estimate")
        return lines
    lines.append(
        f"estimated wall time: {_duration(total / max(jobs, 1))} on {jobs} worker(s) "
        f"({_duration(total)} of cell time; from the committed runs' wall time per step"
        + (
            f"; * {guessed} cells of solvers or schemes they lack, at their median)"
            if guessed
            else ")"
        )
    )
    lines.append("nothing was run or written (--dry-run)")
    return lines


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def job_cost(job: Job, table: pd.Series) -> float:
    """A job's expected wall time [s] from ``table`` (:func:`cost_table`): its cells'
    steps times their solver's cost per step, the table's median where it has none, and
    the steps themselves when the table is empty (every step alike)."""
    if not len(table):
        return float(job.steps)
    fallback = float(table.median())
    index = set(table.index)
    return sum(
        scenario.steps * float(table.get(_key(scenario, spec.name, index), fallback))
        for scenario in job.scenarios
        for spec in job.solvers
    )
