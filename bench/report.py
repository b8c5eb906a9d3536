"""``ndqp report DIR``: report.md and figures/*.png from a run's tables alone.

The report is a pure function of meta.json, summary.parquet and steps.parquet: it holds
no clock time of its own, so regenerating it from the same tables gives the same file.
It is written atomically, figures first, so a failure leaves no half report.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from bench import figures, ranking, validation
from bench.store import atomic_write_bytes, load_run, load_steps
from problems.errors import ConfigError
from solvers.tolerances import kkt_tolerance

REPORT = "report.md"
FIGURES = "figures"
README_START = "<!-- ndqp:results:start -->"
README_END = "<!-- ndqp:results:end -->"
REFERENCE = "exact"

_TABLE_COLUMNS = [
    ("pos_err_max", "pos err max [m]"),
    ("pos_err_final", "pos err final [m]"),
    ("x_err_max", "x err max"),
    ("x_err_median", "x err median"),
    ("residual_final", "residual final"),
    ("drift_final", "drift final [rad]"),
    ("solve_us_median", "solve median [us]"),
    ("solve_us_p99", "solve p99 [us]"),
    ("failures", "failures"),
]


def main_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The cells of the matrix's main scenarios (named "scheme/robot/path"); the named
    validation scenarios (sweeps, periods, theory) appear in the Validation section only."""
    prefix = summary["scheme"] + "/" + summary["robot"] + "/" + summary["path"] + "/"
    return summary[[c.startswith(p) for c, p in zip(summary["cell"], prefix, strict=True)]]


