"""Validation before anything runs (issue 17): parameter types and names with their key
path, runaway work refused with its numbers, and values that pass a check only to fail
every cell (a timer limit, a file name, a step count) rejected when the matrix loads."""

from __future__ import annotations

import copy
import json
import signal
import tracemalloc
from dataclasses import replace
from pathlib import Path

import pytest

import solvers
from bench import matrix
from bench.cli import main
from problems import noise, paths, robots, schemes
from problems.errors import ConfigError
from tests.bench.test_matrix import BASE, with_change

ROOT = Path(__file__).resolve().parents[2]


def problems_of(document: dict) -> list[str]:
    """The error lines of a document that must not parse (without the file name)."""
    with pytest.raises(ConfigError) as info:
        matrix.parse(document, "m.toml")
    lines = str(info.value).splitlines()
    assert all(line.startswith("m.toml: ") for line in lines)
    return [line.removeprefix("m.toml: ") for line in lines]


# -- types and names of gains and solver parameters -----------------------------------


@pytest.mark.parametrize(
    ("path", "value", "line"),
    [
        (("scenarios", 0, "gains"), {"kappa": "6"}, "scenarios[0].gains.kappa: must be a number, got str '6'"),
        (("scenarios", 0, "gains"), {"kappa": True}, "scenarios[0].gains.kappa: must be a number, got bool True"),
        (("scenarios", 0, "gains"), {"drift_rate": 1},
         "scenarios[0].gains.drift_rate: must be true or false, got int 1"),
        (("solvers", 1, "params"), {"xi": "abc"}, "solvers[1].params.xi: must be a number, got str 'abc'"),
        (("solvers", 1, "params"), {"nu1": [True]}, "solvers[1].params.nu1: must be a number, got bool True"),
        (("solvers", 1, "params"), {"activation": 3}, "solvers[1].params.activation: must be a string, got int 3"),
        (("scenarios", 0, "gains"), {"kapa": 6.0},
         "scenarios[0].gains.kapa: scheme 'repetitive-motion': unknown parameter 'kapa' (did you mean 'kappa'?); "
         "valid parameters: drift_rate, feedback, kappa, limit_gain, q_ref, relax"),
        (("solvers", 1, "params"), {"nu11": 1.0},
         "solvers[1].params.nu11: solver 'ie-rnn': unknown parameter 'nu11' (did you mean 'nu1'?)"),
        (("scenarios", 0, "gains"), {"robot": "panda"},
         "scenarios[0].gains.robot: is not a gain: the scenario's `robot` sets it"),
    ],
)  # fmt: skip
def test_a_parameter_of_the_wrong_type_or_name_is_one_line_with_its_key_path(path, value, line):
    lines = problems_of(with_change(path, value))
    assert len(lines) == 1 and lines[0].startswith(line), lines


def test_the_constructors_check_the_types_they_declare():
    robot = robots.load("jaco2")
    with pytest.raises(ConfigError, match="kappa must be a number, got str '6'"):
        schemes.load("repetitive-motion", robot, paths.load("circle"), kappa="6")
    with pytest.raises(ConfigError, match="xi must be a number, got str 'abc'"):
        solvers.load("ie-rnn", xi="abc")  # was a ValueError from float()
    with pytest.raises(ConfigError, match="seed must be a number, got bool True"):
        noise.load("random-uniform", seed=True)
    assert solvers.load("ie-rnn", nu1=500, p=3).nu1 == 500  # an int is a number


