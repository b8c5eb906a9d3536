"""Validation: the run against the paper, the theory and the authors' own simulation.

``ndqp validate DIR`` computes what the run's tables cannot hold (the synthetic-problem
theory checks, on the equality-only problem and on the bounded one, and the authors-code
comparison) into DIR/validation.json; the report's
Validation section combines it with the run's validation cells: those whose ``role``
(a matrix key, see :data:`bench.matrix.ROLES`) is "gain-sweep", "theory" or
"discretisation", next to the "main" cells of the paper's two experiments.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

import solvers
from bench import paper
from bench.store import atomic_write_bytes
from bench.theory import TOLERANCE, check_prediction, growth_ratio, predicted_residual
from bench.validation_bounded import BOUNDED_EPS, bounded_theory
from problems import noise as noise_registry
from problems import robots, synthetic
from solvers.activations import Activation

__all__ = [
    "BOUNDED_EPS", "TOLERANCE", "VALIDATION", "bounded_theory", "compute", "growth_ratio",
    "load", "predicted_residual", "robot_theory", "synthetic_theory",
]  # fmt: skip

VALIDATION = "validation.json"


def synthetic_theory(h: float = 1e-3, duration: float = 10.0) -> list[dict[str, Any]]:
    """The four steady states on the zhang-li problem, linear and power-sigmoid
    activations, nu1 = 20 and nu2 = 100 (critically damped), started at the exact
    solution; large noises so that the steady states dominate the discretisation error.
    For the Z-RNN under linear noise the check is the growth ||E(T)|| / ||E(T/2)||."""
    nu1, nu2 = 20.0, 100.0
    problem = synthetic.load("zhang-li")
    steps = [problem.pose(k * h) for k in range(round(duration / h) + 1)]
    half = len(steps) // 2
    rows = []
    for activation in ("linear", "power-sigmoid"):
        slope0 = Activation(activation).slope0
        for noise_kind, scale in (("constant", 2.0), ("linear", 10.0)):
            signal = noise_registry.load(noise_kind, scale=scale, channel="rate")
            norm_c = float(np.linalg.norm(signal.sample(1.0, 3)))
            z_prediction = predicted_residual(
                "z-rnn", noise_kind, norm_c, nu1, nu2, slope0, duration
            )
            for design in ("z-rnn", "ie-rnn"):
                gains = {"nu1": nu1} | ({"nu2": nu2} if design == "ie-rnn" else {})
                solver = solvers.load(design, activation=activation, **gains)
                solver.reset(steps[0], y0="exact")
                trace = []
                for step in steps:
                    result = solver.solve(signal.apply(step), h)
                    trace.append(step.kkt_residual(result.x, result.lam))
                predicted = predicted_residual(
                    design, noise_kind, norm_c, nu1, nu2, slope0, duration
                )
                measured, reference, check = trace[-1], z_prediction, "value"
                if design == "z-rnn" and noise_kind == "linear":
                    predicted = reference = growth_ratio(nu1, slope0, duration)
                    measured, check = trace[-1] / trace[half], "growth"
                error, ok = check_prediction(predicted, measured, reference)
                rows.append(
                    {
                        "problem": "zhang-li",
                        "solver": design,
                        "activation": activation,
                        "noise": f"{noise_kind} x{scale:g}",
                        "t": duration,
                        "check": check,
                        "predicted": predicted,
                        "measured": float(measured),
                        "error": error,
                        "ok": ok,
                    }
                )
    return rows


def robot_theory(summary: pd.DataFrame, steps: pd.DataFrame | None = None) -> list[dict[str, Any]]:
    """The same checks on the robot, from the run's lockstep cells of role "theory":
    ||A Y - Z|| at the last step, t = T; for the Z-RNN under linear noise the growth
    ||E(T)|| / ||E(T/2)|| from the recorded steps (skipped without them). Gains, the
    activation and the noise come from the cells' key columns."""
    rows = []
    theory = summary[(summary["role"] == "theory") & (summary["mode"] == "lockstep")]
    theory = theory.sort_values("cell")
    for _, row in theory.iterrows():
        params, design = json.loads(row["solver_params"]), row["solver_name"]
        if design not in ("z-rnn", "ie-rnn") or row["noise"] not in ("constant", "linear"):
            continue  # the theory predicts these two designs under these two noises
        activation = Activation(params["activation"], params["xi"], params["p"])
        duration = float(row["duration"])
        size = robots.load(row["robot"]).n + 3  # n + m, m = 3: both schemes track a point
        vector = json.loads(row["noise_vector"]) if row["noise_vector"] else None
        signal = noise_registry.load(
            row["noise"], scale=row["scale"], channel=row["channel"], vector=vector
        )
        norm_c = float(np.linalg.norm(signal.sample(1.0, size)))
        if norm_c == 0:  # a noise of scale 0: no steady state under noise to check
            continue
        nu1, nu2 = float(params["nu1"]), float(params.get("nu2", np.nan))
        predicted = predicted_residual(
            design, row["noise"], norm_c, nu1, nu2, activation.slope0, duration
        )
        reference = predicted_residual(
            "z-rnn", row["noise"], norm_c, nu1, nu2, activation.slope0, duration
        )
        measured, check = float(row["residual_final"]), "value"
        if design == "z-rnn" and row["noise"] == "linear":
            if steps is None:
                continue
            trace = steps[steps["cell"] == row["cell"]]
            at_half = trace["residual"].iloc[
                int(np.argmin(np.abs(trace["t"].to_numpy() - duration / 2)))
            ]
            predicted = reference = growth_ratio(nu1, activation.slope0, duration)
            # no growth to measure from a zero (or unmeasured) residual at T/2
            growth = measured / float(at_half) if float(at_half) > 0 else float("nan")
            measured, check = growth, "growth"
        error, ok = check_prediction(predicted, measured, reference)
        rows.append(
            {
                "problem": f"{row['scheme']} / {row['robot']} (lockstep)",
                "cell": row["cell"],
                "solver": row["solver"],
                "activation": activation.name,
                "noise": f"{row['noise']} x{row['scale']:g}",
                "t": duration,
                "check": check,
                "predicted": predicted,
                "measured": measured,
                "error": error,
                "ok": ok,
            }
        )
    return rows