def fmt(value) -> str:
    """Three significant digits; a dash for missing values."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if value == 0:
        return "0"
    return f"{value:.3g}"


def _markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _scenario_label(row) -> str:
    if row["noise"] == "none":
        return "no noise"
    return f"{row['noise']} x{row['scale']:g} ({row['channel']})"


# -- sections -------------------------------------------------------------------------


def metadata_section(meta: dict, summary: pd.DataFrame) -> str:
    matrix = meta.get("matrix", {})
    profiles = sorted(
        {
            str(s.get("params", {}).get("profile", "default"))
            for s in matrix.get("solvers", [])
            if not s["name"].endswith("rnn") and s["name"] != REFERENCE
        }
    )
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
    ]
    text = "## Run metadata\n\n" + _markdown_table(["", ""], rows)
    versions = [
        [name, info.get("kind", ""), info.get("version", "")]
        for name, info in sorted(meta.get("solvers", {}).items())
    ]
    text += "\n\nSolver versions:\n\n" + _markdown_table(["solver", "kind", "version"], versions)
    dists = [[name, version] for name, version in sorted(meta.get("distributions", {}).items())]
    text += "\n\nLibraries:\n\n" + _markdown_table(["package", "version"], dists)
    return text


def headline(summary: pd.DataFrame) -> list[str]:
    """Key findings as sentences, computed from the summary (the README quotes them)."""
    lines = []
    closed = summary[summary["mode"] == "closed-loop"]
    for scheme in sorted(closed["scheme"].unique()):
        rows = closed[(closed["scheme"] == scheme) & (closed["noise"] == "harmonic")]
        by_solver = rows.set_index("solver_name")
        if {"z-rnn", "ie-rnn"} <= set(by_solver.index):
            z, ie = by_solver.loc["z-rnn"], by_solver.loc["ie-rnn"]
            noise = _scenario_label(z)
            ratio = z["pos_err_max"] / ie["pos_err_max"] if ie["pos_err_max"] > 0 else np.inf
            lines.append(
                f"{figures.SCHEME_TITLES.get(scheme, scheme)} ({z['robot']}, {z['path']}), {noise}, closed loop: "
                f"max position error Z-RNN {fmt(z['pos_err_max'])} m, IE-RNN {fmt(ie['pos_err_max'])} m "
                f"(ratio {fmt(ratio)}); final {fmt(z['pos_err_final'])} m and {fmt(ie['pos_err_final'])} m."
            )
        if REFERENCE in by_solver.index:
            ref = by_solver.loc[REFERENCE]
            lines.append(
                f"{figures.SCHEME_TITLES.get(scheme, scheme)}: the exact per-step solution, which rate noise "
                f"does not reach, tracks to {fmt(ref['pos_err_max'])} m (the integrator's error)."
            )
    ranked = ranking.rank(summary)
    fastest = ranked.iloc[0]
    lines.append(
        f"Fastest solver across scenarios (shifted geometric mean of the median solve time): "
        f"{fastest['solver']} ({fmt(fastest['time_sgm_us'])} us per step); "
        + ", ".join(f"{r['solver']} {fmt(r['time_ratio'])}x" for _, r in ranked.iloc[1:].iterrows())
        + "."
    )
    return lines


def results_section(summary: pd.DataFrame) -> str:
    parts = [
        "## Results per scheme, mode and noise\n",
        f"`{REFERENCE}` is the reference of every x_err (0 by definition); **bold** marks the best value "
        "among the other solvers. x_err is ||x - x*|| against the exact solution of the noise-free step "
        "(units of x: rad/s for Repetitive Motion, rad/s^2 for Hybrid Torque); residual is ||A Y - Z||; "
        "position errors exist in closed loop only.",
    ]
    for (scheme, robot, path, mode), group in summary.groupby(
        ["scheme", "robot", "path", "mode"], sort=True
    ):
        for _, rows in group.groupby(["noise", "scale", "channel"], sort=True):
            first = rows.iloc[0]
            parts.append(
                f"\n### {figures.SCHEME_TITLES.get(scheme, scheme)} / {robot} / {path} / {mode} / "
                f"{_scenario_label(first)}\n"
            )
            others = rows[rows["solver"] != REFERENCE]
            # Best as displayed: every value that rounds to the minimum, unless all do.
            best = {}
            for col, _ in _TABLE_COLUMNS:
                shown = others[col].map(fmt)
                if others[col].notna().any() and shown.nunique() > 1:
                    best[col] = fmt(others[col].min())
            table_rows = []
            for _, row in rows.sort_values("solver").iterrows():
                cells = [row["solver"], row["kind"]]
                for col, _ in _TABLE_COLUMNS:
                    text = fmt(row[col])
                    if row["solver"] != REFERENCE and best.get(col) == text:
                        text = f"**{text}**"
                    cells.append(text)
                cells.append(row["status"])
                table_rows.append(cells)
            parts.append(
                _markdown_table(
                    ["solver", "kind", *[h for _, h in _TABLE_COLUMNS], "status"], table_rows
                )
            )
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
        + _markdown_table(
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
        rows = noisy[(noisy["channel"] == channel) & (noisy["solver"] != REFERENCE)]
        by_solver = rows.groupby("solver")["x_err_median"].median().sort_values()
        best = by_solver.index[0]
        neural = (
            rows[rows["kind"] == "neural"].groupby("solver")["x_err_median"].median().sort_values()
        )
        text = (
            f"- **{channel}** channel ({rows['cell'].str.rsplit('/', n=1).str[0].nunique()} scenarios): most "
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
    keys = ["scheme", "robot", "path", "mode", "solver"]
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
        text += f" The neural solvers' pos_err_max moves by up to {fmt(float(moved))} m under the same noises."
    return text


def limitations_section(summary: pd.DataFrame, meta: dict) -> str:
    lines = ["## Known limitations\n"]
    for name in sorted(summary["solver_name"].unique()):
        entry = kkt_tolerance(name)
        if entry.reason:
            lines.append(
                f"- `{name}` is held to a KKT agreement of {fmt(entry.tolerance)} (measured "
                f"{fmt(entry.measured)}): {entry.reason}."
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
    lines += [
        "- The JACO2's inertias are approximations (kinova-ros masses, cylinders centred mid-link); they "
        "matter only for the Hybrid Torque scheme.",
        "- The paper gives no Hybrid Torque gains; the scheme's documented defaults are used "
        "(problems/schemes/hybrid_torque.py). Its db needs d(dJ dq)/dt, a central difference along the motion.",
        "- Neural solvers start from Y(0) = 0 (the authors' choice): their x_err_max is the start-up "
        "transient; x_err_median and the final values describe the tracking.",
        "- Solve times are wall-clock times on a shared machine, one BLAS thread per worker; medians and "
        "percentiles, not means, are reported. The box plots use the recorded (thinned) steps.",
    ]
    return "\n".join(lines)


def _pct(value: float) -> str:
    return f"{100 * value:.2g}%"


def _paper_reading(paper: list[dict]) -> str:
    """What the comparison with the paper says, from the numbers."""
    by = {(r["scheme"], r["solver"]): r for r in paper}
    lines = []
    rm_z, rm_ie = by.get(("repetitive-motion", "z-rnn")), by.get(("repetitive-motion", "ie-rnn"))
    if rm_z and rm_ie:
        lines.append(
            f"Repetitive Motion: the Z-RNN's maximum error {fmt(rm_z['pos_err_max'])} m against the paper's about "
            f"0.015 m; the IE-RNN's maximum is {fmt(rm_z['pos_err_max'] / rm_ie['pos_err_max'])} times smaller "
            f"(paper: about ten) and its final error {fmt(rm_ie['final_ratio_z_over_this'])} times smaller."
        )
    ht_z, ht_ie = by.get(("hybrid-torque", "z-rnn")), by.get(("hybrid-torque", "ie-rnn"))
    if ht_z and ht_ie:
        lines.append(
            f"Hybrid Torque: with the default gains the errors are far below the paper's (Z-RNN "
            f"{fmt(ht_z['pos_err_max'])} m against about 0.024 m; IE-RNN {fmt(ht_ie['pos_err_max'])} m): the "
            "position feedback beta (R - F) in b, which the paper's printed constraint lacks, corrects what the "
            "noise integrates; the sweep below shows the paper's magnitude returning as the feedback is removed. "
            f"The joints end {fmt(ht_z['drift_final'])} rad (Z-RNN) and {fmt(ht_ie['drift_final'])} rad (IE-RNN) "
            "from theta0; the butterfly itself ends size/32 away from its start, so an exact return is impossible."
        )
    return "\n\n".join(lines)


def validation_section(
    summary: pd.DataFrame, meta: dict, data: dict | None, steps: pd.DataFrame | None = None
) -> str:
    """The run against the paper, the theory and the authors' simulation."""
    parts = ["## Validation\n"]
    paper = validation.paper_rows(summary)
    if paper:
        parts.append("### Against the paper\n")
        parts.append(
            "Closed loop, harmonic noise x1.5 on the rate channel, 8 s at 1 ms, the authors' settings "
            "(nu1 = 500, nu2 = 2500, power-sigmoid xi = p = 1, Y(0) = 0; kappa = 6, W = 0 for Repetitive Motion). "
            "Hybrid Torque gains (the paper gives none): the scheme's defaults mu = 0.5, alpha = 20, beta = 100, "
            "xi1 = 4, xi2 = 6.\n"
        )
        rows = [
            [
                figures.SCHEME_TITLES[r["scheme"]],
                r["solver"],
                fmt(r["pos_err_max"]),
                fmt(r["pos_err_final"]),
                fmt(r["final_ratio_z_over_this"]),
                fmt(r["drift_final"]),
                r["paper"],
            ]
            for r in paper
        ]
        parts.append(
            _markdown_table(
                [
                    "scheme",
                    "solver",
                    "max pos err [m]",
                    "final pos err [m]",
                    "Z-RNN final / this final",
                    "final drift [rad]",
                    "the paper",
                ],
                rows,
            )
        )
        parts.append("\n" + _paper_reading(paper))
    sweep = validation.sweep_rows(summary, meta)
    if sweep:
        parts.append("\n### Hybrid Torque: how the result moves with the gains\n")
        parts.append(
            "The task-error gains alpha (velocity) and beta (position) of b; with both 0 the acceleration-level "
            "scheme has no feedback at all and integrates every error.\n"
        )
        rows = [
            [
                fmt(r["alpha"]),
                fmt(r["beta"]),
                r["solver"],
                fmt(r["pos_err_max"]),
                fmt(r["pos_err_final"]),
                fmt(r["drift_final"]),
                r["status"],
            ]
            for r in sweep
        ]
        parts.append(
            _markdown_table(
                [
                    "alpha [1/s]",
                    "beta [1/s^2]",
                    "solver",
                    "max pos err [m]",
                    "final pos err [m]",
                    "final drift [rad]",
                    "status",
                ],
                rows,
            )
        )
        z_rows = [r for r in sweep if r["solver"] == "z-rnn"]
        if z_rows:
            parts.append(
                "\nZ-RNN max position error by gains: "
                + "; ".join(
                    f"alpha {fmt(r['alpha'])}, beta {fmt(r['beta'])}: {fmt(r['pos_err_max'])} m"
                    for r in z_rows
                )
                + ". The paper's 0.024 m lies in the range of the weak-feedback rows."
            )
    theory = (data or {}).get("synthetic_theory", []) + validation.robot_theory(
        summary, meta, steps
    )
    if theory:
        parts.append("\n### Against the theory\n")
        parts.append(
            "Steady-state residual ||E|| = ||A Y - Z|| under rate noise, predicted by the linearised error dynamics "
            "(Z-RNN constant c: ||c|| / (nu1 phi'(0)); Z-RNN c t: ||c|| (t / k - 1 / k^2), k = nu1 phi'(0); "
            "IE-RNN constant: 0; IE-RNN c t: ||c|| / nu2), measured at the last step. The Z-RNN's residual under "
            "c t grows like t: its check (rows 'growth') is ||E(T)|| / ||E(T/2)||, predicted "
            "(T/k - 1/k^2) / (T/(2k) - 1/k^2), about 2. Error: relative to the "
            f"prediction (to the Z-RNN's prediction where it is 0); the checks allow {_pct(validation.TOLERANCE)}.\n"
        )
        rows = [
            [
                r["problem"],
                r["solver"],
                r["activation"],
                r["noise"],
                fmt(r["t"]),
                r.get("check", "value"),
                fmt(r["predicted"]),
                fmt(r["measured"]),
                _pct(r["error"]),
                "yes" if r["ok"] else "**no**",
            ]
            for r in theory
        ]
        parts.append(
            _markdown_table(
                [
                    "problem",
                    "solver",
                    "activation",
                    "noise",
                    "t [s]",
                    "check",
                    "predicted",
                    "measured",
                    "error",
                    "within",
                ],
                rows,
            )
        )
    periods = validation.discretisation_rows(summary, meta)
    if len({r["period_ms"] for r in periods}) > 1:
        parts.append("\n### Discretisation\n")
        parts.append(
            "Repetitive Motion, harmonic noise, closed loop, at each control period h. Order: log2 of the ratio of "
            "successive differences of the max position error (1 for a first-order method). Explicit Euler is "
            'stable only while h nu1 phi\'(0) < 2; past it the solver reports "diverged".\n'
        )
        rows = [
            [
                fmt(r["period_ms"]),
                r["solver"],
                r["status"],
                str(r["steps"]),
                f"{r['pos_err_max']:.6g}",
                fmt(r.get("order")),
                r["message"][:90] or "–",
            ]
            for r in periods
        ]
        parts.append(
            _markdown_table(
                ["h [ms]", "solver", "status", "steps", "max pos err [m]", "order", "message"], rows
            )
        )
    authors = (data or {}).get("authors_code", [])
    parts.append("\n### Against the authors' simulation\n")
    if authors:
        parts.append(
            "The authors-code preset (bench/authors.py: nu2 E t in place of the integral, W = 0, experiment 1 "
            "without kappa dq in dZ, experiment 2 velocity level on the butterfly with kappa = 5; robot and network "
            "integrated together by scipy's BDF with RelTol 1e-6, AbsTol 1e-8, MaxStep 0.05 s) against the "
            "authors' stored run (INITdata), sample by sample, with and without the paper's harmonic noise.\n"
        )
        rows = [
            [
                str(r["experiment"]),
                r["noise"],
                str(r["samples"]),
                fmt(r["max_joint_angle_diff_rad"]),
                fmt(r["max_joint_velocity_diff_rad_s"]),
                fmt(r["max_pos_err_diff_m"]),
                fmt(r["our_max_pos_err_m"]),
                fmt(r["their_max_pos_err_m"]),
            ]
            for r in authors
        ]
        parts.append(
            _markdown_table(
                [
                    "experiment",
                    "noise",
                    "samples",
                    "max joint angle diff [rad]",
                    "max joint velocity diff [rad/s]",
                    "max pos err diff [m]",
                    "our max pos err [m]",
                    "their max pos err [m]",
                ],
                rows,
            )
        )
        best = min(authors, key=lambda r: r["max_joint_angle_diff_rad"])
        parts.append(
            f"\nThe stored run is reproduced with the {best['noise']} noise (joint angles within "
            f"{fmt(best['max_joint_angle_diff_rad'])} rad); without noise the trajectories differ by up to "
            f"{fmt(max(r['max_joint_angle_diff_rad'] for r in authors if r['noise'] == 'none'))} rad: the authors' "
            "stored simulation ran with the harmonic noise."
        )
    else:
        parts.append("Not computed for this run: `ndqp validate DIR` computes it.")
    return "\n".join(parts)