def test_a_plugin_gets_the_checks_of_its_own_declarations(monkeypatch):
    from solvers.exact import ExactKKT

    monkeypatch.setattr(solvers, "_INFO", dict(solvers._INFO))
    monkeypatch.setattr(solvers, "_FACTORIES", dict(solvers._FACTORIES))

    def plugin(gain: float = 1.0, mode: str = "fast", verbose=False):
        return ExactKKT()

    solvers.register("my-plugin", plugin, "conventional-cold")
    document = with_change(
        ("solvers",), [{"name": "my-plugin", "params": {"gain": "1", "verbose": 1}}]
    )
    assert problems_of(document) == [
        "solvers[0].params.gain: must be a number, got str '1'",
        "solvers[0].params.verbose: must be true or false, got int 1",
    ]
    document["solvers"][0]["params"] = {"gian": 1.0}
    assert "did you mean 'gain'?" in problems_of(document)[0]


@pytest.mark.parametrize(
    ("path", "value", "line"),
    [
        (("scenarios", 0, "noises"), [{"kind": "harmonik"}],
         "scenarios[0].noises[0].kind: unknown noise 'harmonik' (did you mean 'harmonic'?); valid kinds: constant,"),
        (("scenarios", 0, "noises"), [{"kind": "harmonic", "channel": "rat"}],
         "scenarios[0].noises[0].channel: unknown channel 'rat' (did you mean 'rate'?); valid channels: rate, "
         "value, state"),
        (("solvers", 1, "name"), "ie-rn",
         "solvers[1].name: unknown solver 'ie-rn' (did you mean 'ie-rnn'?); valid names: "),
        (("solvers", 1, "params"), {"activation": "power-sigmoyd"},
         "solvers[1]: unknown activation 'power-sigmoyd' (did you mean 'power-sigmoid'?); valid activations: "),
    ],
)  # fmt: skip
def test_unknown_names_say_did_you_mean(path, value, line):
    lines = problems_of(with_change(path, value))
    assert len(lines) == 1 and lines[0].startswith(line), lines


def test_the_registries_suggest_too():
    for call, hint in (
        (lambda: noise.load("harmonic", channel="valeu"), "(did you mean 'value'?)"),
        (lambda: noise.load("linaer"), "(did you mean 'linear'?)"),
        (lambda: robots.load("jaco"), "(did you mean 'jaco2'?)"),
        (lambda: solvers.load("osqq"), "(did you mean 'osqp'?)"),
        (lambda: solvers.load("ie-rnn", integrator="rk5"), "(did you mean 'rk4'?)"),
    ):
        with pytest.raises(ConfigError) as info:
            call()
        assert hint in str(info.value)


# -- runaway work ---------------------------------------------------------------------


def test_runaway_work_is_refused_with_its_numbers():
    from bench.workload_guard import WorkloadTooLarge, check_workload, guard

    quick = matrix.load("quick")
    huge = quick.select(period=1e-9)
    (line,) = check_workload(huge, 2, memory=16e9)
    assert line.startswith("the matrix asks for 2.1e+10 steps in 70 cells")
    assert "(the longest 3e+08 steps: 0.3 s at period 1e-09 s)" in line and " GB of memory" in line
    assert "more than 1e+08 steps in all, 1e+07 steps in a cell, 2.0 GB for a job" in line
    assert line.endswith("refusing: pass --yes to run it anyway")
    with pytest.raises(WorkloadTooLarge) as info:
        guard(huge, 2)
    assert isinstance(info.value, ConfigError) and str(info.value) == check_workload(huge, 2)[0]
    guard(huge, 2, confirmed=True)  # --yes
    # a long cell is refused for its memory alone, well before 1e7 steps
    (line,) = check_workload(quick.select(period=1e-6), 1, memory=1e12)
    assert line.endswith(
        "that is more than 2.0 GB for a job; refusing: pass --yes to run it anyway"
    )
    # and a matrix within the other limits, for the machine's memory
    (line,) = check_workload(quick, 2, memory=0.5e9)
    assert "that is more than 0.4 GB at once (80% of this machine's memory)" in line


@pytest.mark.parametrize("name", matrix.shipped_names())
def test_the_shipped_matrices_are_not_runaway_work(name):
    from bench.workload_guard import check_workload

    assert check_workload(matrix.load(name), 2, memory=8e9) == []


