"""Matrix validation: every problem reported at once, with file and key; nothing runs."""

from __future__ import annotations

import copy
import tomllib

import pytest

from bench import matrix
from problems.errors import ConfigError

BASE = {
    "name": "t",
    "settings": {"period": 0.001, "duration": 0.05},
    "scenarios": [
        {
            "scheme": "repetitive-motion",
            "robot": "jaco2",
            "path": "starfish",
            "noises": [{"kind": "harmonic", "scale": 1.5, "channel": "rate"}],
        },
    ],
    "solvers": [{"name": "exact"}, {"name": "ie-rnn", "params": {"nu1": 500.0}}],
}


def with_change(path: tuple, value) -> dict:
    document = copy.deepcopy(BASE)
    target = document
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return document


@pytest.mark.parametrize("name", matrix.shipped_names())
def test_shipped_matrices_validate(name):
    loaded = matrix.load(name)
    assert loaded.cells and len({c.id for c in loaded.cells}) == len(loaded.cells)


def test_paper_matrix_is_the_papers_setting():
    paper = matrix.load("paper")
    main = [s for s in paper.scenarios if s.role == "main"]
    rm = [s for s in main if s.scheme == "repetitive-motion"]
    ht = [s for s in main if s.scheme == "hybrid-torque"]
    assert {(s.robot, s.path) for s in rm} == {("jaco2", "starfish")}
    assert {(s.robot, s.path) for s in ht} == {("jaco2-exp2", "butterfly")}
    assert all(s.period == 0.001 and s.duration == 8.0 for s in main)
    assert all(s.gains["kappa"] == 6.0 for s in rm)
    harmonic = [s for s in main if s.noise == "harmonic" and s.channel == "rate"]
    assert harmonic and all(s.scale == 1.5 for s in harmonic)
    # one noise on each channel that reaches every solver, on both schemes (issue 16)
    others = {(s.scheme, s.channel, s.noise, s.scale) for s in main if s.channel != "rate"}
    assert others == {(scheme, channel, kind, scale) for scheme in ("repetitive-motion", "hybrid-torque")
                      for channel, kind, scale in (("value", "harmonic", 0.005),
                                                   ("state", "random-gaussian", 0.001))}  # fmt: skip
    assert all(s.mode == "closed-loop" for s in main if s.channel != "rate")
    assert {s.noise for s in main} == {
        "harmonic", "none", "constant", "linear", "random-uniform", "random-gaussian",
    }  # fmt: skip
    design = {"ie-rnn", "z-rnn", "exact", "osqp", "proxqp", "clarabel", "qpsolvers:osqp",
              "qpsolvers:proxqp", "qpsolvers:clarabel"}  # fmt: skip
    assert {s.label for s in paper.solvers_of(main[0])} == design
    ie = next(s for s in paper.solvers if s.label == "ie-rnn")
    assert ie.params["nu1"] == 500.0 and ie.params["nu2"] == 2500.0 and ie.y0 is None
    # the validation scenarios run only the solvers they name
    sweep = [s for s in paper.scenarios if s.role == "gain-sweep"]
    assert len(sweep) == 4
    assert {s.label for s in paper.solvers_of(sweep[0])} == {"z-rnn", "ie-rnn", "exact"}
    assert {s.role for s in paper.scenarios} == set(matrix.ROLES)


def test_expansion_and_ids():
    loaded = matrix.parse(with_change(("scenarios", 0, "modes"), ["closed-loop", "lockstep"]))
    assert len(loaded.scenarios) == 2 and len(loaded.cells) == 4
    assert (
        loaded.cells[0].id == "repetitive-motion/jaco2/starfish/harmonicx1.5-rate/closed-loop/exact"
    )
    jobs = loaded.jobs()
    # closed loop: one job per cell; lockstep: one job for all solvers of the scenario
    assert sorted(len(j.solvers) for j in jobs) == [1, 1, 2]


