"""The report's main sections, each a function of the report's frames (it renders only).

Every section takes the run's "main" cells (role main, see :data:`bench.matrix.ROLES`);
the validation cells have a section of their own (:mod:`bench.report.validation_section`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench import figures, ranking
from bench.markdown import mm, table
from bench.markdown import number as fmt
from bench.report.performance_section import engine_words
from solvers.tolerances import kkt_tolerance

#: The registry name of the reference solver (x_err is measured against its solution).
REFERENCE = "exact"

#: Columns in metres shown in millimetres.
_MM_COLUMNS = {"pos_err_max", "pos_err_final"}
_TABLE_COLUMNS = [
    ("pos_err_max", "pos err max [mm]"),
    ("pos_err_final", "pos err final [mm]"),
    ("x_err_max", "x err max"),
    ("x_err_median", "x err median"),
    ("residual_final", "residual final"),
    ("drift_final", "drift final [rad]"),
    ("solve_us_median", "solve median [us]"),
    ("solve_us_p99", "solve p99 [us]"),
    ("failures", "failures"),
]
#: The compiled engine's time column (shown where a table has a compiled cell).
_ROLLOUT_COLUMN = ("rollout_us_per_step", "compiled rollout [us/step]")


def _scenario_label(row) -> str:
    if row["noise"] == "none":
        return "no noise"
    return f"{row['noise']} x{row['scale']:g} ({row['channel']})"


def metadata_section(meta: dict, summary: pd.DataFrame) -> str:
    conventional = summary[(summary["kind"] != "neural") & (summary["solver_name"] != REFERENCE)]
    profiles = sorted(set(conventional["profile"]) - {""})
    rows = [
        ["package", f"ndqp-bench {meta.get('version')}"],
        ["commit", f"`{meta.get('git_commit') or 'unknown'}`"],
        ["date (run start, UTC)", str(meta.get("started"))],
        ["CPU", f"{meta.get('cpu')} ({meta.get('cpu_count')} logical cores)"],
        ["Python", str(meta.get("python"))],
        ["platform", str(meta.get("platform"))],
        [
            "matrix",
            f"`{meta.get('matrix_name')}` ({Path(str(meta.get('matrix_source'))).name}), "
            f"hash `{meta.get('matrix_hash')}`",
        ],
        ["cells", f"{len(summary)} ({'complete' if meta.get('complete') else 'INCOMPLETE'})"],
        [
            "executor",
            f"{meta.get('executor')}, {meta.get('jobs')} workers, BLAS threads per worker: "
            f"{meta.get('blas_threads_per_worker')}",
        ],
        ["accuracy profile of conventional solvers", ", ".join(profiles) or "–"],
        ["timing", str(meta.get("timing"))],
        ["engine", engine_words(summary)],
    ]
    text = "## Run metadata\n\n" + table(["", ""], rows)
    versions = [
        [name, info.get("kind", ""), info.get("version", "")]
        for name, info in sorted(meta.get("solvers", {}).items())
    ]
    text += "\n\nSolver versions:\n\n" + table(["solver", "kind", "version"], versions)
    dists = [[name, version] for name, version in sorted(meta.get("distributions", {}).items())]
    text += "\n\nLibraries:\n\n" + table(["package", "version"], dists)
    return text


def headline_cells(closed: pd.DataFrame, scheme: str) -> pd.DataFrame:
    """One closed-loop problem of ``scheme`` for the headline, one row per solver: the
    first (by id) with harmonic noise where the run has one, else the first."""
    rows = closed[closed["scheme"] == scheme]
    harmonic = rows[(rows["noise"] == "harmonic") & (rows["channel"] == "rate")]
    rows = harmonic if len(harmonic) else rows
    first = rows["problem"].min()
    return rows[rows["problem"] == first].drop_duplicates("solver_name").set_index("solver_name")


def _named(title: str, row) -> str:
    """A headline solver's name, with its label where that says more (a grid point)."""
    return title if row["solver"] == row.name else f"{title} (`{row['solver']}`)"


def _seed_words(row, closed: pd.DataFrame) -> str:
    """ ", seed 0" where the run has other seeds of the cell's scheme (its replicates are
    in the statistics over seeds), else nothing."""
    seeds = closed.loc[closed["scheme"] == row["scheme"], "seed"].nunique()
    return f", seed {row['seed']}" if seeds > 1 else ""


