"""The report's Validation section: the run against the paper, the theory, the
discretisation and the authors' own simulation (numbers from :mod:`bench.validation`)."""

from __future__ import annotations

import pandas as pd

from bench import figures, paper, validation
from bench.markdown import mm, records
from bench.markdown import number as fmt


def _pct(value: float) -> str:
    return f"{100 * value:.2g}%"


def _params(values: dict, skip=("integral",)) -> str:
    return ", ".join(f"{k} = {f'{v:g}' if isinstance(v, float) else v}" for k, v in
                     sorted(values.items()) if k not in skip)  # fmt: skip


def _settings(rows: list[dict]) -> str:
    """The settings of the compared cells, as the tables record them."""
    first = rows[0]
    text = (
        f"Closed loop, {paper.NOISE['kind']} noise x{paper.NOISE['scale']:g} on the "
        f"{paper.NOISE['channel']} channel, {fmt(first['duration'])} s at "
        f"{fmt(1e3 * first['period'])} ms (the paper: {fmt(paper.DURATION_S)} s at "
        f"{fmt(1e3 * paper.PERIOD_S)} ms)."
    )
    for scheme in dict.fromkeys(r["scheme"] for r in rows):
        mine = [r for r in rows if r["scheme"] == scheme]
        networks = "; ".join(f"{r['solver']}: {_params(r['solver_params'])}" for r in mine)
        text += (
            f" {figures.SCHEME_TITLES.get(scheme, scheme)}: scheme {_params(mine[0]['scheme_params'])}"
            f"{' (the paper gives none: the defaults)' if not paper.EXPERIMENTS[scheme][2] else ''}"
            f"; {networks}."
        )
    return text


def _mm(key: str):
    """A records() column: the row's length ``key`` [m] shown in millimetres."""
    return lambda row: mm(row[key])


def _sweep_reading(z_rows: list[dict]) -> str:
    """Where the paper's Hybrid Torque error falls among the sweep's Z-RNN errors."""
    reported = paper.Z_RNN_MAX_POS_ERR_M["hybrid-torque"]
    errors = [r["pos_err_max"] for r in z_rows if r["status"] == "ok"]
    if not errors:
        return ""
    low, high = min(errors), max(errors)
    if low <= reported <= high:
        return f" The paper's {mm(reported)} mm lies within the sweep's range ({mm(low)} to {mm(high)} mm)."
    side = "above" if reported > high else "below"
    return f" The paper's {mm(reported)} mm lies {side} the sweep's range ({mm(low)} to {mm(high)} mm)."


def _paper_reading(paper_rows: list[dict]) -> str:
    """What the comparison with the paper says, from the numbers."""
    by = {(r["scheme"], r["solver"]): r for r in paper_rows}
    lines = []
    rm_z, rm_ie = by.get(("repetitive-motion", "z-rnn")), by.get(("repetitive-motion", "ie-rnn"))
    if rm_z and rm_ie:
        lines.append(
            f"Repetitive Motion: the Z-RNN's maximum error {mm(rm_z['pos_err_max'])} mm against the paper's about "
            f"{mm(paper.Z_RNN_MAX_POS_ERR_M['repetitive-motion'])} mm; the IE-RNN's maximum is "
            f"{fmt(rm_z['pos_err_max'] / rm_ie['pos_err_max'])} times smaller "
            f"(paper: about {fmt(paper.IE_RNN_ERROR_RATIO)}) and its final error "
            f"{fmt(rm_ie['final_ratio_z_over_this'])} times smaller."
        )
    ht_z, ht_ie = by.get(("hybrid-torque", "z-rnn")), by.get(("hybrid-torque", "ie-rnn"))
    if ht_z and ht_ie:
        lines.append(
            f"Hybrid Torque: with the default gains the errors are far below the paper's (Z-RNN "
            f"{mm(ht_z['pos_err_max'])} mm against about "
            f"{mm(paper.Z_RNN_MAX_POS_ERR_M['hybrid-torque'])} mm; IE-RNN {mm(ht_ie['pos_err_max'])} mm): the "
            "task-error feedback alpha (dR - J dq) + beta (R - F) in b, whose gains the paper does not give, "
            "corrects what the noise integrates; the sweep below shows the paper's magnitude returning as the "
            "feedback is weakened. "
            f"The joints end {fmt(ht_z['drift_final'])} rad (Z-RNN) and {fmt(ht_ie['drift_final'])} rad (IE-RNN) "
            "from theta0; the butterfly itself ends size/32 away from its start, so an exact return is impossible."
        )
    return "\n\n".join(lines)