def performance_section(directory: Path, meta: dict) -> str:
    """The suite's own costs (from DIR/perf/, written by ``ndqp perf``)."""
    perf = directory / "perf"
    lines = ["## Performance\n"]
    elapsed = meta.get("elapsed_s")
    if elapsed is None and meta.get("started") and meta.get("finished"):  # older runs
        import datetime as dt

        elapsed = (
            dt.datetime.fromisoformat(meta["finished"]) - dt.datetime.fromisoformat(meta["started"])
        ).total_seconds()
    if elapsed is not None:
        sessions = " (its sessions summed: it was resumed)" if meta.get("resumed") else ""
        lines.append(
            f"This run took {elapsed / 60:.1f} min of wall time{sessions} with {meta.get('jobs')} "
            f"{meta.get('executor')} workers (target for the default run: under 3 min).\n"
        )
    if not (perf / "perf.md").is_file():
        lines.append("Not measured for this run: `ndqp perf --out DIR` measures it.")
        return "\n".join(lines)
    lines.append(
        "Measured by `ndqp perf` (bench/perf.py): each figure is a ratio to a baseline timed in the same process, "
        "interleaved, median over rounds.\n"
    )
    lines.append((perf / "perf.md").read_text(encoding="utf-8"))
    steps_csv = perf / "scaling_steps.csv"
    if steps_csv.is_file():
        frame = pd.read_csv(steps_csv)
        rows = [[fmt(r["duration_s"]), str(int(r["steps"])), fmt(r["wall_s"]), fmt(1e6 * r["wall_s"] / r["steps"])]
                for _, r in frame.iterrows()]  # fmt: skip
        lines.append(
            "\nCell cost against the task length (Repetitive Motion, closed loop, ie-rnn):\n"
        )
        lines.append(_markdown_table(["duration [s]", "steps", "wall [s]", "us per step"], rows))
    cores_csv = perf / "scaling_cores.csv"
    if cores_csv.is_file():
        frame = pd.read_csv(cores_csv)
        rows = [
            [r["executor"], str(int(r["jobs"])), str(int(r["cells"])), fmt(r["wall_s"])]
            for _, r in frame.iterrows()
        ]
        task = float(frame["task_s"].iloc[0]) if "task_s" in frame else 0.5  # older runs: 0.5
        lines.append(
            f"\nThe paper matrix shortened to {task:g} s per task, by executor (the process "
            "pool's best of two interleaved runs, Dask once):\n"
        )
        lines.append(_markdown_table(["executor", "workers", "cells", "wall [s]"], rows))
    if (perf / "scaling_dof.png").is_file():
        lines.append("\n![Per-step cost against the number of joints](perf/scaling_dof.png)\n")
    return "\n".join(lines)


