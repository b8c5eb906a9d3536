"""The report: every section and figure present, regenerated identically, never half written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import solvers
from bench import matrix, report, run_matrix, store, validation
from bench.markdown import mm
from bench.report import sections
from problems.errors import ConfigError

SECTIONS = [
    "## Headline",
    "## Run metadata",
    "## Figures",
    "## Ranking across scenarios",
    "## Noise channels",
    "## Known limitations",
    "## Appendix: results per scheme, mode and noise",
]
FIGURES = [
    "paper_panels_repetitive-motion.png",
    "paper_panels_hybrid-torque.png",
    "error_norm_repetitive-motion.png",
    "error_norm_hybrid-torque.png",
    "solve_times_repetitive-motion.png",
    "solve_times_hybrid-torque.png",
    "accuracy_vs_time.png",
]


@pytest.fixture(scope="module")
def reported(quick_run, tmp_path_factory):
    directory = tmp_path_factory.mktemp("report") / "run"
    shutil.copytree(quick_run.directory, directory)
    report.write_report(directory)
    return directory


def test_every_section_and_figure(reported):
    text = (reported / "report.md").read_text()
    for section in SECTIONS:
        assert section in text, section
    for name in FIGURES:
        png = reported / "figures" / name
        assert png.is_file() and png.stat().st_size > 10_000, name
        assert f"(figures/{name})" in text
    # one table per scheme x mode x noise of the quick matrix
    # (and the bounded scenario's two: one noise, both modes)
    assert text.count("\n### Repetitive Motion / jaco2 / starfish /") == 6
    assert "Rate-channel noise does not reach per-step QP solvers" in text
    meta = store.load_run(reported)[0]
    for name in ("clarabel", "osqp", "proxqp"):  # the metadata table gives each version
        version = solvers.info(name)[0].version
        assert version and meta["solvers"][name]["version"] == version
        assert f"| {name} " in text and f"| {version} " in text


def test_regenerating_gives_the_same_files(reported):
    before = {
        p.name: p.read_bytes()
        for p in [reported / "report.md", *(reported / "figures").glob("*.png")]
    }
    report.write_report(reported)
    after = {
        p.name: p.read_bytes()
        for p in [reported / "report.md", *(reported / "figures").glob("*.png")]
    }
    assert before.keys() == after.keys()
    for name in before:
        assert before[name] == after[name], name


def test_missing_or_truncated_tables_give_no_half_report(quick_run, tmp_path):
    for broken, message in (("steps.parquet", "steps.parquet: missing"),
                            ("summary.parquet", "summary.parquet: unreadable or truncated")):  # fmt: skip
        directory = tmp_path / broken
        shutil.copytree(quick_run.directory, directory)
        if broken == "steps.parquet":
            (directory / broken).unlink()
        else:
            (directory / broken).write_bytes(b"PAR1 not really")
        with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
            report.write_report(directory)
        assert not (directory / "report.md").exists()


def test_headline_numbers_come_from_the_summary(quick_run):
    _, summary = store.load_run(quick_run.directory)
    lines = sections.headline(summary)
    z = summary[(summary["solver"] == "z-rnn") & (summary["mode"] == "closed-loop")
                & (summary["noise"] == "harmonic") & (summary["scheme"] == "repetitive-motion")
                & (summary["limits"] == "")]  # fmt: skip
    assert len(z) == 1
    assert any(f"Z-RNN {mm(float(z['pos_err_max'].iloc[0]))} mm" in line for line in lines)


def test_readme_block_matches_the_committed_run():
    """README's headline numbers are generated from results/latest, not typed."""
    root = Path(__file__).parents[2]
    latest = root / "results" / "latest"
    if not (latest / "summary.parquet").is_file():
        pytest.skip("no committed reference run")
    readme = (root / "README.md").read_text()
    assert report.readme_block("results/latest") in readme


