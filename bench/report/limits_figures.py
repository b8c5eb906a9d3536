"""The Limits section's cell selections, comparison data and figures.

Which solvers respect the bounds (the registry's ``bounds`` flag), which problems have
binding bounds, which of those stay feasible (the problems the section compares on), the
pairs of a bound-respecting neural solver and warm OSQP / ProxQP on each of them
(:func:`pairs`, :func:`tally`; the section words the answer), and the figures: accuracy
against solve time, each solver's bound violation over time, and the joints against
their limits.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import pandas as pd

import solvers
from bench import figures, figures_limits
from bench.assembly import limit_options
from problems import robots
from problems.errors import ConfigError

#: A solver "respects the bounds" in a cell when its largest violation is at most this
#: [units of x] (the issue's acceptance threshold for conventional solvers).
RESPECTS = 1e-6

#: The registry names of the warm solvers the neural ones are compared with (every
#: label of them in the run: the "high" profile and the default tolerances).
COMPARED = ("osqp", "proxqp")
#: The groups of solvers on bounded problems, in the order the section lists them.
CONVENTIONAL, NEURAL_BOUNDED, IGNORES = "conventional", "neural, bounds", "ignores bounds"
FIXED_BUDGET = "fixed budget"
GROUPS = (CONVENTIONAL, FIXED_BUDGET, NEURAL_BOUNDED, IGNORES)


@cache
def fixed_budget(solver_name: str) -> bool:
    """The registry's ``fixed_budget`` flag (False for a name it does not know)."""
    try:
        return bool(solvers.info(solver_name)[0].fixed_budget)
    except ConfigError:
        return False


@cache
def respects_bounds(solver_name: str, kind: str) -> bool:
    """The registry's ``bounds`` flag of ``solver_name``; for a name the registry does not
    know (a plugin's run): a conventional solver respects them, a neural one does not."""
    try:
        return bool(solvers.info(solver_name)[0].bounds)
    except ConfigError:
        return kind != "neural"


def group(row) -> str:
    """A cell's (or solver's) group: conventional, a conventional iteration with a fixed
    budget per step, neural respecting the bounds, or ignoring them by design (whatever
    its kind)."""
    if not respects_bounds(str(row["solver_name"]), str(row["kind"])):
        return IGNORES
    if row["kind"] == "neural":
        return NEURAL_BOUNDED
    return FIXED_BUDGET if fixed_budget(str(row["solver_name"])) else CONVENTIONAL


def groups(cells: pd.DataFrame) -> dict[str, str]:
    """Each solver label of ``cells`` -> its group."""
    first = cells.drop_duplicates("solver")
    return {row["solver"]: group(row) for _, row in first.iterrows()}


def limits_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The cells whose scheme poses joint limits (a non-empty ``limits`` key column)."""
    return summary[summary["limits"] != ""]


def _reference(cells: pd.DataFrame) -> pd.DataFrame:
    return cells[cells["solver_name"] == "exact"]


def active_problems(summary: pd.DataFrame) -> pd.DataFrame:
    """The bounded cells of the problems where the reference's solution lies on a bound
    at some step (the bounds bind), every solver's."""
    cells = limits_cells(summary)
    reference = _reference(cells)
    reference = reference[reference["active_bounds_max"] > 0]
    return cells[cells["problem"].isin(reference["problem"])]


def compared_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The cells the section compares: problems whose bounds bind and whose reference
    ended ok (every step feasible), every solver's."""
    active = active_problems(summary)
    reference = _reference(active)
    return active[active["problem"].isin(reference.loc[reference["status"] == "ok", "problem"])]


def infeasible_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The bounded cells of the problems whose reference found a step infeasible."""
    cells = limits_cells(summary)
    reference = _reference(cells)
    return cells[
        cells["problem"].isin(reference.loc[reference["status"] == "infeasible", "problem"])
    ]


def idle_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The bounded cells of the problems whose bounds never bind: neither binding nor
    infeasible (a reference stopped at its first step, infeasible, measured no bound)."""
    cells = limits_cells(summary)
    other = set(active_problems(summary)["problem"]) | set(infeasible_cells(summary)["problem"])
    return cells[~cells["problem"].isin(other)]


def noise_label(row) -> str:
    """A cell's noise in words: "no noise", "harmonic x1.5 (rate)"."""
    if row["noise"] == "none":
        return "no noise"
    return f"{row['noise']} x{row['scale']:g} ({row['channel']})"