def headline(summary: pd.DataFrame) -> list[str]:
    """Key findings as sentences, computed from the summary (the README quotes them)."""
    lines = []
    if not len(summary):
        return ["The run has no main cell (every scenario serves a validation role)."]
    closed = summary[summary["mode"] == "closed-loop"]
    for scheme in sorted(closed["scheme"].unique()):
        by_solver = headline_cells(closed, scheme)
        title = figures.SCHEME_TITLES.get(scheme, scheme)
        if {"z-rnn", "ie-rnn"} <= set(by_solver.index):
            z, ie = by_solver.loc["z-rnn"], by_solver.loc["ie-rnn"]
            noise = _scenario_label(z)
            ratio = z["pos_err_max"] / ie["pos_err_max"] if ie["pos_err_max"] > 0 else np.inf
            lines.append(
                f"{title} ({z['robot']}, {z['path']}{_seed_words(z, closed)}), {noise}, closed loop: "
                f"max position error {_named('Z-RNN', z)} {mm(z['pos_err_max'])} mm{_stopped(z)}, "
                f"{_named('IE-RNN', ie)} {mm(ie['pos_err_max'])} mm{_stopped(ie)} "
                f"(ratio {fmt(ratio)}); final {mm(z['pos_err_final'])} mm and {mm(ie['pos_err_final'])} mm."
            )
        if REFERENCE in by_solver.index:
            ref = by_solver.loc[REFERENCE]
            where = f"{title} ({ref['robot']}, {ref['path']}{_seed_words(ref, closed)})"
            if ref["status"] != "ok":  # its errors cover the steps before it stopped only
                lines.append(f"{where}, {_scenario_label(ref)}: the exact per-step solution "
                             f"stopped after {ref['steps']} steps ({ref['status']}).")  # fmt: skip
            elif ref["noise"] == "none" or ref["channel"] == "rate":
                reach = (
                    " without noise"
                    if ref["noise"] == "none"
                    else (f", which {_scenario_label(ref)} does not reach,")
                )
                lines.append(
                    f"{where}: the exact per-step solution{reach} tracks to "
                    f"{mm(ref['pos_err_max'])} mm (the integrator's error)."
                )
            else:  # noise that reaches it: no longer the integrator's error alone
                lines.append(f"{where}: the exact per-step solution under {_scenario_label(ref)} "
                             f"tracks to {mm(ref['pos_err_max'])} mm.")  # fmt: skip
    lines += _channel_lines(closed)
    ranked = ranking.rank(summary)
    fastest = ranked.iloc[0]  # the ranking puts the solvers with no time (NaN) last
    if not np.isfinite(fastest["time_sgm_us"]):
        lines.append("No solver has a timed step that ended ok in this run: no fastest solver.")
        return lines
    others = ", ".join(
        f"{r['solver']} {fmt(r['time_ratio'])}x" for _, r in ranked.iloc[1:].iterrows()
    )
    lines.append(
        f"Fastest solver across scenarios (shifted geometric mean of the median solve time): "
        f"{fastest['solver']} ({fmt(fastest['time_sgm_us'])} us per step)"
        + (f"; {others}." if others else " (the only solver).")
    )
    return lines


def _stopped(row) -> str:
    """ " (diverged after 42 steps)" for a cell that did not end ok (its errors cover
    those steps only), else nothing."""
    return "" if row["status"] == "ok" else f" ({row['status']} after {row['steps']} steps)"


#: What each noise channel perturbs (docs/model.md section 7).
CHANNEL_WORDS = {
    "value": "the values [p; b] of every step, which every solver reads",
    "state": "the measured joint angles the steps are posed at, which every solver's data follow",
}


def _channel_lines(closed: pd.DataFrame) -> list[str]:
    """One headline line per scheme and noise on the value and state channels: what that
    noise does to the neural and to the conventional solvers, medians over solvers."""
    lines = []
    noisy = closed[closed["channel"].isin(list(CHANNEL_WORDS)) & (closed["noise"] != "none")]
    for (scheme, channel, kind, scale), rows in noisy.groupby(
        ["scheme", "channel", "noise", "scale"], sort=True
    ):
        neural, conventional = rows[rows["kind"] == "neural"], rows[rows["kind"] != "neural"]
        if not (len(neural) and len(conventional)):
            continue
        title = figures.SCHEME_TITLES.get(scheme, scheme)
        lines.append(
            f"{title}, {kind} x{scale:g} on the {channel} channel ({CHANNEL_WORDS[channel]}), "
            f"closed loop: max position error, median over solvers, neural {mm(neural['pos_err_max'].median())} mm, "
            f"conventional {mm(conventional['pos_err_max'].median())} mm; median x_err neural "
            f"{fmt(neural['x_err_median'].median())}, conventional {fmt(conventional['x_err_median'].median())}."
        )
    return lines