# -- assembly --------------------------------------------------------------------------


def _figures(
    directory: Path, meta: dict, summary: pd.DataFrame, steps: pd.DataFrame
) -> list[tuple[str, Path]]:
    out = directory / FIGURES
    palette = figures.colours(sorted(summary["solver"].unique()))
    made = []
    for scheme in sorted(summary["scheme"].unique()):
        closed = summary[(summary["scheme"] == scheme) & (summary["mode"] == "closed-loop")]
        harmonic = closed[closed["noise"] == "harmonic"]
        chosen = harmonic if len(harmonic) else closed
        cells = {}
        for name, title in (("z-rnn", "Z-RNN"), ("ie-rnn", "IE-RNN")):
            match = chosen[chosen["solver_name"] == name]
            if len(match):
                cells[title] = match["cell"].iloc[0]
        if cells:
            made.append(
                (
                    f"{figures.SCHEME_TITLES.get(scheme, scheme)}: the paper's panels",
                    figures.paper_panels(
                        steps, meta, scheme, cells, out / f"paper_panels_{scheme}.png"
                    ),
                )
            )
        if len(closed):
            made.append(
                (
                    f"{figures.SCHEME_TITLES.get(scheme, scheme)}: error norm of every solver",
                    figures.error_norms(steps, scheme, palette, out / f"error_norm_{scheme}.png"),
                )
            )
        made.append(
            (
                f"{figures.SCHEME_TITLES.get(scheme, scheme)}: solve time per step",
                figures.solve_times(steps, scheme, palette, out / f"solve_times_{scheme}.png"),
            )
        )
    made.append(
        (
            "Accuracy against solve time",
            figures.accuracy_vs_time(summary, palette, out / "accuracy_vs_time.png"),
        )
    )
    return made