def noises(cells: pd.DataFrame) -> list[str]:
    """The noise labels of ``cells``, noise free first."""
    return sorted(
        {noise_label(row) for _, row in cells.iterrows()}, key=lambda n: (n != "no noise", n)
    )


def pairs(summary: pd.DataFrame) -> pd.DataFrame:
    """One row per compared problem, bound-respecting neural solver and warm OSQP/ProxQP
    label (whose cell ended ok there): whether the neural cell ended ok, is faster (median
    solve time per step), at least as accurate (median x err) and within the violation
    tolerance max(RESPECTS, the comparator's own largest violation); ``beats``: all four."""
    cells = compared_cells(summary)
    kinds = groups(cells) if len(cells) else {}
    neural = sorted(s for s, g in kinds.items() if g == NEURAL_BOUNDED)
    versus = comparators(cells, kinds)
    rows = []
    for problem, mine in cells.groupby("problem", sort=True):
        by_label = mine.drop_duplicates("solver").set_index("solver")
        for c in versus:
            if c not in by_label.index or by_label.loc[c, "status"] != "ok":
                continue
            them = by_label.loc[c]
            tol = max(RESPECTS, float(them["bound_violation_max"]))
            for n in neural:
                ok = n in by_label.index and by_label.loc[n, "status"] == "ok"
                me = by_label.loc[n] if ok else pd.Series(float("nan"), index=by_label.columns)
                row = {"noise": noise_label(them), "neural": n, "versus": c, "problem": problem,
                       "mode": them["mode"], "ok": ok, "us": me["solve_us_median"],
                       "their_us": them["solve_us_median"], "err": me["x_err_median"],
                       "their_err": them["x_err_median"], "violation": me["bound_violation_max"],
                       "tolerance": tol}  # fmt: skip
                row["faster"] = ok and row["us"] < row["their_us"]
                row["accurate"] = ok and row["err"] <= row["their_err"]
                row["within"] = ok and row["violation"] <= tol
                row["beats"] = row["faster"] and row["accurate"] and row["within"]
                rows.append(row)
    columns = ["noise", "neural", "versus", "problem", "mode", "ok", "us", "their_us", "err",
               "their_err", "violation", "tolerance", "faster", "accurate", "within", "beats"]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)


def comparators(cells: pd.DataFrame, kinds: dict[str, str]) -> list[str]:
    """The labels of warm OSQP / ProxQP in ``cells``: the "high" profile first."""
    found = cells[cells["solver_name"].isin(COMPARED)].drop_duplicates("solver")
    found = found[
        found["solver"].map(kinds) == CONVENTIONAL
    ]  # (a list would pick columns if empty)
    order = found.assign(high=found["profile"] != "high").sort_values(
        ["solver_name", "high", "solver"]
    )
    return list(order["solver"])


def tally(pairs_: pd.DataFrame) -> pd.DataFrame:
    """Per noise, neural solver and comparator: on how many compared problems each
    criterion holds, and the medians compared."""
    grouped = pairs_.groupby(["noise", "neural", "versus"], sort=False)
    counts = grouped[["ok", "faster", "accurate", "within", "beats"]].sum()
    counts["problems"] = grouped.size()
    counts["lockstep"] = grouped.apply(
        lambda g: _count(g[g["mode"] == "lockstep"]), include_groups=False
    )
    counts["closed"] = grouped.apply(
        lambda g: _count(g[g["mode"] == "closed-loop"]), include_groups=False
    )
    medians = grouped[["us", "their_us", "err", "their_err"]].median()
    worst = grouped[["violation", "tolerance"]].max()
    counted = pd.concat([counts, medians, worst], axis=1).reset_index()
    versus = {c: i for i, c in enumerate(dict.fromkeys(pairs_["versus"]))}  # the comparators' order
    keys = counted.assign(quiet=counted["noise"] != "no noise", rank=counted["versus"].map(versus))
    order = keys.sort_values(["quiet", "noise", "neural", "rank"]).index
    return counted.loc[order].reset_index(drop=True)


def _count(rows: pd.DataFrame) -> str:
    return f"{int(rows['beats'].sum())}/{len(rows)}" if len(rows) else "–"