def results_section(summary: pd.DataFrame, replicates: bool = False) -> str:
    """The per-problem tables; ``replicates``: ``summary`` holds the first seed of each
    group of replicates only (the Statistics over seeds section pools them all)."""
    parts = [
        "## Appendix: results per scheme, mode and noise\n",
        *(
            [
                "The first seed of each group of replicates; every seed is in summary.csv and "
                "pooled in the Statistics over seeds.\n"
            ]
            if replicates
            else []
        ),
        f"`{REFERENCE}` is the reference of every x_err (0 by definition); **bold** marks the best value "
        "among the other solvers. x_err is ||x - x*|| against the exact solution of the noise-free step "
        "(units of x: rad/s for Repetitive Motion, rad/s^2 for Hybrid Torque); residual is ||A Y - Z||; "
        "position errors exist in closed loop only. Solve times are the reference engine's (each "
        "solve timed alone); a compiled rollout's time is per step of the whole loop (posing, noise, "
        "solver, metrics) and has no solve time.",
    ]
    scenarios_per_task = summary.groupby(["scheme", "robot", "path"])["scenario"].nunique()
    order = ["scheme", "robot", "path", "scenario", "mode", "noise", "scale", "channel"]
    problems = summary.drop_duplicates("problem").sort_values(order)["problem"]
    for problem in problems:
        rows = summary[summary["problem"] == problem]
        first = rows.iloc[0]
        scheme, robot, path = first["scheme"], first["robot"], first["path"]
        several = scenarios_per_task[scheme, robot, path] > 1
        named = f" (scenario `{first['scenario']}`)" if several else ""
        parts.append(
            f"\n### {figures.SCHEME_TITLES.get(scheme, scheme)} / {robot} / {path} / "
            f"{first['mode']} / {_scenario_label(first)}{named}\n"
        )
        others = rows[rows["solver_name"] != REFERENCE]
        columns = _TABLE_COLUMNS
        if "engine" in rows and (rows["engine"].astype(str) == "compiled").any():
            columns = [*_TABLE_COLUMNS[:-1], _ROLLOUT_COLUMN, _TABLE_COLUMNS[-1]]
        # Best as displayed: every value that rounds to the minimum, unless all do.
        best = {}
        for col, _ in columns:
            show = mm if col in _MM_COLUMNS else fmt
            shown = others[col].map(show)
            if others[col].notna().any() and shown.nunique() > 1:
                best[col] = show(others[col].min())
        table_rows = []
        for _, row in rows.sort_values("solver").iterrows():
            cells = [row["solver"], row["kind"]]
            for col, _ in columns:
                text = (mm if col in _MM_COLUMNS else fmt)(row[col])
                if row["solver_name"] != REFERENCE and best.get(col) == text:
                    text = f"**{text}**"
                cells.append(text)
            cells.append(row["status"])
            table_rows.append(cells)
        parts.append(table(["solver", "kind", *[h for _, h in columns], "status"], table_rows))
    return "\n".join(parts)


def ranking_section(summary: pd.DataFrame) -> str:
    ranked = ranking.rank(summary)
    rows = [
        [
            r["solver"],
            r["kind"],
            str(r["cells"]),
            f"{100 * r['success_rate']:.0f}%",
            fmt(r["time_sgm_us"]),
            fmt(r["time_ratio"]),
            fmt(r["x_err_sgm"]),
            fmt(r["x_err_ratio"]),
        ]
        for _, r in ranked.iterrows()
    ]
    return (
        "## Ranking across scenarios\n\n"
        f"Shifted geometric mean over the scenarios of each solver's median solve time (shift "
        f"{ranking.TIME_SHIFT_US:g} us) and median x_err (shift {ranking.X_ERR_SHIFT:g}), divided by the best "
        f"solver's; a failed cell counts {ranking.FAILURE_PENALTY:g} times the scenario's worst value.\n"
        f"Ratios near 1 are best; `{REFERENCE}` is the x_err reference and is not ranked on it.\n\n"
        + table(
            [
                "solver",
                "kind",
                "cells",
                "success",
                "time SGM [us]",
                "time ratio",
                "x_err SGM",
                "x_err ratio",
            ],
            rows,
        )
    )


def noise_section(summary: pd.DataFrame) -> str:
    lines = ["## Noise channels\n"]
    noisy = summary[summary["noise"] != "none"]
    for channel in sorted(noisy["channel"].unique()):
        rows = noisy[(noisy["channel"] == channel) & (noisy["solver_name"] != REFERENCE)]
        if not len(rows):
            continue  # only the reference ran on this channel
        by_solver = rows.groupby("solver")["x_err_median"].median().sort_values()
        best = by_solver.index[0]
        neural = (
            rows[rows["kind"] == "neural"].groupby("solver")["x_err_median"].median().sort_values()
        )
        text = (
            f"- **{channel}** channel ({rows['problem'].nunique()} scenarios): most "
            f"accurate solver other than `{REFERENCE}` is `{best}` (median over scenarios of the median x_err "
            f"{fmt(by_solver.iloc[0])})"
        )
        if len(neural):
            text += (
                f"; the most accurate neural solver is `{neural.index[0]}` ({fmt(neural.iloc[0])})"
            )
        lines.append(text + ".")
    lines.append(_rate_channel_check(summary))
    return "\n".join(lines)


