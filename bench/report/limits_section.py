"""The report's Limits section: the cells whose scheme poses joint limits as bounds.

Per solver: accuracy against the verified reference, how far and how often it leaves the
bounds, whether it finds the reference's active set, the robot's own limit violations in
closed loop, and the solve time on steps with bounds. The registry's ``bounds`` flag
splits the solvers: a solver that ignores bounds by design (the equality-only neural
networks) is shown with its violations, never ranked as if it respected the limits; the
bound-respecting neural ones are compared with warm OSQP and ProxQP (:func:`answer`).
"""

from __future__ import annotations

import json

import pandas as pd

from bench.markdown import number as fmt
from bench.markdown import table
from bench.matrix import LIMIT_ARRAYS, LIMIT_SCALES
from bench.report.limits_figures import (
    CONVENTIONAL,
    FIXED_BUDGET,
    GROUPS,
    IGNORES,
    NEURAL_BOUNDED,
    RESPECTS,
    active_problems,
    comparators,
    compared_cells,
    groups,
    idle_cells,
    infeasible_cells,
    limits_cells,
    limits_figures,
    noise_label,
    noises,
    pairs,
    tally,
)

__all__ = ["RESPECTS", "active_problems", "answer", "limits_cells", "limits_figures",
           "limits_section", "noise_label", "pairs"]  # fmt: skip
CRITERIA = {"ok": "ended ok", "faster": "faster", "accurate": "at least as accurate",
            "within": "violation within tolerance"}  # fmt: skip

WORDS = {CONVENTIONAL: "conventional", FIXED_BUDGET: "fixed iteration budget",
         NEURAL_BOUNDED: "neural, respects bounds", IGNORES: "ignores bounds by design"}  # fmt: skip


def limits_section(summary: pd.DataFrame) -> str:
    """The section, or "" when the run has no bounded cell."""
    cells = limits_cells(summary)
    if not len(cells):
        return ""
    kinds = groups(cells)
    named = {g: ", ".join(f"`{s}`" for s in sorted(kinds) if kinds[s] == g) for g in GROUPS}
    text = [
        "## Limits\n",
        f"{cells['problem'].nunique()} problems pose the robot's joint limits as bounds "
        "lb <= x <= ub (docs/model.md section 11). x err is against the reference solve, "
        "verified by its KKT conditions; a bound violation is in units of x; the angle "
        "and speed limit violations are the robot's own, in closed loop. The solver "
        "registry's `bounds` flag splits the solvers: conventional "
        f"({named[CONVENTIONAL] or 'none in this run'}); conventional iterations with a fixed "
        f"budget per step ({named[FIXED_BUDGET] or 'none in this run'}: their accuracy is what "
        "the budget reaches, and they cannot prove a step infeasible); neural solvers that respect the "
        f"bounds ({named[NEURAL_BOUNDED] or 'none in this run'}), compared with the "
        "conventional ones below; and solvers that ignore the bounds by design "
        f"({named[IGNORES] or 'none in this run'}): their violations are shown, and they "
        "are not compared as if they respected the limits.\n",
        _solver_table(cells, kinds),
        "",
        answer_text(summary),
    ]
    infeasible = _infeasible_text(summary, kinds)
    text += [infeasible] if infeasible else []
    text += [
        "\nPer scenario: the limits posed (scales of the robot's own, `relax`: the relaxed "
        "variant's slack weight, docs/model.md section 11.6), the cells' statuses, the "
        "reference's largest tracking error in closed loop, and the largest bound violation "
        "of each group of solvers:\n",
        _scenario_table(cells, kinds),
    ]
    timing = _time_with_bounds(summary)
    if timing:
        text += ["\nMedian over cells of each solver's median solve time per step [us], on the "
                 "problems whose bounds bind (the reference's solution lies on a bound at some "
                 "step) and on those whose bounds never bind (cells that ended ok):\n",
                 timing]  # fmt: skip
    return "\n".join(text)


