"""The performance targets: one table, one row per figure ``ndqp perf`` reports.

Every :class:`~bench.perf.timing.Figure` is made from a key of :data:`TARGETS` and takes
its name, target, unit and direction from that row; no target is written anywhere else.

Every row is the target in force: issue 7 set most of them, issue 14 those on bounded
steps (joint limits as bounds lb <= x <= ub), issue 15 those on the bound-respecting
neural solvers' steps (lvi-pdnn against z-rnn, the NCP networks against a numpy solve of
their (3n + m)-square system; lvi-pdnn also reported, without a target, at the 150
substeps the limits matrix runs). When a later issue replaces a target
(issue 18 will replace several), edit the row's ``target`` and ``issue`` together, so
that the table always says which issue set what is measured against, and record the
change in the CHANGELOG.
"""

from __future__ import annotations

import dataclasses

LOWER, HIGHER = "lower", "higher"

#: Task length [s] of the paper matrix in the core-scaling runs, part of the speed-up
#: figure's definition: long enough that the runs' fixed serial part (worker start-up,
#: consolidation: about 2.5 s here) does not dominate, short enough for the script's
#: two-minute budget.
CORES_TASK_S = 0.6

#: Length [s] of the closed-loop task whose wall time is compared with real time.
CLOSED_LOOP_TASK_S = 8.0

#: Target [s] of the default run's wall time (`ndqp run paper --jobs 2`; issue 7 set
#: 180 s, issue 18 90 s): the report compares the run's own elapsed time with it, and
#: ``ndqp perf`` prints the committed run's (it does not run it).
DEFAULT_RUN_S = 90.0


@dataclasses.dataclass(frozen=True)
class Target:
    """One figure's definition and target.

    Attributes
    ----------
    figure
        The figure's name: the ``figure`` column of perf.csv and perf.md.
    target
        What the measured quantity must reach; None for a figure reported without one.
    unit
        "ratio": value / baseline is compared with the target. Any other unit ("MB",
        "exp"): the value itself is compared, the baseline is only printed.
    better
        :data:`LOWER` (the quantity must not exceed the target) or :data:`HIGHER`
        (it must reach it).
    issue
        The issue that set the target (or, for a reported figure, asked for it).
    """

    figure: str
    target: float | None
    unit: str = "ratio"
    better: str = LOWER
    issue: int = 7

    def __post_init__(self) -> None:
        if self.better not in (LOWER, HIGHER):
            raise ValueError(f"Target.better must be {LOWER!r} or {HIGHER!r}, got {self.better!r}")


_T = Target