def _rate_channel_check(summary: pd.DataFrame) -> str:
    """Compare conventional solvers' cells under rate noise with the noise-free cells."""
    keys = ["scenario", "mode", "solver"]  # the same task and solver, with and without noise
    clean = summary.loc[summary["noise"] == "none", [*keys, "pos_err_max", "x_err_max"]]
    noisy = summary[(summary["channel"] == "rate") & (summary["noise"] != "none")]
    pairs = noisy[noisy["kind"] != "neural"].merge(clean, on=keys, suffixes=("", "_clean"))
    neural_pairs = noisy[noisy["kind"] == "neural"].merge(clean, on=keys, suffixes=("", "_clean"))
    if not len(pairs):
        return "- No noise-free scenario to compare the rate-channel results with."
    diff = max(
        np.nanmax(np.abs(pairs["pos_err_max"] - pairs["pos_err_max_clean"]).fillna(0)),
        np.nanmax(np.abs(pairs["x_err_max"] - pairs["x_err_max_clean"]).fillna(0)),
    )
    text = (
        f"- Rate-channel noise does not reach per-step QP solvers: over {len(pairs)} conventional cells with rate "
        f"noise, the largest change of pos_err_max or x_err_max against the same cell without noise is "
        f"{fmt(float(diff))}. A per-step QP solver reads only Q, p, J and b; the rate channel adds the noise to "
        "dZ = [-dp; db], which only the neural solvers integrate (A dY = -nu1 Phi(E) + dZ - dA Y ...)."
    )
    if len(neural_pairs):
        moved = np.nanmax(
            np.abs(neural_pairs["pos_err_max"] - neural_pairs["pos_err_max_clean"]).fillna(0)
        )
        text += f" The neural solvers' pos_err_max moves by up to {mm(float(moved))} mm under the same noises."
    return text


def limitations_section(summary: pd.DataFrame, meta: dict) -> str:
    lines = ["## Known limitations\n"]
    bounded = set(summary.loc[summary["limits"] != "", "solver_name"])
    for name in sorted(summary["solver_name"].unique()):
        entry = kkt_tolerance(name)
        if entry.reason:
            lines.append(
                f"- `{name}` is held to a KKT agreement of {fmt(entry.tolerance)} (measured "
                f"{fmt(entry.measured)}): {entry.reason}."
            )
        # on bounded steps its own entry, where it has one (a solver ran on both kinds)
        limited = kkt_tolerance(name, bounded=True)
        if name in bounded and limited is not entry and limited.reason:
            lines.append(
                f"- `{name}` on steps with bounds is held to {fmt(limited.tolerance)} (measured "
                f"{fmt(limited.measured)}): {limited.reason}."
            )
    failed = summary[summary["status"] != "ok"]
    for _, row in failed.iterrows():
        lines.append(
            f"- `{row['cell']}`: {row['status']} after {row['steps']} steps ({row['message']})."
        )
    if meta.get("lost_cells"):
        lines.append(
            f"- {len(meta['lost_cells'])} cells were lost (their worker died); `--resume` runs them."
        )
    # Only what applies to this run's cells.
    torque = summary[summary["scheme"] == "hybrid-torque"]
    if torque["robot"].astype(str).str.startswith("jaco2").any():
        lines.append(
            "- The JACO2's inertias are approximations (kinova-ros masses, cylinders centred "
            "mid-link); of this run's schemes they matter for Hybrid Torque only."
        )
    if len(torque):
        lines.append(
            "- The paper gives no Hybrid Torque gains; where a matrix sets none, the scheme's "
            "documented defaults are used (problems/schemes/hybrid_torque.py). Its db needs "
            "d(dJ dq)/dt, a central difference along the motion."
        )
    if (summary["kind"] == "neural").any():
        lines.append(
            "- Neural solvers start from Y(0) = 0 (the authors' choice) unless a solver sets "
            '`y0 = "exact"`: their x_err_max is the start-up transient; x_err_median and the '
            "final values describe the tracking."
        )
    lines.append(
        "- Solve times are wall-clock times on a shared machine, one BLAS thread per worker; "
        "medians and percentiles, not means, are reported. The box plots use the recorded "
        "(thinned) steps."
    )
    return "\n".join(lines)
