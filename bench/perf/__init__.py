"""``ndqp perf``: what the suite's own code costs, as ratios measured in one run.

Every figure is a ratio to a baseline timed in the same process, interleaved with it
(A, B, A, B, ...) and reduced to the median over rounds, so that a shared, noisy machine
moves both alike. Where to find what:

* :mod:`~bench.perf.targets`: every figure's name, target, unit, direction and issue,
* :mod:`~bench.perf.timing`: :func:`interleaved` and :class:`Figure`,
* :mod:`~bench.perf.workload`: the problems, steps and jobs that are timed,
* :mod:`~bench.perf.baselines`: the hand-written baselines (bare Pinocchio, numpy,
  native OSQP, ProxQP and Clarabel loops),
* :mod:`~bench.perf.micro`: posing, the neural step, the warm adapters,
* :mod:`~bench.perf.harness`: the harness overhead, the closed-loop real-time factor,
* :mod:`~bench.perf.scaling`: steps, joints, cores (pool, Dask), memory,
* :mod:`~bench.perf.output`: perf.csv, perf.md, the scaling tables, scaling_dof.png.
"""

from __future__ import annotations

import time
from pathlib import Path

from bench.perf import engine_figures, harness, micro, output, scaling
from bench.perf.scaling import slopes
from bench.perf.timing import Figure, interleaved

__all__ = ["FIGURES", "PERF_DIR", "Figure", "interleaved", "main", "slopes"]

PERF_DIR = "perf"

#: Every figure's key, in the order of perf.csv (that of bench.perf.targets.TARGETS).
FIGURES = micro.FIGURES + harness.FIGURES + engine_figures.FIGURES + scaling.FIGURES


def main(out: str | Path, cores: bool = True) -> list[Figure]:
    """Measure everything, print the figures, write DIR/perf/{perf.csv,perf.md,...}."""
    directory = Path(out) / PERF_DIR
    directory.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    figures = micro.micro_figures() + harness.harness_figures() + engine_figures.compiled_figures()
    steps = scaling.scaling_steps()
    dof = scaling.scaling_dof()
    fitted = slopes(dof)
    core_rows = scaling.scaling_cores() if cores else []
    figures += scaling.cores_figures(core_rows)
    figures.append(scaling.memory_figure())  # after the pool runs: their workers count
    figures.append(scaling.steps_figure(steps))
    figures += engine_figures.committed_figures(out)
    figures.sort(key=lambda figure: FIGURES.index(figure.key))  # perf.csv's order
    output.write_csv(directory / "scaling_steps.csv", steps)
    output.write_csv(directory / "scaling_dof.csv", dof)
    output.write_csv(directory / "scaling_cores.csv", core_rows)
    output.figure_dof(dof, fitted, directory / "scaling_dof.png")
    elapsed = time.perf_counter() - started
    output.write_figures(directory, figures, fitted, sorted({r["robot"] for r in dof}), elapsed)
    output.print_figures(figures)
    print(f"perf: {directory} ({elapsed:.0f} s)")
    return figures