#: key -> target, in the order of perf.csv. Every row is current (see the module text).
TARGETS: dict[str, Target] = {
    # micro figures (bench/perf/micro.py)
    "pose-repetitive-motion": _T(
        "pose repetitive-motion + rate noise (bench.assembly.pose) / bare Pinocchio calls",
        3.0,
        issue=18,
    ),
    "pose-hybrid-torque": _T(
        "pose hybrid-torque + rate noise (bench.assembly.pose) / bare Pinocchio calls",
        2.0,
        issue=18,
    ),
    "step-z-rnn": _T("z-rnn step / numpy 9x9 solve", 3.0),
    "step-ie-rnn": _T("ie-rnn step / numpy 9x9 solve", 3.0),
    "step-lvi-pdnn": _T(
        "lvi-pdnn step, 1 Euler substep (gamma 1e5/150) / z-rnn step, 1 Euler substep; "
        "bounded JACO2 steps, bounds binding",
        1.5,
        issue=15,
    ),
    "step-lvi-pdnn-matrix": _T(
        "lvi-pdnn step at the limits matrix's setting (150 substeps) / z-rnn step at its "
        "(1 substep); bounded JACO2 steps, bounds binding",
        None,
        issue=15,
    ),
    "step-z-rnn-ncp": _T(
        "z-rnn-ncp step / numpy 21x21 solve, (3n + m)-square; bounded JACO2 steps, bounds binding",
        3.0,
        issue=15,
    ),
    "step-ie-rnn-ncp": _T(
        "ie-rnn-ncp step / numpy 21x21 solve, (3n + m)-square; bounded JACO2 steps, bounds binding",
        3.0,
        issue=15,
    ),
    "adapter-osqp": _T("osqp adapter (prepare + solve) / native update + solve", 1.3),
    "adapter-proxqp": _T("proxqp adapter (prepare + solve) / native update + solve", 1.3),
    "adapter-clarabel": _T("clarabel adapter (prepare + solve) / native update + solve", 1.3),
    "adapter-bounded-osqp": _T(
        "osqp adapter on bounded steps (bounds binding) / native update + solve, rows [J; I]",
        1.3,
        issue=14,
    ),
    "adapter-bounded-proxqp": _T(
        "proxqp adapter on bounded steps (bounds binding) / native update + solve, box",
        1.3,
        issue=14,
    ),
    "adapter-bounded-clarabel": _T(
        "clarabel adapter on bounded steps (bounds binding) / native update + solve, cone rows",
        1.3,
        issue=14,
    ),
    "bounded-reference": _T(
        "reference solve of a bounded JACO2 step (bounds binding) / exact solve without bounds",
        3.0,
        issue=14,
    ),
    # harness figures (bench/perf/harness.py)
    "harness-overhead": _T(
        "lockstep time per step (exact) - reference solve - timed solve calls / exact solve",
        1.0,
        issue=18,
    ),
    "closed-loop-real-time": _T(
        f"closed-loop {CLOSED_LOOP_TASK_S:g} s task at 1 kHz with ie-rnn: "
        f"wall time / {CLOSED_LOOP_TASK_S:g} s",
        0.02,
    ),
    # compiled-engine figures and the committed runs' own (bench/perf/engine_figures.py)
    "compiled-real-time-repetitive-motion": _T(
        f"compiled engine: closed-loop {CLOSED_LOOP_TASK_S:g} s repetitive-motion task with "
        f"ie-rnn, metrics and tables included: wall time / {CLOSED_LOOP_TASK_S:g} s",
        0.004,
        issue=18,
    ),
    "compiled-real-time-hybrid-torque": _T(
        f"compiled engine: closed-loop {CLOSED_LOOP_TASK_S:g} s hybrid-torque task with "
        f"ie-rnn, metrics and tables included: wall time / {CLOSED_LOOP_TASK_S:g} s",
        0.01,
        issue=18,
    ),
    "compiled-step-repetitive-motion": _T(
        "compiled engine: time per repetitive-motion step (whole loop) / bare Pinocchio calls",
        1.0,
        issue=18,
    ),
    "compiled-step-hybrid-torque": _T(
        "compiled engine: time per hybrid-torque step (whole loop) / bare Pinocchio calls",
        1.0,
        issue=18,
    ),
    "montecarlo-wall": _T(
        "montecarlo matrix, 2 cores: wall time [s] (committed run's meta.json)",
        360.0,
        "s",
        issue=18,
    ),
    "montecarlo-memory": _T(
        "montecarlo matrix: peak memory of the run, parent and workers sampled [MB] (meta.json)",
        2048.0,
        "MB",
        issue=18,
    ),
    "default-run-wall": _T(
        "default run (make run: paper matrix, 2 cores): wall time [s] (results/latest meta.json)",
        DEFAULT_RUN_S,
        "s",
        issue=18,
    ),
    # scaling figures (bench/perf/scaling.py)
    "speed-up-2-workers": _T(
        f"speed-up, process pool 2 workers against 1 (paper, {CORES_TASK_S:g} s, best of 2)",
        1.7,
        better=HIGHER,
    ),
    "dask-overhead": _T("Dask LocalCluster (2 workers) / process pool (2 workers)", None),
    "peak-memory": _T("peak resident memory of one process [MB]", 2048.0, "MB"),
    "steps-exponent": _T("cell cost against steps: fitted exponent (1 = linear)", None, "exp"),
}
