"""The compiled engine against the reference engine, for ``ndqp validate``.

One closed-loop cell per scheme (the paper's task with ie-rnn and harmonic rate noise,
the whole task) run on both engines: the largest difference in the joint angles over
the recorded steps, in the position error, and each engine's time per step. The
equivalence tests (tests/bench/test_engine.py) cover every solver and noise kind over
1 s; this check is the full task, recorded with every run.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from bench.job import run_job
from bench.perf.engine_figures import compiled_job


def engine_agreement(duration: float = 8.0) -> list[dict[str, Any]]:
    """One row per scheme: the differences between the engines and their times."""
    rows = []
    for scheme in ("repetitive-motion", "hybrid-torque"):
        compiled = compiled_job(scheme, duration)
        reference = replace(compiled, scenario=replace(compiled.scenario, engine="reference"))
        (fast,) = run_job(compiled)
        (slow,) = run_job(reference)
        q_fast, q_slow = np.stack(fast.steps["q"]), np.stack(slow.steps["q"])
        same_length = q_fast.shape == q_slow.shape
        rows.append({
            "scheme": scheme, "solver": "ie-rnn", "duration_s": duration,
            "engine": fast.summary["engine"], "engine_note": fast.summary["engine_note"],
            "steps": int(slow.summary["steps"]), "same_steps": bool(same_length),
            "q_diff_max": float(np.abs(q_fast - q_slow).max()) if same_length else float("nan"),
            "pos_err_diff_max": float(np.abs(fast.steps["pos_err"].to_numpy()
                                             - slow.steps["pos_err"].to_numpy()).max())
            if same_length else float("nan"),
            "pos_err_max_reference": float(slow.summary["pos_err_max"]),
            "pos_err_max_compiled": float(fast.summary["pos_err_max"]),
            "compiled_us_per_step": float(fast.summary["rollout_us_per_step"]),
            "reference_us_per_step": 1e6 * float(slow.summary["wall_s"]) / slow.summary["steps"],
        })  # fmt: skip
    return rows