def _named(names: list[str | None]) -> dict:
    """A short two-scheme matrix whose scenarios carry the given names (None: none)."""
    scenarios = [
        {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "path_size": 0.01,
         "modes": ["closed-loop", "lockstep"], "noises": [{"kind": "harmonic"}, {"kind": "none"}]},
        {"scheme": "hybrid-torque", "robot": "jaco2-exp2", "path": "butterfly", "path_size": 0.005,
         "noises": [{"kind": "harmonic"}]},
    ]  # fmt: skip
    for scenario, name in zip(scenarios, names, strict=True):
        if name is not None:
            scenario["name"] = name
    return {
        "name": "named",
        "settings": {"duration": 0.05, "record_every": 5, "warmup_steps": 0},
        "scenarios": scenarios,
        "solvers": [{"name": "exact"}, {"name": "z-rnn"}, {"name": "ie-rnn"}],
    }


def _result_rows(text: str) -> list[str]:
    results = text.split("## Appendix: results per scheme, mode and noise")[1]
    return [
        line for line in results.splitlines() if line.startswith(("| exact", "| z-rnn", "| ie-rnn"))
    ]


@pytest.mark.parametrize("names", [["rm", "ht"], ["only-rm", None]], ids=["all-named", "one-named"])
def test_named_scenarios_are_reported_like_any_other(names, tmp_path):
    """A scenario's name is an id, not a role: every cell of such a matrix is in the
    report's tables, figures and ranking (named scenarios used to vanish, or crash it)."""
    run = run_matrix.run(
        matrix.parse(_named(names)), tmp_path / "run", executor="serial", progress=None
    )
    assert set(run.summary["role"]) == {"main"}
    text = (tmp_path / "run" / report.write_report(tmp_path / "run").name).read_text()
    assert len(_result_rows(text)) == len(run.summary) == 15
    for solver in ("exact", "z-rnn", "ie-rnn"):
        assert f"| {solver} " in text.split("## Ranking across scenarios")[1]
    assert (tmp_path / "run" / "figures" / "paper_panels_hybrid-torque.png").is_file()


def test_validation_roles_stay_out_of_the_main_sections(tmp_path):
    document = _named(["rm", "ht"])
    document["scenarios"][1]["role"] = "gain-sweep"
    run = run_matrix.run(matrix.parse(document), tmp_path / "run", executor="serial", progress=None)
    text = (tmp_path / "run" / report.write_report(tmp_path / "run").name).read_text()
    assert len(_result_rows(text)) == 12  # the repetitive-motion cells only
    assert "Hybrid Torque / jaco2-exp2" not in text.split("## Validation")[0]
    assert set(run.summary["role"]) == {"main", "gain-sweep"}


def test_the_limits_section_and_its_figures(tmp_path):
    """A short task whose angle limits bind (and later cannot all be met: the step is
    then infeasible, a recorded status): the Limits section tables every solver, the
    conventional ones inside their bounds, the neural ones with their violations."""
    document = _named(["rm", "ht"])
    document["scenarios"][0].update(limits={"position": 0.62}, duration=0.1)
    document["solvers"].append({"name": "osqp", "params": {"profile": "high"}})
    run = run_matrix.run(matrix.parse(document), tmp_path / "run", executor="serial", progress=None)
    bounded = run.summary[run.summary["limits"] != ""]
    assert (bounded["active_bounds_max"] >= 1).all()  # the bounds bind
    conventional = bounded[bounded["kind"] != "neural"]
    assert (conventional["bound_violation_max"] <= 1e-6).all()
    assert set(conventional["status"]) == {"infeasible"}  # every one at the same step
    assert conventional["steps"].nunique() == 1 and conventional["steps"].iloc[0] < 100
    neural = bounded[bounded["kind"] == "neural"]
    assert set(neural["status"]) == {"ok"} and (neural["bound_violation_max"] > 0.1).all()
    text = (tmp_path / "run" / report.write_report(tmp_path / "run").name).read_text()
    limits = text.split("\n## Limits\n")[1].split("\n## ")[0]
    for solver in ("exact", "osqp", "ie-rnn", "z-rnn"):
        assert f"| {solver} " in limits
    for name in ("limits_accuracy_vs_time.png", "limits_violation_over_time.png",
                 "limits_joints_repetitive-motion.png"):  # fmt: skip
        assert (tmp_path / "run" / "figures" / name).is_file() and f"(figures/{name})" in text
    # the registry's bounds flag: z-rnn and ie-rnn ignore the bounds; no bound-respecting
    # neural solver in this run, and every step of the bounded problem is not feasible
    assert "solvers that ignore the bounds by design (`ie-rnn`, `z-rnn`)" in limits
    assert "neural solvers that respect the bounds (none in this run)" in limits
    assert "The run has no bound-respecting neural solver" in limits
    assert "**Infeasible steps.**" in limits
    # the per-scenario table: the limits in words, the statuses of the scenario's cells
    (row,) = [line for line in limits.splitlines() if line.startswith("| rm ")]
    assert "position x0.62" in row and f"infeasible {len(conventional)}" in row