def _shown_problem(summary: pd.DataFrame, scheme: str, recorded: set) -> str | None:
    """The closed-loop problem of ``scheme`` the time-series figures show: the first
    compared one (noise free where the run has one), else the first whose bounds bind;
    among the problems with ``recorded`` cells (the figures draw the first seed of a
    group of replicates only)."""
    for cells in (compared_cells(summary), active_problems(summary)):
        closed = cells[(cells["scheme"] == scheme) & (cells["mode"] == "closed-loop")]
        closed = closed[closed["cell"].isin(recorded)]
        if len(closed):
            quiet = closed[closed["noise"] == "none"]
            return str((quiet if len(quiet) else closed)["problem"].min())
    return None


def _joint_rows(rows: pd.DataFrame, kinds: dict[str, str], recorded: set) -> dict[str, str]:
    """Row title -> cell of the joints figure: the reference, one solver that ignores the
    bounds (the IE-RNN where present), the bound-respecting neural ones, then OSQP; at
    most five, cells with recorded steps only (chosen by label: two labels may share a
    registry name, e.g. osqp and osqp-default)."""
    by_label = rows[rows["cell"].isin(recorded)].drop_duplicates("solver").set_index("solver")
    labels = sorted(by_label.index)
    ignoring = [label for label in labels if kinds.get(label) == IGNORES]
    ignoring.sort(key=lambda label: label != "ie-rnn")
    chosen = [label for label in ("exact",) if label in by_label.index]
    chosen += ignoring[:1] + [label for label in labels if kinds.get(label) == NEURAL_BOUNDED]
    chosen += [label for label in ("osqp",) if label in by_label.index]
    titles = {"exact": "reference", "ie-rnn": "IE-RNN", "osqp": "OSQP"}
    cells = {}
    for label in chosen[:5]:
        title, status = titles.get(label, label), by_label.loc[label, "status"]
        cells[
            title if status == "ok" else f"{title} ({status}, step {by_label.loc[label, 'steps']})"
        ] = str(by_label.loc[label, "cell"])
    return cells


def _problem_words(cells: pd.DataFrame, scheme: str, problem: str) -> str:
    """ "Hybrid Torque: hybrid-torque/relaxed, closed loop, no noise"."""
    row = cells[cells["problem"] == problem].iloc[0]
    return f"{figures.SCHEME_TITLES.get(scheme, scheme)}: {row['scenario']}, {row['mode']}, {noise_label(row)}"


def limits_figures(
    out: Path, summary: pd.DataFrame, steps: pd.DataFrame, palette: dict
) -> list[tuple[str, Path]]:
    """The Limits section's figures: accuracy against solve time on the compared problems
    (those whose bounds bind, else every binding one), per noise; the bound violation
    over time on one closed-loop problem per scheme; per scheme, the joints of that
    problem against the limits posed."""
    active = active_problems(summary)
    if not len(active):
        return []
    compared = compared_cells(summary)
    kinds = groups(active)
    bounded = {label for label, kind in kinds.items() if kind == NEURAL_BOUNDED}
    where = "feasible problems whose bounds bind" if len(compared) else "where the bounds bind"
    made = []
    if len(figures.measured(compared if len(compared) else active)):  # else no point to place
        made.append((
            f"Limits: accuracy against solve time, {where}",
            figures.accuracy_vs_time(compared if len(compared) else active, palette,
                                     out / "limits_accuracy_vs_time.png", bounded=bounded, by_noise=True),
        ))  # fmt: skip
    recorded = set(steps["cell"].unique())
    shown = {
        scheme: _shown_problem(summary, scheme, recorded)
        for scheme in sorted(active["scheme"].unique())
    }
    shown = {scheme: problem for scheme, problem in shown.items() if problem is not None}
    if shown:
        panels = {_problem_words(active, s, p): p for s, p in shown.items()}
        made.append((
            "Limits: bound violation over time, closed loop",
            figures_limits.bound_violations(steps, panels, palette, out / "limits_violation_over_time.png",
                                     tolerance=RESPECTS, groups=kinds),
        ))  # fmt: skip
    for scheme, problem in shown.items():
        rows = active[active["problem"] == problem]
        cells = _joint_rows(rows, kinds, recorded)
        if not cells:
            continue
        first = rows.iloc[0]
        robot = robots.load(first["robot"])
        limits = limit_options(robot, json.loads(first["limits"]))["limits"]
        title = figures.SCHEME_TITLES.get(scheme, scheme)
        path = out / f"limits_joints_{scheme}.png"
        made.append((f"{title}: joints against their limits ({problem})",
                     figures_limits.joints_against_limits(steps, cells, limits, path)))  # fmt: skip
    return made