def _bounded_theory(data: dict | None, heading: bool) -> str:
    """The bounded-problem theory rows (:func:`bench.validation.bounded_theory`), or a
    note where the run's validation.json predates them (no "bounded_theory" key)."""
    rows = (data or {}).get("bounded_theory")
    text = "\n### Against the theory\n\n" if heading else "\n"
    if not rows:
        return text + (
            "The bounded-problem check is not in this run's validation.json (computed before it "
            "existed, or not computed): `ndqp validate DIR` adds it."
        )
    eps = ", ".join(sorted({f"{r['eps']:g}" for r in rows if "eps" in r}))
    text += (
        f"Bounded problem: the same final values for the NCP designs on `{rows[0]['problem']}` (zhang-li with "
        "x1 in a band around the minimum-norm point of J x = b, a moving box that keeps every step feasible: "
        "`problems/synthetic.py`), ||E|| the bounded KKT residual "
        f"of the output at t = T, all 3n + m rows (each complementarity as phi_eps, eps = {eps}); the rate "
        "noise c enters [dp; db] only, ||c|| over those n + m entries. The Z-RNN under c t is not checked "
        "(J x - b is bounded in the box, so its E cannot grow like t), nor under constant x2 (its moved "
        "steady state is infeasible): see `bench.validation.bounded_theory`. A row is within when the "
        "error is and a bound is active at T in the output (multiplier above gap); the reference is the "
        "clean step's bounded solution; 'since': time since the output's active set last changed.\n"
    )
    text += records(rows, [
        ("problem", "problem"), ("solver", "solver"), ("activation", "activation"),
        ("noise", "noise"), ("t [s]", "t"), ("predicted", "predicted"), ("measured", "measured"),
        ("error", lambda r: _pct(r["error"])), ("active at T (output)", lambda r: r["active"] or "none"),
        ("active at T (reference)", lambda r: r["reference_active"] or "none"),
        ("since [s]", "active_since"),
        ("within", lambda r: "yes" if r["ok"] else "**no**"),
    ])  # fmt: skip
    return text