def test_one_identity_function_and_key_columns():
    named = with_change(("scenarios", 0, "name"), "my/odd/name")
    scenario = matrix.parse(named).scenarios[0]
    cell = matrix.parse(named).cells[0]
    assert cell.id == matrix.identity(scenario, "exact") == f"{scenario.id}/exact"
    assert scenario.id == matrix.identity(scenario)
    keys = scenario.keys()  # what the tables say about the cell, read without parsing its id
    assert keys["scenario"] == "my/odd/name" and keys["problem"] == scenario.id
    assert keys["role"] == "main"  # a name does not make a validation cell
    assert (keys["period"], keys["duration"], keys["seed"]) == (0.001, 0.05, 0)


def test_role_is_an_explicit_key():
    document = with_change(("scenarios", 0, "role"), "theory")
    assert matrix.parse(document).scenarios[0].role == "theory"
    with pytest.raises(
        ConfigError,
        match=r"scenarios\[0\]\.role: unknown role 'thoery' \(did you mean 'theory'\?\)",
    ):
        matrix.parse(with_change(("scenarios", 0, "role"), "thoery"))
    a, b = matrix.parse(BASE), matrix.parse(document)
    assert a.hash != b.hash  # the role is part of what a run is


def test_hash_depends_on_content():
    a = matrix.parse(BASE)
    b = matrix.parse(with_change(("settings", "duration"), 0.06))
    assert a.hash == matrix.parse(copy.deepcopy(BASE)).hash and a.hash != b.hash


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("settings", "perod"), 0.001, "settings.perod: unknown key (did you mean 'period'?)"),
        (("scenarios", 0, "robot"), "jaco", "unknown robot 'jaco' (did you mean 'jaco2'?)"),
        (("scenarios", 0, "path"), 3, "scenarios[0].path: is required"),
        (("scenarios", 0, "scheme"), "hybrid", "unknown scheme 'hybrid'"),
        (("settings", "period"), -0.001, "settings.period: must be > 0 s"),
        (("settings", "period"), 0.5, "period 0.5 s is longer than the duration 0.05 s"),
        (("settings", "duration"), "8", "settings.duration: must be a number, got str"),
        (("settings", "duration"), float("nan"), "must be finite"),
        (("settings", "record_every"), 0, "record_every: must be >= 1"),
        (("scenarios", 0, "q0"), [0.0, 1.0], "q0: must be 6 finite joint angles"),
        (("scenarios", 0, "gains"), {"kappa": -1.0}, "kappa must be finite and >= 0"),
        (("scenarios", 0, "noises"), [{"kind": "pink"}], "unknown noise 'pink'"),
        (("scenarios", 0, "noises"), [{"kind": "harmonic", "channel": "torque"}], "valid channels"),
        (("scenarios", 0, "modes"), ["open-loop"], "unknown mode 'open-loop'"),
        (
            ("scenarios", 0, "noises"),
            [{"kind": "constant", "vector": [1.0, 2.0]}],
            "noises[0].vector: must have 9 entries on the rate channel",
        ),
        (
            ("scenarios", 0, "noises"),
            [{"kind": "harmonic", "vector": [1.0] * 9}],
            "takes no vector",
        ),
        (("scenarios", 0, "noises"), [{"kind": "constant", "vector": ["a"] * 9}], "finite numbers"),
        (("solvers", 1, "name"), "ie-rnm", "unknown solver 'ie-rnm'"),
        (("solvers", 1, "params"), {"nu1": float("inf")}, "solvers[1].params.nu1: must be finite"),
        (("solvers", 1, "params"), {"nu1": -5.0}, "nu1 must be a number > 0"),
        (("solvers", 1, "y0"), "zero", "y0: must be 'exact' or absent"),
        (("solvers",), [{"name": "exact"}, {"name": "exact"}], "label 'exact' is used twice"),
        (("scenarios",), [], "the matrix has no scenario"),
    ],
)
def test_validation_errors(path, value, message):
    with pytest.raises(ConfigError) as info:
        matrix.parse(with_change(path, value), "m.toml")
    assert message in str(info.value)
    assert all(line.startswith("m.toml: ") for line in str(info.value).splitlines())


def test_custom_noise_vector_runs_through():
    document = with_change(
        ("scenarios", 0, "noises"),
        [{"kind": "constant", "vector": [0.5] * 9}, {"kind": "constant"}],
    )
    loaded = matrix.parse(document)
    assert len({s.id for s in loaded.scenarios}) == 2
    assert loaded.scenarios[0].noise_vector == (0.5,) * 9