def _solver_table(cells: pd.DataFrame, kinds: dict[str, str]) -> str:
    rows = []
    for solver in sorted(kinds, key=lambda s: (GROUPS.index(kinds[s]), s)):
        mine = cells[cells["solver"] == solver]
        measured = mine["bound_violation_max"].dropna()  # a cell stopped at step 0 has none
        rows.append([
            solver, WORDS[kinds[solver]], mine["kind"].iloc[0], str(len(mine)),
            fmt(mine["x_err_median"].median()), fmt(mine["bound_violation_max"].max()),
            fmt(mine["violation_fraction"].mean()), f"{(measured <= RESPECTS).sum()}/{len(measured)}",
            fmt(mine["active_match_fraction"].mean()),
            fmt(mine["q_violation_max"].max()), fmt(mine["dq_violation_max"].max()),
            fmt(mine["solve_us_median"].median()), _statuses(mine),
        ])  # fmt: skip
    header = [
        "solver", "group", "kind", "cells", "x err median", "max bound violation", "steps violating",
        f"cells within {RESPECTS:g}", "active set = reference's", "max angle limit violation [rad]",
        "max speed limit violation [rad/s]", "solve median [us]", "statuses",
    ]  # fmt: skip
    return table(header, rows)


def answer(summary: pd.DataFrame) -> dict[str, str]:
    """Per noise of the compared problems: one sentence, "Yes: ..." or "No: ...", on
    whether a bound-respecting neural solver beats warm OSQP or ProxQP on every one of
    them (both modes); {} when the run cannot answer (see :func:`answer_text`)."""
    found = pairs(summary)
    verdicts = {}
    for noise in noises(compared_cells(summary)):
        mine = tally(found[found["noise"] == noise]) if len(found) else found
        if not len(mine):
            continue
        winners = mine[(mine["beats"] == mine["problems"]) & (mine["problems"] > 0)]
        if len(winners):
            verdicts[noise] = f"Yes ({noise}): " + "; ".join(
                f"`{r.neural}` beats `{r.versus}` on all {r.problems} compared problems "
                f"(median solve {fmt(r.us)} against {fmt(r.their_us)} us, x err median "
                f"{fmt(r.err)} against {fmt(r.their_err)}, max bound violation {fmt(r.violation)} "
                f"within {fmt(r.tolerance)})" for r in winners.itertuples()) + "."  # fmt: skip
            continue
        # the closest pair: most problems beaten, then most criteria met, then the
        # smallest accuracy gap (neural x err over the comparator's)
        gap = (mine["err"] / mine["their_err"].clip(lower=1e-300)).fillna(float("inf"))
        order = mine.assign(score=-(mine["beats"] * 10 + mine[list(CRITERIA)].sum(axis=1)), gap=gap)
        best = mine.loc[order.sort_values(["score", "gap"], kind="stable").index[0]]
        passed = {key: int(mine[key].sum()) for key in CRITERIA}
        scarcest = min(passed, key=passed.get)
        verdicts[noise] = (
            f"No ({noise}): no bound-respecting neural solver beats warm OSQP or ProxQP on every "
            f"compared problem. Closest: `{best['neural']}` against `{best['versus']}`, which it "
            f"beats on {int(best['beats'])} of {int(best['problems'])} (ended ok on {int(best['ok'])}, "
            f"faster on {int(best['faster'])}, at least as accurate on {int(best['accurate'])}, "
            f"violation within tolerance on {int(best['within'])}; medians: "
            f"solve {fmt(best['us'])} against {fmt(best['their_us'])} us, x err {fmt(best['err'])} "
            f"against {fmt(best['their_err'])}; max violation {fmt(best['violation'])} against the "
            f"tolerance {fmt(best['tolerance'])}). The criterion met least often "
            f"over all {int(mine['problems'].sum())} (pair, problem) comparisons: {CRITERIA[scarcest]} "
            f"({passed[scarcest]})."
        )
    return verdicts