def render(
    directory: Path,
    meta: dict,
    summary: pd.DataFrame,
    figure_list: list[tuple[str, Path]],
    extra_sections: list[str] = (),
) -> str:
    name = meta.get("matrix_name")
    lines = [
        f"# ndqp-bench report: `{name}`\n",
        f"{meta.get('matrix', {}).get('description', '')}\n",
        "Regenerate: `ndqp run "
        + str(name)
        + f" --out {directory}` runs the matrix and writes this report; "
        f"`ndqp report {directory}` rewrites it from the tables (steps.parquet, summary.parquet, meta.json).\n",
        "## Headline\n",
        *[f"- {line}" for line in headline(summary)],
        "",
        metadata_section(meta, summary),
        "",
        "## Figures\n",
        *[f"### {title}\n\n![{title}]({FIGURES}/{path.name})\n" for title, path in figure_list],
        results_section(summary),
        "",
        ranking_section(summary),
        "",
        noise_section(summary),
        "",
        *extra_sections,
        limitations_section(summary, meta),
        "",
    ]
    return "\n".join(lines)


def write_report(directory: str | Path) -> Path:
    """Write DIR/report.md and DIR/figures/ from the run's tables.

    Raises
    ------
    ConfigError
        If a table is missing, truncated or foreign (naming the file); no report is
        written then.
    """
    directory = Path(directory)
    meta, summary = load_run(directory)
    steps = load_steps(directory, meta)
    if not len(summary):
        raise ConfigError(f"{directory}: the run has no finished cell to report")
    main = main_cells(summary)
    figure_list = _figures(directory, meta, main, steps[steps["cell"].isin(main["cell"])])
    extra = [validation_section(summary, meta, validation.load(directory), steps), "",
             performance_section(directory, meta), ""]  # fmt: skip
    text = render(directory, meta, main, figure_list, extra)
    path = directory / REPORT
    atomic_write_bytes(path, text.encode())
    return path


def readme_block(directory: str | Path) -> str:
    """The README's results block, from a run's summary and meta.json alone."""
    directory = Path(directory)
    meta, summary = load_run(directory)
    lines = [
        README_START,
        f"Headline numbers of the reference run ([{directory}/report.md]({directory}/report.md), matrix "
        f"`{meta.get('matrix_name')}`, commit `{str(meta.get('git_commit'))[:12]}`, {meta.get('cpu')}):",
        "",
        *[f"- {line}" for line in headline(main_cells(summary))],
        "",
        f"![Repetitive Motion, the paper's panels]({directory}/{FIGURES}/paper_panels_repetitive-motion.png)",
        README_END,
    ]
    return "\n".join(lines)


def update_readme(readme: str | Path, directory: str | Path) -> bool:
    """Replace the block between the README markers; True if the file changed."""
    readme = Path(readme)
    text = readme.read_text(encoding="utf-8")
    pattern = re.compile(re.escape(README_START) + ".*?" + re.escape(README_END), re.S)
    if not pattern.search(text):
        raise ConfigError(f"{readme}: has no {README_START} ... {README_END} block to update")
    new = pattern.sub(lambda _: readme_block(directory), text)
    if new != text:
        atomic_write_bytes(readme, new.encode())
    return new != text