def test_hybrid_torque_gain_out_of_range():
    document = with_change(("scenarios", 0), {
        "scheme": "hybrid-torque", "robot": "jaco2-exp2", "path": "butterfly", "gains": {"mu": 1.5},
    })  # fmt: skip
    with pytest.raises(ConfigError, match=r"mu must be in \[0, 1.0\]"):
        matrix.parse(document)


def test_all_problems_are_reported_at_once():
    document = with_change(("settings", "perod"), 1.0)
    document["scenarios"][0]["robot"] = "jaco9"
    document["solvers"][1]["name"] = "foo"
    with pytest.raises(ConfigError) as info:
        matrix.parse(document, "m.toml")
    assert len(str(info.value).splitlines()) == 3


def test_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed")
    with pytest.raises(ConfigError, match="not valid TOML"):
        matrix.load(bad)
    with pytest.raises(
        ConfigError,
        match="not found: give a TOML file or one of: full, limits, montecarlo, paper, quick, seeds",
    ):
        matrix.load(tmp_path / "missing.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match=r"not a text file|not valid TOML"):
        matrix.load(binary)
    good = tmp_path / "good.toml"
    good.write_text((matrix.MATRIX_DIR / "quick.toml").read_text())
    assert matrix.load(good).name == tomllib.loads(good.read_text())["name"] == "quick"


def test_select_filters_and_overrides():
    quick = matrix.load("quick")
    sub = quick.select(solvers=["exact", "osqp"], modes=["lockstep"], duration=0.1)
    assert {s.label for s in sub.solvers} == {"exact", "osqp"}
    assert {s.mode for s in sub.scenarios} == {"lockstep"}
    assert all(s.duration == 0.1 for s in sub.scenarios) and sub.hash != quick.hash
    with pytest.raises(
        ConfigError, match="--solvers: 'osq' is not in this matrix \\(did you mean 'osqp'\\?\\)"
    ):
        quick.select(solvers=["osq"])
    with pytest.raises(ConfigError, match=r"--period/--duration: period 0\.5 s is longer"):
        quick.select(period=0.5)


def test_limits_key():
    """Limits are optional (absent: the matrix's hash is as before the key existed),
    true for the robot's own, or a table of scales, arrays and the gain."""
    assert matrix.parse(BASE).scenarios[0].limits is None
    assert "limits" not in matrix.parse(BASE).to_dict()["scenarios"][0]
    for value, message in (
        ({"velocty": 0.5}, "limits.velocty: unknown key (did you mean 'velocity'?)"),
        ({"velocity": -1.0}, "limits.velocity: must be > 0"),
        ({"q_min": "low"}, "limits.q_min: must be an array of numbers"),
        ({"relax": 0.0}, "limits.relax: must be > 0"),
        ({"relax": "yes"}, "limits.relax: must be a number"),
        ("yes", "limits: must be true or a table of"),
    ):
        with pytest.raises(ConfigError) as info:
            matrix.parse(with_change(("scenarios", 0, "limits"), value), "m.toml")
        assert message in str(info.value)


def test_relaxed_limits_reach_the_scheme():
    """``relax`` in a scenario's limits: the relaxed variant's weight, in the scheme's
    parameters and the step's size (the slacks)."""
    from bench.assembly import build

    parsed = matrix.parse(with_change(("scenarios", 0, "limits"), {"velocity": 0.3, "relax": 1e4}))
    problem = build(parsed.scenarios[0])
    assert problem.scheme.relax == 1e4 and problem.scheme.params()["relax"] == 1e4
    assert problem.scheme.n == problem.robot.n + 3


def test_the_description_is_not_part_of_the_hash():
    """Rewording a matrix's description keeps its runs resumable; any setting does not."""
    document = tomllib.loads((matrix.MATRIX_DIR / "quick.toml").read_text())
    reworded = {**document, "description": "the same cells, said otherwise"}
    assert matrix.parse(reworded).hash == matrix.parse(document).hash
    changed = {**document, "settings": {**document.get("settings", {}), "duration": 0.5}}
    assert matrix.parse(changed).hash != matrix.parse(document).hash