# -- paper, sweep, discretisation (from the run) -------------------------------------------


def experiment_cells(summary: pd.DataFrame, scheme: str, roles=("main",)) -> pd.DataFrame:
    """The closed-loop cells of the paper's experiment with ``scheme`` (its robot and path,
    the paper's noise) among the given roles."""
    robot, path, _ = paper.EXPERIMENTS[scheme]
    return summary[
        summary["role"].isin(roles)
        & (summary["scheme"] == scheme)
        & (summary["robot"] == robot)
        & (summary["path"] == path)
        & (summary["mode"] == "closed-loop")
        & (summary["noise"] == paper.NOISE["kind"])
        & (summary["scale"] == paper.NOISE["scale"])
        & (summary["channel"] == paper.NOISE["channel"])
    ].sort_values("cell")


def paper_rows(summary: pd.DataFrame) -> list[dict[str, Any]]:
    """Z-RNN and IE-RNN in the paper's two experiments (closed loop, harmonic 1.5, rate),
    one main cell per solver (the first by cell id where a matrix has several)."""
    rows = []
    for scheme in paper.EXPERIMENTS:
        cells = experiment_cells(summary, scheme).drop_duplicates("solver_name")
        cells = cells.set_index("solver_name")
        if not {"z-rnn", "ie-rnn"} <= set(cells.index):
            continue
        z_final = cells.loc["z-rnn", "pos_err_final"]
        for name in ("z-rnn", "ie-rnn"):
            row = cells.loc[name]
            rows.append(
                {
                    "scheme": scheme,
                    "path": row["path"],
                    "solver": name,
                    "pos_err_max": row["pos_err_max"],
                    "pos_err_final": row["pos_err_final"],
                    "drift_final": row["drift_final"],
                    "final_ratio_z_over_this": z_final / row["pos_err_final"],
                    "paper": paper.REPORTED[(scheme, name)],
                    "duration": row["duration"],
                    "period": row["period"],
                    "solver_params": json.loads(row["solver_params"]),
                    "scheme_params": json.loads(row["scheme_params"]),
                }
            )
    return rows


_COMPARED = ("z-rnn", "ie-rnn", "exact")


def sweep_rows(summary: pd.DataFrame) -> list[dict[str, Any]]:
    """The Hybrid Torque gain sweep (role "gain-sweep") next to the main cells, each with
    its resolved gains alpha and beta from the key columns."""
    cells = experiment_cells(summary, "hybrid-torque", ("main", "gain-sweep"))
    if not (cells["role"] == "gain-sweep").any():
        return []
    cells = cells[cells["solver_name"].isin(_COMPARED)]
    rows = [
        {
            "alpha": row["alpha"],
            "beta": row["beta"],
            "solver": row["solver"],
            "solver_name": row["solver_name"],
            "cell": row["cell"],
            "pos_err_max": row["pos_err_max"],
            "pos_err_final": row["pos_err_final"],
            "drift_final": row["drift_final"],
            "status": row["status"],
        }
        for _, row in cells.iterrows()
    ]
    return sorted(rows, key=lambda r: (r["alpha"], r["beta"], r["solver"]))


def discretisation_rows(summary: pd.DataFrame) -> list[dict[str, Any]]:
    """Repetitive Motion, harmonic noise, closed loop, at every control period of the run
    (the main cells and those of role "discretisation"), with the observed order from
    successive differences of pos_err_max."""
    frame = experiment_cells(summary, "repetitive-motion", ("main", "discretisation"))
    frame = frame[frame["solver_name"].isin(_COMPARED)]
    rows = [
        {
            "period_ms": 1e3 * row["period"],
            "cell": row["cell"],
            "solver": row["solver"],
            "status": row["status"],
            "steps": int(row["steps"]),
            "pos_err_max": row["pos_err_max"],
            "message": row["message"],
        }
        for _, row in frame.iterrows()
    ]
    rows.sort(key=lambda r: (r["solver"], -r["period_ms"]))
    for solver in {r["solver"] for r in rows}:
        mine = [r for r in rows if r["solver"] == solver and r["status"] == "ok"]
        for a, b, c in zip(mine, mine[1:], mine[2:], strict=False):
            d1, d2 = (
                abs(a["pos_err_max"] - b["pos_err_max"]),
                abs(b["pos_err_max"] - c["pos_err_max"]),
            )
            b["order"] = float(np.log2(d1 / d2)) if d1 > 0 and d2 > 0 else float("nan")
    return rows


# -- the file ------------------------------------------------------------------------------


def compute(directory: str | Path) -> Path:
    """Run the checks that need computing and write DIR/validation.json."""
    from bench import authors
    from bench.validation_engines import engine_agreement

    directory = Path(directory)
    results = {
        "synthetic_theory": synthetic_theory(),
        "bounded_theory": bounded_theory(),
        "authors_code": [authors.compare(e, kind) for e in (1, 2) for kind in ("harmonic", "none")],
        "engines": engine_agreement(),
        "tolerance": TOLERANCE,
    }
    path = directory / VALIDATION
    atomic_write_bytes(path, (json.dumps(results, indent=2, sort_keys=True) + "\n").encode())
    return path


def load(directory: str | Path) -> dict[str, Any] | None:
    path = Path(directory) / VALIDATION
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))