def test_one_noise_on_every_channel_is_reported_and_validated(tmp_path):
    """The paper's Repetitive Motion / starfish / harmonic cell beside the same noise on
    the value and state channels (the issue's case: the validation section crashed on
    the ambiguous lookup): report and validation both succeed, one row per channel."""
    document = _named(["rm", "ht"])
    document["scenarios"] = document["scenarios"][:1]
    document["scenarios"][0]["noises"] = [
        {"kind": "harmonic", "scale": 1.5, "channel": channel}
        for channel in ("rate", "value", "state")
    ] + [{"kind": "none"}]
    out = tmp_path / "run"
    run = run_matrix.run(matrix.parse(document), out, executor="serial", progress=None)
    harmonic = run.summary[run.summary["noise"] == "harmonic"]
    assert set(harmonic["channel"]) == {"rate", "value", "state"}
    validation.compute(out)
    text = (out / report.write_report(out).name).read_text()
    assert "## Validation" in text and len(_result_rows(text)) == len(run.summary) == 24


# -- degenerate runs (issue 17): every one reported, truthfully, with no warning ---------------

_SHORT = {"duration": 0.05, "record_every": 5, "warmup_steps": 0}
_RM = {"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "path_size": 0.01}
_HT = {"scheme": "hybrid-torque", "robot": "jaco2-exp2", "path": "butterfly", "path_size": 0.005}
_BOTH = ["closed-loop", "lockstep"]
_HARMONIC = [{"kind": "harmonic"}]


def _quiet_report(document: dict, out: Path) -> tuple[object, str]:
    """Run ``document`` and write its report; no RuntimeWarning or UserWarning on the way
    (numpy's empty or all-NaN reductions, matplotlib's log axes with nothing positive)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = run_matrix.run(matrix.parse(document), out, executor="serial", progress=None)
        text = (out / report.write_report(out).name).read_text()
    shown = [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught
             if issubclass(w.category, RuntimeWarning | UserWarning)]  # fmt: skip
    assert shown == []
    assert (out / "report.html").is_file()
    return run, text


def test_every_scenario_named_as_in_the_limits_matrix(tmp_path):
    """The limits matrix's shape, every scenario named: a short Hybrid Torque task whose
    speed limits make its first step infeasible has no median x_err or solve time for
    the reference, nor x_err for any solver (the accuracy figures crashed on the NaN
    axis limits, the solve-time box plot on a scheme with no ok step)."""
    document = {
        "name": "named-limits", "settings": _SHORT,
        "scenarios": [dict(_RM, name="rm/active", limits={"position": 0.62}, modes=_BOTH, noises=_HARMONIC),
                      dict(_HT, name="ht/active", limits={"velocity": 0.8}, modes=_BOTH, noises=_HARMONIC)],
        "solvers": [{"name": "exact"}, {"name": "z-rnn"}, {"name": "osqp"}],
    }  # fmt: skip
    run, text = _quiet_report(document, tmp_path / "run")
    ht = run.summary[run.summary["scenario"] == "ht/active"]
    assert set(ht.loc[ht["solver"] != "z-rnn", "status"]) == {"infeasible"}
    assert ht["x_err_median"].isna().all()  # no reference solution to measure x against
    for section in SECTIONS:
        assert section in text, section
    rows = text.split("## Appendix: results per scheme, mode and noise")[1].splitlines()
    assert len([r for r in rows if r.startswith(("| exact", "| z-rnn", "| osqp"))]) == 12
    # the headline says the reference stopped; it does not call 0 mm its tracking error
    assert "the exact per-step solution stopped after 1 steps (infeasible)." in text
    assert "(figures/solve_times_repetitive-motion.png)" in text
    assert "**Infeasible steps.** On 4 problems (`ht/active`, `rm/active`)" in text


@pytest.mark.parametrize("shape", ["no-limits", "limits"])
def test_exact_alone_on_a_noisy_matrix(shape, tmp_path):
    """`exact` the only solver, harmonic rate noise, both modes and schemes: the sections
    whose subject is missing say so (no neural solver, no solve-time figure where no step
    ended ok, no fastest solver where none has a timed step)."""
    ht = dict(_HT, modes=_BOTH, noises=_HARMONIC)
    if shape == "limits":  # the first step infeasible: every Hybrid Torque cell stops there
        ht["limits"] = {"velocity": 0.5}
    document = {"name": "exact-alone", "settings": _SHORT, "solvers": [{"name": "exact"}],
                "scenarios": [dict(_RM, modes=_BOTH, noises=_HARMONIC), ht]}  # fmt: skip
    run, text = _quiet_report(document, tmp_path / "run")
    assert len(_result_rows(text)) == len(run.summary) == 4
    assert "- Fastest solver across scenarios" in text and "(the only solver)" in text
    assert "| exact " in text.split("## Ranking across scenarios")[1]
    if shape == "limits":
        assert (
            "- Hybrid Torque: no solve-time figure, no recorded step of the scheme ended ok with "
            "a solve time" in text
        )
        assert "No neural solver ran on these problems." in text
        assert "here none in this run." in text
        assert "0 bounded problems whose bounds never bind" in text  # they are infeasible


@pytest.mark.parametrize("solver", ["lvi-pdnn", "exact", "z-rnn", "osqp"])
def test_one_solver_runs_print_no_warning(solver, tmp_path):
    """``ndqp run`` and ``ndqp report`` of a one-solver matrix write nothing on stderr. On
    the Panda's lissajous LVI-PDNN diverges at its first closed-loop step: its error-norm
    panel had no positive value for its log axis (matplotlib warned on stderr)."""
    import warnings

    from click.testing import CliRunner

    from bench.cli import cli

    (tmp_path / "one.toml").write_text(f"""
name = "one"
[settings]
duration = 0.05
record_every = 5
warmup_steps = 0
[[scenarios]]
scheme = "hybrid-torque"
robot = "panda"
path = "lissajous"
modes = ["closed-loop", "lockstep"]
noises = [{{ kind = "none" }}]
[[scenarios]]
scheme = "hybrid-torque"
robot = "jaco2-exp2"
path = "butterfly"
path_size = 0.005
noises = [{{ kind = "harmonic" }}]
[[solvers]]
name = "{solver}"
""")
    out = tmp_path / "run"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for args in (["run", str(tmp_path / "one.toml"), "--out", str(out), "--executor", "serial",
                      "--quiet"], ["report", str(out)]):  # fmt: skip
            result = CliRunner().invoke(cli, args)
            assert result.exit_code == 0, result.output
    shown = [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught
             if issubclass(w.category, RuntimeWarning | UserWarning)]  # fmt: skip
    assert shown == []
    if solver == "lvi-pdnn":
        _, summary = store.load_run(out)
        first = summary[(summary["robot"] == "panda") & (summary["mode"] == "closed-loop")]
        assert list(first["status"]) == ["diverged"] and list(first["steps"]) == [1]