def test_the_memory_estimate_bounds_a_real_job():
    """The per-step estimate against the Python allocations of a 2 001-step job (the
    calibration of bench.workload_guard, measured by RSS, is about 1.3 times this)."""
    from bench.executors import execute
    from bench.workload_guard import job_bytes

    parsed = matrix.parse(with_change(("settings", "duration"), 0.01))
    job = next(j for j in parsed.jobs() if j.solvers[0].name == "ie-rnn")
    execute(job, parsed.hash)  # imports and compiled kernels out of the measure
    big = replace(job, scenario=replace(job.scenario, duration=2.0, warmup_steps=0))
    tracemalloc.start()
    try:
        execute(big, parsed.hash)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < job_bytes(big) < 3 * peak


def test_jobs_are_capped_to_the_usable_cores():
    import os

    from bench.workload_guard import cap_jobs, usable_cores

    assert 1 <= usable_cores() <= (os.cpu_count() or 1)
    assert cap_jobs(2, cores=4) == (2, None)
    jobs, warning = cap_jobs(8, cores=2)
    assert jobs == 2 and warning.startswith(
        "--jobs 8 is more than the 2 core(s) this process may use"
    )
    assert cap_jobs(usable_cores())[1] is None


# -- values that would fail every cell ------------------------------------------------


@pytest.mark.parametrize("key", ["step_timeout", "cell_timeout"])
def test_a_time_limit_the_timer_cannot_take_is_rejected(key):
    assert problems_of(with_change(("settings", key), 1e300)) == [
        f"settings.{key}: must be at most 1e+06 s (11.6 days; 0: no limit), got 1e+300"
    ]
    assert problems_of(with_change(("scenarios", 0, key), 2e6)) == [
        f"scenarios[0].{key}: must be at most 1e+06 s (11.6 days; 0: no limit), got 2e+06"
    ]


def test_the_longest_time_limit_is_one_the_step_timer_takes():
    from bench.config_errors import MAX_TIMEOUT

    previous = signal.setitimer(signal.ITIMER_REAL, MAX_TIMEOUT)
    signal.setitimer(signal.ITIMER_REAL, *previous)
    with pytest.raises(OverflowError):  # what step_timeout = 1e300 did to every cell
        signal.setitimer(signal.ITIMER_REAL, 1e300)


def test_a_name_that_makes_a_too_long_shard_file_name_is_rejected(tmp_path):
    from bench.store import atomic_write_bytes, shard_name

    (line,) = problems_of(with_change(("scenarios", 0, "name"), "測" * 90))
    assert line.startswith("scenarios[0].name: makes shard file names of 281 bytes (cell '測測")
    assert line.endswith("longer than the 255 bytes a file system takes: use a shorter name, or fewer "
                         "characters outside ASCII")  # fmt: skip
    # the longest names that pass are written (two-byte characters, long ASCII names)
    for name in ("é" * 200, "a" * 300):
        cell = matrix.parse(with_change(("scenarios", 0, "name"), name)).cells[0]
        atomic_write_bytes(tmp_path / f"{shard_name(cell.id)}.summary.parquet", b"x")
    with pytest.raises(ConfigError, match="File name too long"):
        atomic_write_bytes(tmp_path / f"{'測' * 80}-0123456789.summary.parquet", b"x")


@pytest.mark.parametrize(
    ("settings", "line"),
    [
        ({"duration": 1e308}, "settings.duration: duration 1e+308 s at period 0.001 s makes over 1e308 steps, "
                              "beyond the 2^53 = 9.01e+15 a run can count"),
        ({"period": 1e-300}, "settings.duration: duration 0.05 s at period 1e-300 s makes 5e+298 steps"),
    ],
)  # fmt: skip
def test_a_step_count_no_run_can_count_is_rejected_at_load(settings, line):
    document = copy.deepcopy(BASE)
    document["settings"].update(settings)
    (found,) = problems_of(document)
    assert found.startswith(line)


