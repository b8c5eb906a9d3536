"""The compiled engine's figures, and those read from the committed runs.

* an 8 s closed-loop task with ie-rnn on the compiled engine, metrics and tables
  included (a whole ``run_job``): wall time / 8 s, for each scheme;
* the compiled engine's time per step (the rollout's own, ``rollout_us_per_step``) / the
  bare Pinocchio calls posing the same scheme's step from Python
  (:func:`bench.perf.baselines.bare_pinocchio`): the kernels must beat them;
* the committed runs' own measurements: the ``montecarlo`` run's wall time and peak
  memory, and the default run's (``make run`` is the paper matrix) wall time, read from
  their meta.json (each measured by that run, on this machine; ``ndqp perf`` does not
  run them: they take minutes).
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from bench import matrix as matrices
from bench.job import run_job
from bench.perf import baselines
from bench.perf.targets import CLOSED_LOOP_TASK_S
from bench.perf.timing import Figure, interleaved
from bench.perf.workload import problem

#: The keys of the figures this module makes, in order.
FIGURES = (
    "compiled-real-time-repetitive-motion", "compiled-real-time-hybrid-torque",
    "compiled-step-repetitive-motion", "compiled-step-hybrid-torque",
    "montecarlo-wall", "montecarlo-memory", "default-run-wall",
)  # fmt: skip

RESULTS = Path(__file__).resolve().parents[2] / "results"

_TASKS = {
    "repetitive-motion": {"robot": "jaco2", "path": "starfish", "gains": {"kappa": 6.0}},
    "hybrid-torque": {"robot": "jaco2-exp2", "path": "butterfly"},
}


def compiled_job(scheme: str, duration: float = CLOSED_LOOP_TASK_S):
    """The paper's task of ``scheme`` in closed loop with ie-rnn and harmonic rate noise,
    on the compiled engine."""
    document = {
        "settings": {"duration": duration, "record_every": 10, "engine": "compiled"},
        "scenarios": [{"scheme": scheme, **_TASKS[scheme], "modes": ["closed-loop"],
                       "noises": [{"kind": "harmonic", "scale": 1.5}]}],
        "solvers": [{"name": "ie-rnn"}],
    }  # fmt: skip
    return matrices.parse(document, "<perf>").jobs()[0]


def _bare_us(scheme_name: str) -> float:
    """The bare Pinocchio calls of one step of ``scheme_name`` [us], at a moving state."""
    robot, _ = problem(scheme_name)
    q, dq, ddq = robot.q0.copy(), 0.1 + 0.05 * robot.q0, 0.2 + 0.1 * robot.q0
    bare = baselines.bare_pinocchio(scheme_name, robot, q, dq, ddq)
    return interleaved({"bare": bare})["bare"] * 1e6


def compiled_figures(repeat: int = 3) -> list[Figure]:
    """Medians over ``repeat`` whole jobs per scheme (after one unrecorded job, which
    loads the compiled code)."""
    out_real, out_step = [], []
    for scheme in _TASKS:
        job = compiled_job(scheme)
        run_job(job)
        walls, per_step = [], []
        for _ in range(repeat):
            start = time.perf_counter()
            (output,) = run_job(job)
            walls.append(time.perf_counter() - start)
            assert output.summary["engine"] == "compiled", output.summary["engine_note"]
            per_step.append(output.summary["rollout_us_per_step"])
        median = statistics.median
        out_real.append(Figure(f"compiled-real-time-{scheme}", median(walls), CLOSED_LOOP_TASK_S))
        out_step.append(Figure(f"compiled-step-{scheme}", median(per_step), _bare_us(scheme)))
    return out_real + out_step


def _meta(path: Path) -> dict:
    try:
        return json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return {}


def committed_figures(directory: str | Path | None = None) -> list[Figure]:
    """The runs' own wall times [s] and peak memory [MB]: the paper run in ``directory``
    (``ndqp perf --out``'s; default the committed ``results/latest``) and the montecarlo
    run beside it (``../montecarlo``); NaN where a run or its record is missing. The
    baseline printed is the target."""
    nan = float("nan")
    paper_dir = RESULTS / "latest" if directory is None else Path(directory)
    montecarlo, paper = _meta(paper_dir.parent / "montecarlo"), _meta(paper_dir)
    memory = (montecarlo.get("peak_rss_mb") or {}).get("sampled", nan)
    return [
        Figure("montecarlo-wall", float(montecarlo.get("elapsed_s", nan)), 360.0),
        Figure("montecarlo-memory", float(memory), 2048.0),
        Figure("default-run-wall", float(paper.get("elapsed_s", nan)), 90.0),
    ]