def answer_text(summary: pd.DataFrame) -> str:
    """The subsection answering "does a neural solver beat warm OSQP / ProxQP in time per
    step at equal accuracy and with no violation?", per noise, with its definition."""
    cells = compared_cells(summary)
    kinds = groups(limits_cells(summary))
    neural = sorted(s for s, g in kinds.items() if g == NEURAL_BOUNDED)
    versus = comparators(cells, kinds)
    scenarios = ", ".join(f"`{s}`" for s in sorted(cells["scenario"].unique()))
    scenarios = f"those of the scenarios {scenarios}" if scenarios else "none in this run"
    idle = idle_cells(summary)["problem"].nunique()
    lines = [
        "### Does a neural solver beat warm OSQP or ProxQP?\n",
        "Definition: the compared problems are the bounded problems whose bounds bind (the "
        "reference's solution lies on a bound at some step) and whose reference ended ok (every "
        f"step feasible); here {scenarios}. Problems with an infeasible "
        f"step are treated separately below; {idle} bounded problems whose bounds never bind are "
        "left out (there the bounded solvers face equality-constrained QPs). On each compared "
        "problem (scenario x noise x mode), "
        "a bound-respecting neural solver beats a warm OSQP / ProxQP label "
        f"({', '.join(f'`{c}`' for c in versus) or 'none in this run'}) whose cell ended ok when "
        "its own cell ended ok and (1) its median solve time per step (per solve call) is below "
        "the comparator's, (2) its median x err against the reference is at most the "
        f"comparator's, and (3) its largest bound violation is at most max({RESPECTS:g}, the "
        "comparator's own largest). In lockstep both cells solve the same QPs on the reference's "
        "trajectory (the fairest accuracy comparison); in closed loop each cell's x err is "
        'against the reference of its own trajectory. "Yes" for a noise: some bound-respecting '
        "neural solver beats some comparator on every compared problem with that noise, both "
        "modes.\n",
    ]
    if not neural:
        return "\n".join([*lines, "The run has no bound-respecting neural solver: the question "
                          "cannot be answered from it."])  # fmt: skip
    if not len(cells):
        return "\n".join([*lines, "The run has no feasible problem whose bounds bind: the "
                          "question cannot be answered from it."])  # fmt: skip
    if not versus:
        return "\n".join([*lines, "The run has no warm OSQP or ProxQP: the question cannot be "
                          "answered from it."])  # fmt: skip
    counted = tally(pairs(summary))
    rows = [[r.noise, r.neural, r.versus, f"{r.ok}/{r.problems}", f"{r.faster}", f"{r.accurate}",
             f"{r.within}", f"{r.beats}/{r.problems}", r.lockstep, r.closed,
             f"{fmt(r.us)} / {fmt(r.their_us)}", f"{fmt(r.err)} / {fmt(r.their_err)}",
             f"{fmt(r.violation)} / {fmt(r.tolerance)}"] for r in counted.itertuples()]  # fmt: skip
    header = ["noise", "neural", "against", "ended ok", "faster", "as accurate", "violation within",
              "beats", "beats, lockstep", "beats, closed loop", "solve median [us]: neural / against",
              "x err median: neural / against", "max violation / tolerance"]  # fmt: skip
    lines += [_per_solver_table(cells, [*neural, *versus], kinds), "",
              "Per pair, on the compared problems (counts of problems; medians over them):\n",
              table(header, rows), "", _rate_note(cells, versus)]  # fmt: skip
    lines += [f"- {sentence}" for sentence in answer(summary).values()]
    return "\n".join(lines)