@pytest.mark.parametrize(
    ("override", "line"),
    [
        ({"duration": 1e308}, "--period/--duration: duration 1e+308 s at period 0.00025 s makes over 1e308 "
                              "steps, beyond the 2^53 = 9.01e+15 a run can count (and 4 other timings)"),
        ({"period": 1e-300}, "--period/--duration: duration 8 s at period 1e-300 s makes 8e+300 steps"),
    ],
)  # fmt: skip
def test_overrides_that_make_too_many_steps_are_one_line(override, line):
    paper = matrix.load("paper")  # several periods: still one line
    with pytest.raises(ConfigError) as info:
        paper.select(**override)
    (found,) = str(info.value).splitlines()
    assert line in found


@pytest.mark.parametrize(
    ("change", "args"),
    [
        ((("scenarios", 0, "gains"), {"kappa": "6"}), []),
        ((("scenarios", 0, "gains"), {"kappa": True}), []),
        ((("solvers", 1, "params"), {"xi": "abc"}), []),
        ((("settings", "step_timeout"), 1e300), []),
        ((("scenarios", 0, "name"), "測" * 90), []),
        ((("scenarios", 0, "noises"), [{"kind": "harmonik"}]), []),
        (None, ["--duration", "1e308"]),
        (None, ["--period", "1e-300"]),
    ],
)
def test_the_probe_cases_are_one_line_exit_2_and_create_nothing(tmp_path, capsys, change, args):
    document = with_change(*change) if change else copy.deepcopy(BASE)
    source = tmp_path / "m.toml"
    source.write_text(_toml(document), encoding="utf-8")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as info:
        main(["run", str(source), "--out", str(out), "--executor", "serial", "--quiet", *args])
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("ndqp: error: "), err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]


def _toml(document: dict) -> str:
    """A small TOML writer for the test documents (tables of scalars, arrays, inline tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return json.dumps(v, ensure_ascii=False) if isinstance(v, str) else repr(v)

    lines = [f"name = {value(document['name'])}", "[settings]"]
    lines += [f"{k} = {value(v)}" for k, v in document["settings"].items()]
    for group in ("scenarios", "solvers"):
        for table in document[group]:
            lines.append(f"[[{group}]]")
            lines += [f"{k} = {value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


# -- resume: the fields that change the hash ------------------------------------------


def test_hash_difference_names_the_fields_that_differ():
    meta = json.loads((ROOT / "results" / "latest" / "meta.json").read_text(encoding="utf-8"))
    recorded, paper = meta["matrix"], matrix.load("paper")
    assert paper.hash == meta["matrix_hash"] and matrix.hash_difference(recorded, paper) == []
    assert matrix.hash_difference(recorded, paper.select(duration=0.1)) == [
        f"scenarios.duration: 8.0 -> 0.1 (all {len(paper.scenarios)} scenarios)"
    ]
    older = copy.deepcopy(recorded)
    older["description"] = "the old text"
    next(s for s in older["solvers"] if s["label"] == "ie-rnn")["params"]["nu1"] = 100.0
    older["scenarios"][0]["gains"]["kappa"] = 5.0
    assert matrix.hash_difference(older, paper) == [
        'description: "the old text" -> "Repetitive Motion / starfish and Hyb...',
        f"scenarios.gains.kappa: 5.0 -> 6.0 (1 of {len(paper.scenarios)} scenarios)",
        "solvers['ie-rnn'].params.nu1: 100.0 -> 500.0",
    ]
    fewer = matrix.hash_difference(recorded, paper.select(solvers=["exact"]))
    assert fewer == [  # and the validation scenarios that run no exact solver
        "scenarios: 4 of the run's not in the matrix now (e.g. 'theory/repetitive-motion/constantx1-rate/lockstep')",
        "solvers: 10 of the run's not in the matrix now (e.g. 'ie-rnn')",
    ]
    assert matrix.hash_difference({}, paper) == []