def validation_section(
    summary: pd.DataFrame, meta: dict, data: dict | None, steps: pd.DataFrame | None = None
) -> str:
    """The run against the paper, the theory and the authors' simulation."""
    parts = ["## Validation\n"]
    paper_rows = validation.paper_rows(summary)
    if paper_rows:
        parts.append("### Against the paper\n")
        parts.append(_settings(paper_rows) + "\n")
        parts.append(records(paper_rows, [
            ("scheme", lambda r: figures.SCHEME_TITLES[r["scheme"]]), ("solver", "solver"),
            ("max pos err [mm]", _mm("pos_err_max")), ("final pos err [mm]", _mm("pos_err_final")),
            ("Z-RNN final / this final", "final_ratio_z_over_this"),
            ("final drift [rad]", "drift_final"), ("the paper", "paper"),
        ]))  # fmt: skip
        parts.append("\n" + _paper_reading(paper_rows))
    sweep = validation.sweep_rows(summary)
    if sweep:
        parts.append("\n### Hybrid Torque: how the result moves with the gains\n")
        parts.append(
            "The task-error gains alpha (velocity) and beta (position) of b; with both 0 the acceleration-level "
            "scheme has no feedback at all and integrates every error.\n"
        )
        parts.append(records(sweep, [
            ("alpha [1/s]", "alpha"), ("beta [1/s^2]", "beta"), ("solver", "solver"),
            ("max pos err [mm]", _mm("pos_err_max")), ("final pos err [mm]", _mm("pos_err_final")),
            ("final drift [rad]", "drift_final"), ("status", "status"),
        ]))  # fmt: skip
        z_rows = [r for r in sweep if r["solver_name"] == "z-rnn"]
        if z_rows:
            parts.append(
                "\nZ-RNN max position error by gains: "
                + "; ".join(
                    f"alpha {fmt(r['alpha'])}, beta {fmt(r['beta'])}: {mm(r['pos_err_max'])} mm"
                    for r in z_rows
                )
                + "."
                + _sweep_reading(z_rows)
            )
    robot_rows = validation.robot_theory(summary, steps)
    theory = (data or {}).get("synthetic_theory", []) + robot_rows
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
        parts.append(records(theory, [
            ("problem", "problem"), ("solver", "solver"), ("activation", "activation"),
            ("noise", "noise"), ("t [s]", "t"), ("check", lambda r: r.get("check", "value")),
            ("predicted", "predicted"), ("measured", "measured"),
            ("error", lambda r: _pct(r["error"])),
            ("within", lambda r: "yes" if r["ok"] else "**no**"),
        ]))  # fmt: skip
    if theory or data is not None:
        parts.append(_bounded_theory(data, heading=not theory))
    periods = validation.discretisation_rows(summary)
    shown_periods = len({r["period_ms"] for r in periods}) > 1
    if shown_periods:
        parts.append("\n### Discretisation\n")
        parts.append(
            "Repetitive Motion, harmonic noise, closed loop, at each control period h. Order: log2 of the ratio of "
            "successive differences of the max position error (1 for a first-order method). Explicit Euler is "
            'stable only while h nu1 phi\'(0) < 2; past it the solver reports "diverged".\n'
        )
        parts.append(records(periods, [
            ("h [ms]", "period_ms"), ("solver", "solver"), ("status", "status"),
            ("steps", "steps"), ("max pos err [mm]", lambda r: f"{r['pos_err_max'] * 1e3:.6g}"),
            ("order", "order"), ("message", lambda r: r["message"][:90] or "–"),
        ]))  # fmt: skip
    authors = (data or {}).get("authors_code", [])
    used = {r["cell"] for r in [*sweep, *robot_rows, *(periods if shown_periods else [])]}
    if data is None and not any(p.strip() for p in parts[1:]):
        # No validation computed and no check of a cell: one line, no paper-specific heading.
        parts.append(
            "\nNot computed for this run: `ndqp validate DIR` computes the theory checks and "
            "the comparison with the authors' simulation."
        )
        return "\n".join([*parts, *_unused(summary, used)])
    parts.append("\n### Against the authors' simulation\n")
    if authors:
        tolerances = paper.AUTHORS_ODE_TOLERANCES
        parts.append(
            "The authors-code preset (bench/authors.py: nu2 E t in place of the integral, W = 0, experiment 1 "
            "without kappa dq in dZ, experiment 2 velocity level on the butterfly with kappa = "
            f"{fmt(paper.AUTHORS_EXPERIMENTS[2][2])}; robot and network integrated together by scipy's BDF with "
            f"RelTol {tolerances['rtol']:g}, AbsTol {tolerances['atol']:g}, MaxStep {tolerances['max_step']:g} s) "
            "against the authors' stored run (INITdata), sample by sample, with and without the paper's harmonic "
            "noise.\n"
        )
        parts.append(records(authors, [
            ("experiment", lambda r: str(r["experiment"])), ("noise", "noise"),
            ("samples", lambda r: str(r["samples"])),
            ("max joint angle diff [rad]", "max_joint_angle_diff_rad"),
            ("max joint velocity diff [rad/s]", "max_joint_velocity_diff_rad_s"),
            ("max pos err diff [mm]", _mm("max_pos_err_diff_m")),
            ("our max pos err [mm]", _mm("our_max_pos_err_m")),
            ("their max pos err [mm]", _mm("their_max_pos_err_m")),
        ]))  # fmt: skip
        best = min(authors, key=lambda r: r["max_joint_angle_diff_rad"])
        text = (
            f"\nThe stored run is reproduced best with the {best['noise']} noise (joint angles within "
            f"{fmt(best['max_joint_angle_diff_rad'])} rad)"
        )
        noise_free = [r["max_joint_angle_diff_rad"] for r in authors if r["noise"] == "none"]
        if noise_free and best["noise"] != "none":
            text += (
                f"; without noise the trajectories differ by up to {fmt(max(noise_free))} rad: the "
                f"authors' stored simulation ran with the {best['noise']} noise"
            )
        parts.append(text + ".")
    else:
        parts.append("Not computed for this run: `ndqp validate DIR` computes it.")
    parts.append(_engines((data or {}).get("engines")))
    return "\n".join([*parts, *_unused(summary, used)])


def _engines(rows: list[dict] | None) -> str:
    """The compiled engine against the reference engine (validation.json's "engines")."""
    text = "\n### The compiled engine against the reference engine\n\n"
    if not rows:
        return text + "Not computed for this run: `ndqp validate DIR` computes it."
    text += (
        "One closed-loop cell per scheme (ie-rnn, harmonic rate noise, the whole task) on both "
        "engines: the largest differences over the recorded steps, and each engine's time per step "
        "(compiled: the rollout's own; reference: the cell's wall time, every solve timed).\n\n"
    )
    return text + records(rows, [
        ("scheme", "scheme"), ("solver", "solver"), ("steps", lambda r: str(r["steps"])),
        ("engine", "engine"), ("max q diff [rad]", "q_diff_max"),
        ("max pos err diff [mm]", _mm("pos_err_diff_max")),
        ("max pos err, reference [mm]", _mm("pos_err_max_reference")),
        ("compiled [us/step]", "compiled_us_per_step"),
        ("reference [us/step]", "reference_us_per_step"),
    ])  # fmt: skip


def _unused(summary: pd.DataFrame, used: set[str]) -> list[str]:
    """The sentence listing the validation cells no check took (none: no sentence)."""
    unused = summary[(summary["role"] != "main") & ~summary["cell"].isin(used)]
    if not len(unused):
        return []
    return [
        f"\n{len(unused)} validation cells fit none of the checks above (each check takes "
        "the paper's experiment: its robot, path and noise; theory cells run in lockstep, "
        "under a noise of nonzero scale) and are listed here only: "
        + ", ".join(f"`{cell}`" for cell in unused["cell"])
    ]