def _per_solver_table(cells: pd.DataFrame, labels: list[str], kinds: dict[str, str]) -> str:
    rows = []
    for noise in noises(cells):
        here = cells[cells.apply(noise_label, axis=1) == noise]
        for label in labels:
            every = here[here["solver"] == label]
            if not len(every):
                continue
            mine = every[every["status"] == "ok"]  # a cell stopped early measured few steps
            lock = mine.loc[mine["mode"] == "lockstep", "x_err_median"]
            closed = mine.loc[mine["mode"] == "closed-loop", "x_err_median"]
            rows.append([noise, label, WORDS[kinds[label]], f"{len(mine)}/{len(every)}",
                         fmt(mine["solve_us_median"].median()), fmt(lock.median()), fmt(closed.median()),
                         fmt(mine["x_err_max"].max()), fmt(mine["bound_violation_max"].max())])  # fmt: skip
    header = ["noise", "solver", "group", "cells ok", "solve median [us]", "x err median, lockstep",
              "x err median, closed loop", "x err max", "max bound violation"]  # fmt: skip
    return ("Per noise, on the compared problems (medians and maxima over the cells that ended ok):\n\n"
            + table(header, rows))  # fmt: skip


def _rate_note(cells: pd.DataFrame, versus: list[str]) -> str:
    """Rate-channel noise does not reach the conventional solvers: say so, measured."""
    mine = cells[cells["solver"].isin(versus)]
    noisy = mine[(mine["noise"] != "none") & (mine["channel"] == "rate")]
    if not len(noisy):
        return ""
    keys = ["scenario", "mode", "solver"]
    quiet = mine.loc[mine["noise"] == "none", [*keys, "x_err_median"]]
    paired = noisy[[*keys, "x_err_median"]].merge(quiet, on=keys, suffixes=("", "_quiet"))
    gap = (
        float((paired["x_err_median"] - paired["x_err_median_quiet"]).abs().max())
        if len(paired)
        else 0
    )
    measured = "" if not len(paired) else (
        f" (their x err median equals the noise-free cells' on all {len(paired)} pairs)" if gap == 0 else
        f" (their x err median differs from the noise-free cells' by at most {fmt(gap)} over "
        f"{len(paired)} pairs)")  # fmt: skip
    named = ", ".join(sorted({noise_label(row) for _, row in noisy.iterrows()}))
    return (
        f"The noise ({named}) is on the rate channel, which does not reach the conventional "
        f"solvers: they read Q, p, J and b at each step, not their rates{measured}. Only the "
        "neural solvers integrate the rates; under that noise they are compared with "
        "conventional solvers that effectively run without it.\n"
    )


def _infeasible_text(summary: pd.DataFrame, kinds: dict[str, str]) -> str:
    """What each group does on the problems whose reference finds a step infeasible."""
    cells = infeasible_cells(summary)
    if not len(cells):
        return ""
    reference = cells[cells["solver_name"] == "exact"].set_index("problem")["steps"]
    last = cells["problem"].map(reference)
    group = cells["solver"].map(kinds)
    conventional = cells[group == CONVENTIONAL]
    at_step = (conventional["steps"] == last[conventional.index]).sum()
    neural = cells[group.isin((NEURAL_BOUNDED, IGNORES))]
    budget = cells[group == FIXED_BUDGET]
    said = (neural["status"] == "infeasible").sum()
    lock, closed = neural[neural["mode"] == "lockstep"], neural[neural["mode"] == "closed-loop"]
    past = closed[closed["steps"] > last[closed.index]]
    diverged = past[past["status"] != "ok"]
    scenarios = ", ".join(f"`{s}`" for s in sorted(cells["scenario"].unique()))
    reported = (conventional["status"] == "infeasible").sum()
    text = (
        f"\n**Infeasible steps.** On {cells['problem'].nunique()} problems ({scenarios}) the "
        "reference finds a step where no x satisfies J x = b inside the bounds (its cells stop "
        f"there, after a median of {fmt(reference.median())} steps). Conventional solvers: {reported} "
        f'of {len(conventional)} cells report "infeasible" ({at_step} at the reference\'s step; '
        f"statuses {_statuses(conventional) or 'none'})."
    )
    if len(neural):
        text += (f" Neural solvers (respecting the bounds or not): {said} of {len(neural)} cells "
                 "report it; they do not detect infeasibility and return an x regardless "
                 f"(statuses {_statuses(neural)}).")  # fmt: skip
    else:
        text += " No neural solver ran on these problems."
    if len(budget):
        text += (
            f" Fixed-budget iterations: {(budget['status'] == 'infeasible').sum()} of "
            f"{len(budget)} cells report it (statuses {_statuses(budget)}; largest bound "
            f"violation {fmt(budget['bound_violation_max'].max())})."
        )
    if len(lock):
        text += (f" In lockstep {(lock['steps'] == last[lock.index]).sum()} of {len(lock)} neural "
                 "cells end where the reference's trajectory ends.")  # fmt: skip
    if len(closed):
        after = diverged["steps"] - last[diverged.index]
        text += (f" In closed loop {len(past)} of {len(closed)} run past the reference's infeasible "
                 f"step: {(past['status'] == 'ok').sum()} to the end, {len(diverged)} stopping "
                 f"later ({_statuses(diverged) or 'none'}"
                 + (f", a median of {fmt(after.median())} steps later)" if len(diverged) else ")")
                 + ".")  # fmt: skip
    for name in (NEURAL_BOUNDED, IGNORES):
        mine = neural[group[neural.index] == name]
        if len(mine):
            text += f" Largest bound violation ({WORDS[name]}): {fmt(mine['bound_violation_max'].max())}."
    return text + " These cells are not part of the comparison above."


