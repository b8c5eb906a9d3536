"""Validation against the paper, the theory and the authors' own simulation.

Every check runs the code here: the harness on small matrices, the validation functions
on their tables, the authors-code preset against the authors' stored run.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench import authors, matrix, paper, run_matrix, store, validation
from bench.report.validation_section import validation_section
from bench.theory import check_prediction


def test_synthetic_theory_within_five_percent():
    rows = validation.synthetic_theory()
    assert len(rows) == 8
    bad = [r for r in rows if not r["ok"]]
    assert not bad, bad


def test_bounded_theory_within_five_percent():
    """About 2 s: z-rnn-ncp and ie-rnn-ncp on zhang-li-bounded (10 s at 1 ms), every row
    within the tolerance with a bound active at T, in the output and the reference."""
    rows = validation.bounded_theory()
    assert [(r["solver"], r["activation"], r["noise"]) for r in rows] == [
        (design, activation, noise)
        for activation in ("linear", "power-sigmoid")
        for design, noise in (
            ("z-rnn-ncp", "constant x1"), ("ie-rnn-ncp", "constant x1"), ("ie-rnn-ncp", "linear x10"),
        )
    ]  # fmt: skip
    bad = [r for r in rows if not r["ok"]]
    assert not bad, bad
    for row in rows:
        assert row["error"] <= validation.TOLERANCE
        assert row["active"].startswith("x1 <= ub") and row["reference_active"].startswith(
            "x1 <= ub"
        )
        assert row["eps"] == validation.BOUNDED_EPS and not row["message"]
    by = {(r["solver"], r["activation"], r["noise"]): r for r in rows}
    z = by[("z-rnn-ncp", "linear", "constant x1")]
    assert z["predicted"] == pytest.approx(np.sqrt(14) / 20)  # ||[1, 2, 3]|| / nu1
    assert by[("ie-rnn-ncp", "linear", "linear x10")]["predicted"] == pytest.approx(
        10 * np.sqrt(3) / 100
    )  # ||c|| / nu2


def test_bounded_theory_fails_where_the_theory_does_not_hold():
    """The check can fail: with the band narrower than the Z-RNN's moved b (3 / 20 = 0.15
    at constant x1), its steady state is infeasible where J = [1, 0] and b > 0 (first at
    t = pi/8), and the Z-RNN rows fail (measured: diverged at 0.39 s, linear, and 1.18 s,
    power-sigmoid)."""
    from problems import synthetic

    narrow = synthetic.ZhangLiBounded(radius=0.1)
    rows = validation.bounded_theory(duration=2.0, problem=narrow)
    z = [r for r in rows if r["solver"] == "z-rnn-ncp"]
    assert len(z) == 2 and not any(r["ok"] for r in z)
    assert all("diverged" in r["message"] and np.isnan(r["measured"]) for r in z)


def test_authors_code_reproduces_the_stored_run():
    """With the paper's harmonic noise the preset reproduces the authors' INITdata
    (measured 2.8e-7 and 5.0e-7 rad); without noise it does not, so the check can fail."""
    for experiment in (1, 2):
        with_noise = authors.compare(experiment, "harmonic")
        assert with_noise["max_joint_angle_diff_rad"] < 1e-5
        assert with_noise["max_pos_err_diff_m"] < 1e-6
        assert with_noise["their_max_pos_err_m"] == pytest.approx(
            paper.AUTHORS_STORED_MAX_POS_ERR_M, abs=1e-5
        )  # docs/model.md section 8
    assert authors.compare(1, "none")["max_joint_angle_diff_rad"] > 1e-3


def _claims(summary):
    main = summary[(summary["role"] == "main") & (summary["mode"] == "closed-loop")]
    return main.set_index(["scheme", "noise", "solver_name"])


def _check_claims(summary, schemes=("repetitive-motion", "hybrid-torque")):
    cells = _claims(summary)
    for scheme in schemes:
        for noise in ("harmonic", "linear"):
            if (scheme, noise, "z-rnn") not in cells.index:
                continue
            z = cells.loc[(scheme, noise, "z-rnn"), "pos_err_final"]
            ie = cells.loc[(scheme, noise, "ie-rnn"), "pos_err_final"]
            assert ie * 5 <= z, f"{scheme}/{noise}: IE-RNN final {ie:.3g} m, Z-RNN final {z:.3g} m"
        exact = cells.loc[(scheme, "none", "exact"), "pos_err_max"]
        for name in ("z-rnn", "ie-rnn"):
            neural = cells.loc[(scheme, "none", name), "pos_err_max"]
            assert neural <= 1.1 * exact + 1e-6, (
                f"{scheme}/{name} without noise: {neural:.3g} m vs exact {exact:.3g} m"
            )


CLAIMS = {
    "name": "claims",
    "settings": {"period": 0.001, "duration": 8.0, "record_every": 1000, "warmup_steps": 0},
    "scenarios": [
        {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "gains": {"kappa": 6.0},
         "noises": [{"kind": "harmonic", "scale": 1.5}, {"kind": "linear"}, {"kind": "none"}]},
        {"scheme": "hybrid-torque", "robot": "jaco2-exp2", "path": "butterfly",
         "noises": [{"kind": "harmonic", "scale": 1.5}, {"kind": "linear"}, {"kind": "none"}]},
    ],
    "solvers": [
        {"name": "z-rnn", "params": {"nu1": 500.0}},
        {"name": "ie-rnn", "params": {"nu1": 500.0, "nu2": 2500.0}},
        {"name": "exact"},
    ],
}  # fmt: skip


def test_paper_claims_fresh_repetitive_motion(tmp_path):
    """Always on: the first experiment run here (about 10 s)."""
    claims = matrix.parse(CLAIMS).select(schemes=["repetitive-motion"])
    report = run_matrix.run(claims, tmp_path / "claims", executor="process", jobs=2, progress=None)
    _check_claims(report.summary, schemes=("repetitive-motion",))


@pytest.mark.slow
def test_paper_claims_fresh_both_schemes(tmp_path):
    report = run_matrix.run(
        matrix.parse(CLAIMS), tmp_path / "claims", executor="process", jobs=2, progress=None
    )
    _check_claims(report.summary)


#: The first experiment at control periods of 4, 2, 1, 0.5 and 0.25 ms, shortened to 2 s.
PERIODS = {
    "name": "periods",
    "settings": {"duration": 2.0, "record_every": 1000, "warmup_steps": 0},
    "scenarios": [
        {"name": f"period/{h}ms", "role": "main" if h == 1 else "discretisation",
         "scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "period": h * 1e-3,
         "gains": {"kappa": 6.0}, "noises": [{"kind": "harmonic", "scale": 1.5}]}
        for h in (4, 2, 1, 0.5, 0.25)
    ],
    "solvers": [{"name": "z-rnn"}, {"name": "ie-rnn"}, {"name": "exact"}],
}  # fmt: skip


def test_discretisation_converges_at_first_order(tmp_path):
    """About 5 s: the observed order of the exact solution's error is 1, the neural
    solvers' errors converge as h shrinks, and past the Euler bound they are reported as
    diverged with the product in the message."""
    report = run_matrix.run(matrix.parse(PERIODS), tmp_path / "p", executor="process", jobs=2,
                            progress=None)  # fmt: skip
    rows = validation.discretisation_rows(report.summary)
    by = {(r["solver"], r["period_ms"]): r for r in rows}
    assert len(by) == 15
    for name in ("z-rnn", "ie-rnn"):
        # 4 ms: h nu1 phi'(0) = 2.16 > 2, reported as diverged, not as numbers
        assert by[(name, 4.0)]["status"] == "diverged"
        assert "h nu1 phi'(0) = 2.16" in by[(name, 4.0)]["message"]
        errors = [by[(name, h)]["pos_err_max"] for h in (2.0, 1.0, 0.5, 0.25)]
        steps = np.abs(np.diff(errors))
        assert np.all(steps[1:] < steps[:-1]), errors  # the results converge as h shrinks
    exact = [by[("exact", h)]["pos_err_max"] for h in (4.0, 2.0, 1.0, 0.5, 0.25)]
    np.testing.assert_allclose(np.array(exact[:-1]) / np.array(exact[1:]), 2.0, rtol=0.05)
    orders = [by[("exact", h)].get("order") for h in (2.0, 1.0, 0.5)]
    np.testing.assert_allclose(orders, 1.0, atol=0.1)  # what the report prints


#: A small matrix with a cell of every validation role next to the paper's main cells.
ROLES = {
    "name": "roles",
    "settings": {"period": 0.001, "duration": 0.2, "record_every": 10, "warmup_steps": 0},
    "scenarios": [
        {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "gains": {"kappa": 6.0},
         "noises": [{"kind": "harmonic", "scale": 1.5}]},
        {"name": "rm-2ms", "role": "discretisation", "scheme": "repetitive-motion", "robot": "jaco2",
         "path": "starfish", "period": 0.002, "gains": {"kappa": 6.0}, "noises": [{"kind": "harmonic", "scale": 1.5}]},
        {"scheme": "hybrid-torque", "robot": "jaco2-exp2", "path": "butterfly",
         "noises": [{"kind": "harmonic", "scale": 1.5}]},
        {"name": "ht-weak", "role": "gain-sweep", "scheme": "hybrid-torque", "robot": "jaco2-exp2",
         "path": "butterfly", "gains": {"alpha": 5.0, "beta": 0.0}, "noises": [{"kind": "harmonic", "scale": 1.5}]},
        {"name": "rm-theory", "role": "theory", "scheme": "repetitive-motion", "robot": "jaco2",
         "path": "starfish", "modes": ["lockstep"], "duration": 2.0, "noises": [{"kind": "constant"}],
         "solvers": ["z-rnn", "ie-rnn"]},
    ],
    "solvers": [{"name": "z-rnn"}, {"name": "ie-rnn"}, {"name": "exact"}],
}  # fmt: skip


@pytest.fixture(scope="module")
def roles_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("roles") / "run"
    return run_matrix.run(matrix.parse(ROLES), out, executor="serial", progress=None)


def test_validation_rows_come_from_the_role_and_key_columns(roles_run):
    summary = roles_run.summary
    sweep = validation.sweep_rows(summary)
    assert {(r["alpha"], r["beta"]) for r in sweep} == {(5.0, 0.0), (20.0, 100.0)}  # resolved
    periods = validation.discretisation_rows(summary)
    assert sorted({r["period_ms"] for r in periods}) == [1.0, 2.0]
    theory = validation.robot_theory(summary)
    assert {r["solver"] for r in theory} == {"z-rnn", "ie-rnn"}  # exact has no theory row
    bad = [(r["solver"], r["predicted"], r["measured"]) for r in theory if not r["ok"]]
    assert not bad, bad  # the steady states within 5 % of the theory
    rows = validation.paper_rows(summary)
    assert [(r["scheme"], r["solver"]) for r in rows] == [
        (scheme, name) for scheme in paper.EXPERIMENTS for name in ("z-rnn", "ie-rnn")
    ]
    assert rows[0]["duration"] == 0.2 and rows[0]["solver_params"]["nu1"] == 500.0


def test_the_validation_section_renders_every_part(roles_run):
    meta = store.RunDirectory(roles_run.directory).read_meta()
    authors_row = {
        "experiment": 1, "noise": "harmonic", "samples": 3, "max_joint_angle_diff_rad": 1e-7,
        "max_joint_velocity_diff_rad_s": 1e-6, "max_pos_err_diff_m": 1e-8,
        "our_max_pos_err_m": 1.9e-3, "their_max_pos_err_m": 1.9e-3,
    }  # fmt: skip
    text = validation_section(roles_run.summary, meta, {"authors_code": [authors_row]})
    for heading in ("### Against the paper", "### Hybrid Torque: how the result moves",
                    "### Against the theory", "### Discretisation", "### Against the authors' simulation"):  # fmt: skip
        assert heading in text, heading
    assert "0.2 s at 1 ms (the paper: 8 s at 1 ms)" in text  # the run's settings, not a fixed text
    assert validation_section(roles_run.summary, meta, None).endswith(
        "Not computed for this run: `ndqp validate DIR` computes it."
    )


BOUNDED_ROW = {
    "problem": "zhang-li-bounded", "solver": "z-rnn-ncp", "activation": "linear",
    "noise": "constant x1", "t": 10.0, "eps": 1e-8, "check": "value", "predicted": 0.187,
    "measured": 0.1866, "error": 0.0028, "ok": True, "active": "x1 <= ub (mu 0.739)",
    "reference_active": "x1 <= ub (mu 0.371)", "active_since": 0.154, "message": "",
}  # fmt: skip


def test_the_validation_section_renders_the_bounded_theory(roles_run):
    meta = store.RunDirectory(roles_run.directory).read_meta()
    failing = BOUNDED_ROW | {"solver": "ie-rnn-ncp", "ok": False, "active": ""}
    data = {"synthetic_theory": [], "bounded_theory": [BOUNDED_ROW, failing]}
    text = validation_section(roles_run.summary, meta, data)
    theory = text[text.index("### Against the theory") :]
    theory = theory[: theory.index("\n### ", 1)]
    assert "Bounded problem:" in theory and "eps = 1e-08" in theory
    assert "active at T (output)" in theory and "x1 <= ub (mu 0.739)" in theory
    assert "zhang-li-bounded" in theory and "ie-rnn-ncp" in theory
    assert "| none " in theory and "**no**" in theory  # the failing row, no active bound
    # after the synthetic and robot rows of the same section
    assert theory.index("(lockstep)") < theory.index("Bounded problem:")


def test_the_validation_section_tolerates_an_old_validation_json(roles_run):
    """A validation.json written before the bounded check (no "bounded_theory" key)."""
    meta = store.RunDirectory(roles_run.directory).read_meta()
    old = {"synthetic_theory": validation.synthetic_theory(duration=0.5), "authors_code": []}
    text = validation_section(roles_run.summary, meta, old)
    assert text.count("### Against the theory") == 1
    assert "| zhang-li " in text  # the old rows still shown
    assert "The bounded-problem check is not in this run's validation.json" in text
    assert "Bounded problem:" not in text


def test_a_theory_cell_under_a_noise_of_scale_zero(tmp_path):
    """A theory cell whose noise has scale 0 has no steady state under noise to check:
    it is listed as fitting no check (the relative error divided by a zero prediction and
    the report crashed), and a check with no scale passes on an exact match only."""
    document = {
        "name": "zero", "settings": {"duration": 0.05, "record_every": 5, "warmup_steps": 0},
        "scenarios": [{"role": "theory", "scheme": "repetitive-motion", "robot": "jaco2",
                       "path": "starfish", "path_size": 0.01, "modes": ["lockstep"],
                       "noises": [{"kind": "constant", "scale": 0.0}, {"kind": "linear", "scale": 0.0}]}],
        "solvers": [{"name": "z-rnn"}, {"name": "ie-rnn"}],
    }  # fmt: skip
    out = tmp_path / "run"
    run = run_matrix.run(matrix.parse(document), out, executor="serial", progress=None)
    steps = store.load_steps(out, store.RunDirectory(out).read_meta())
    assert validation.robot_theory(run.summary, steps) == []
    text = validation_section(run.summary, store.RunDirectory(out).read_meta(), None, steps)
    assert "4 validation cells fit none of the checks above" in text
    assert check_prediction(0.0, 0.0, 0.0) == (0.0, True)
    assert check_prediction(0.0, 1e-9, 0.0) == (float("inf"), False)
