"""What a matrix will cost before it runs (``ndqp run --dry-run``).

The cost table is measured, not guessed: each solver's wall time per step (the whole
cell: posing, noise, the solve and the metrics, ``wall_s / steps``), the median over the
cells of the committed runs (``results/latest``, ``results/limits``) by scheme and solver
name. A solver or scheme that no committed run has gets the median of the table, and the
estimate says how many cells that was.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd

from bench.matrix import Job, Matrix

#: The committed runs the cost table is measured on, relative to the repository root.
RUNS = ("results/latest", "results/limits")
_ROOT = Path(__file__).resolve().parents[1]


def cost_table(runs: tuple[str, ...] = RUNS, root: Path = _ROOT) -> pd.Series:
    """Median wall time per step [s] by (scheme, solver name); empty without the runs."""
    frames = []
    for run in runs:
        path = root / run / "summary.parquet"
        if path.is_file():
            frames.append(
                pd.read_parquet(path, columns=["scheme", "solver_name", "wall_s", "steps"])
            )
    if not frames:
        return pd.Series(dtype=float)
    cells = pd.concat(frames, ignore_index=True)
    cells = cells[(cells["steps"] > 0) & cells["wall_s"].notna()]
    per_step = cells["wall_s"] / cells["steps"]
    return per_step.groupby([cells["scheme"], cells["solver_name"]]).median()


def dry_run(matrix: Matrix, jobs: int, table: pd.Series | None = None) -> list[str]:
    """The lines ``ndqp run --dry-run`` prints: cells by scheme and solver, and the
    estimated wall time on ``jobs`` workers (nothing is run or written)."""
    table = cost_table() if table is None else table
    cells = matrix.cells
    counts = Counter((c.scenario.scheme, c.solver.label) for c in cells)
    fallback = float(table.median()) if len(table) else float("nan")
    total, guessed = 0.0, 0
    lines = [f"{matrix.name}: {len(cells)} cells, {len(matrix.scenarios)} problems, "
             f"{len(matrix.solvers)} solvers"]  # fmt: skip
    lines.append(f"  {'scheme':<20} {'solver':<28} {'cells':>5} {'steps':>9} {'est. [s]':>9}")
    for (scheme, label), count in sorted(counts.items()):
        mine = [c for c in cells if c.scenario.scheme == scheme and c.solver.label == label]
        steps = sum(c.scenario.steps for c in mine)
        key = (scheme, mine[0].solver.name)
        known = key in table.index
        guessed += 0 if known else count
        seconds = steps * (float(table[key]) if known else fallback)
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
    scheme = job.scenario.scheme
    steps = sum(scenario.steps for scenario in job.scenarios)
    return sum(steps * float(table.get((scheme, spec.name), fallback)) for spec in job.solvers)