def _scenario_table(cells: pd.DataFrame, kinds: dict[str, str]) -> str:
    rows = []
    group = cells["solver"].map(kinds)
    for scenario, mine in cells.groupby("scenario", sort=True):
        posed = _posed(json.loads(mine["limits"].iloc[0]) or {})
        closed = mine[(mine["mode"] == "closed-loop") & (mine["solver_name"] == "exact")]
        violation = [
            fmt(mine.loc[group[mine.index] == g, "bound_violation_max"].max()) for g in GROUPS
        ]
        rows.append([scenario, mine["scheme"].iloc[0], posed, _statuses(mine),
                     fmt(closed["pos_err_max"].max() * 1e3), *violation])  # fmt: skip
    header = ["scenario", "scheme", "limits posed", "statuses", "reference pos err max [mm]",
              *(f"{WORDS[g]}: max bound violation" for g in GROUPS)]  # fmt: skip
    return table(header, rows)


def _posed(spec: dict) -> str:
    """A scenario's ``limits`` table in words: "velocity x0.3, relax 1e+04"."""
    parts = [f"{name} x{spec[name]:g}" for name in LIMIT_SCALES if name in spec]
    parts += [f"{name} given" for name in LIMIT_ARRAYS if name in spec]
    if not parts:
        parts = ["the robot's own"]
    parts += [f"{name} {spec[name]:g}" for name in ("gain", "relax") if name in spec]
    return ", ".join(parts)


def _statuses(rows: pd.DataFrame) -> str:
    counts = rows["status"].value_counts()
    return ", ".join(f"{status} {count}" for status, count in counts.items())


def _time_with_bounds(summary: pd.DataFrame) -> str:
    """Each solver's median solve time on the problems whose bounds bind, on those whose
    bounds never bind, and without bounds (where the run has such cells) ["" when the
    run has no binding problem]."""
    cells = limits_cells(summary)
    binding = active_problems(summary)
    idle = idle_cells(summary)
    idle = idle[idle["status"] == "ok"]
    free = summary[summary["limits"] == ""]
    if not len(binding):
        return ""
    groups_ = {"bounds bind": binding[binding["status"] == "ok"], "bounds never bind": idle,
               "no bounds": free}  # fmt: skip
    groups_ = {name: frame for name, frame in groups_.items() if len(frame)}
    rows = []
    for solver in sorted(cells["solver"].unique()):
        medians = [frame.loc[frame["solver"] == solver, "solve_us_median"].median()
                   for frame in groups_.values()]  # fmt: skip
        rows.append([solver, *(fmt(value) for value in medians)])
    return table(["solver", *groups_], rows)
