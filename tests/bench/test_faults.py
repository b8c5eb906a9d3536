"""Faults during a run: failing, hanging and killing solvers, singular steps, a full
disk, Ctrl-C; and a solver's failures outside its solve call (reset, prepare, sys.exit,
a KeyboardInterrupt of its own, a result of the wrong type). Each is recorded as data
(or a clear error); the other cells go on. Signals from outside: test_signals.py."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench import matrix, run_matrix, schema, store
from problems.errors import ConfigError
from tests.bench import faulty
from tests.bench.helpers import assert_tables_equal, sigint_default_in_child

ROOT = Path(__file__).parents[2]


@pytest.fixture(autouse=True, scope="module")
def fault_injectors():
    faulty.install()
    yield
    faulty.uninstall()


def document(solver_names, modes=("closed-loop", "lockstep"), **settings):
    return {
        "name": "faults",
        "settings": {"duration": 0.05, "warmup_steps": 0, "record_every": 1, **settings},
        "scenarios": [{"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish", "modes": list(modes),
                       "noises": [{"kind": "none"}]}],
        "solvers": [{"name": n} for n in solver_names],
    }  # fmt: skip


def by_cell(summary):
    return {row["solver"] + "/" + row["mode"]: row for _, row in summary.iterrows()}


def test_failing_solvers_are_recorded_and_the_run_goes_on(tmp_path):
    names = ["test:raises", "test:none", "test:shape", "test:nan", "exact"]
    report = run_matrix.run(
        matrix.parse(document(names)), tmp_path / "run", executor="serial", progress=None
    )
    assert report.complete
    rows = by_cell(report.summary)
    expected = {
        "test:raises": ("failed", "backend exploded"),
        "test:none": ("failed", "returned no result"),
        "test:shape": ("failed", "wrong shapes"),
        "test:nan": ("diverged", "non-finite"),
    }
    for name, (status, message) in expected.items():
        closed, lock = rows[f"{name}/closed-loop"], rows[f"{name}/lockstep"]
        assert closed["status"] == lock["status"] == status, name
        assert message in closed["message"] and message in lock["message"]
        assert closed["steps"] < 51  # the robot cannot be driven past a failed step
        assert lock["steps"] == 51 and lock["failures"] > 0  # lockstep data do not depend on it
    assert rows["exact/closed-loop"]["status"] == rows["exact/lockstep"]["status"] == "ok"
    steps = store.load_steps(report.directory, store.RunDirectory(report.directory).read_meta())
    failed = steps[(steps["solver"] == "test:raises") & (steps["status"] != "ok")]
    assert len(failed) and failed["x_err"].isna().all()  # no number is written for a failed step


def test_a_hanging_solver_times_out(tmp_path):
    doc = document(["test:hang", "exact"], step_timeout=0.2, cell_timeout=1.0)
    start = time.perf_counter()
    report = run_matrix.run(matrix.parse(doc), tmp_path / "run", executor="serial", progress=None)
    assert time.perf_counter() - start < 15  # 30 s per hanging solve without the limits
    rows = by_cell(report.summary)
    assert rows["test:hang/closed-loop"]["status"] == "timeout"
    assert "step_timeout = 0.2 s" in rows["test:hang/closed-loop"]["message"]
    assert rows["test:hang/lockstep"]["status"] == "timeout"
    assert rows["exact/closed-loop"]["status"] == "ok"


#: The solvers failing outside their solve call: the message of their failed cells, and
#: the steps of each cell (closed-loop, lockstep) in a 21-step task failing from t = 0.01 s
#: (a failed reset ends a cell at its first step; a lockstep cell goes on past a failure).
OUTSIDE_SOLVE = {
    "test:exit": ("solve() raised SystemExit: 3", 11, 21),
    "test:exit-reset": ("reset() raised SystemExit: 3", 1, 1),
    "test:exit-prepare": ("prepare() raised SystemExit: 3", 11, 21),
    "test:interrupt": ("solve() raised KeyboardInterrupt", 11, 21),
    "test:reset": ("reset() raised RuntimeError: reset exploded", 1, 1),
    "test:prepare": ("prepare() raised RuntimeError: prepare exploded", 11, 21),
    "test:type": ("test:type: solve() returned tuple, not a solvers.base.Result", 1, 21),
}


def check_outside_solve(report, names) -> None:
    """Each of ``names`` (OUTSIDE_SOLVE) failed with its message, exact did not."""
    assert report.complete and not report.lost
    rows = by_cell(report.summary)
    for name in names:
        message, *steps = OUTSIDE_SOLVE[name]
        for mode, count in zip(("closed-loop", "lockstep"), steps, strict=True):
            row = rows[f"{name}/{mode}"]
            assert row["status"] == "failed" and message in row["message"], (name, mode)
            assert row["steps"] == count, (name, mode)
    assert rows["exact/closed-loop"]["status"] == rows["exact/lockstep"]["status"] == "ok"
    steps = store.load_steps(report.directory, store.RunDirectory(report.directory).read_meta())
    failed = steps[steps["status"] == "failed"]
    # no solve time where solve did not run
    assert failed["solve_s"][failed["message"].str.startswith(("reset", "prepare"))].isna().all()


@pytest.mark.parametrize("name", sorted(OUTSIDE_SOLVE))
def test_a_failure_outside_solve_is_the_cells_own(tmp_path, name):
    """Before: sys.exit ended the run, a KeyboardInterrupt was taken for the user's, and
    the others lost their job for good (--resume lost it again)."""
    faults = matrix.parse(document([name, "exact"], duration=0.02, record_every=5))
    report = run_matrix.run(faults, tmp_path / "run", executor="serial", progress=None)
    check_outside_solve(report, [name])
    resumed = run_matrix.run(
        faults, tmp_path / "run", executor="serial", resume=True, progress=None
    )
    assert resumed.complete and not resumed.ran and len(resumed.skipped) == len(faults.cells)


def test_failures_outside_solve_in_workers_are_the_cells_own(tmp_path, monkeypatch):
    """Before: a worker's sys.exit ended the whole run silently (exit status 3), its
    KeyboardInterrupt was reported as the user's."""
    monkeypatch.setenv("NDQP_PLUGINS", "tests.bench.faulty")  # for the spawned workers
    monkeypatch.chdir(ROOT)
    faults = matrix.parse(document([*OUTSIDE_SOLVE, "exact"], duration=0.02, record_every=5))
    report = run_matrix.run(faults, tmp_path / "run", executor="process", jobs=2, progress=None)
    check_outside_solve(report, OUTSIDE_SOLVE)
    resumed = run_matrix.run(
        faults, tmp_path / "run", executor="process", jobs=2, resume=True, progress=None
    )
    assert resumed.complete and not resumed.ran and len(resumed.skipped) == len(faults.cells)


def test_a_hanging_prepare_times_out(tmp_path):
    """step_timeout covers prepare too (before: only solve, 5 s a step here)."""
    doc = document(["test:hang-prepare", "exact"], step_timeout=0.2, cell_timeout=1.0)
    start = time.perf_counter()
    report = run_matrix.run(matrix.parse(doc), tmp_path / "run", executor="serial", progress=None)
    assert time.perf_counter() - start < 5
    rows = by_cell(report.summary)
    for mode in ("closed-loop", "lockstep"):
        row = rows[f"test:hang-prepare/{mode}"]
        assert row["status"] == "timeout", mode
        assert "prepare() ran past step_timeout = 0.2 s" in row["message"]
    assert rows["exact/closed-loop"]["status"] == "ok"


def test_a_killed_worker_loses_only_its_cell_and_resume_completes_it(tmp_path, monkeypatch):
    monkeypatch.setenv("NDQP_PLUGINS", "tests.bench.faulty")  # for the spawned workers
    monkeypatch.chdir(ROOT)
    killing = matrix.parse(document(["exact", "test:kill", "ie-rnn"], modes=("closed-loop",)))
    report = run_matrix.run(killing, tmp_path / "run", executor="process", jobs=2, progress=None)
    assert set(report.lost) == {c.id for c in killing.cells if c.solver.label == "test:kill"}
    assert len(report.ran) == 2 and not report.complete
    assert not store.RunDirectory(report.directory).read_meta()["complete"]
    monkeypatch.setenv("NDQP_TEST_NO_KILL", "1")
    resumed = run_matrix.run(
        killing, tmp_path / "run", executor="process", jobs=2, resume=True, progress=None
    )
    assert resumed.complete and len(resumed.ran) == 1
    fresh = run_matrix.run(killing, tmp_path / "fresh", executor="process", jobs=2, progress=None)
    assert_tables_equal(resumed.summary, fresh.summary, schema.SUMMARY_COLUMNS)
    assert_tables_equal(resumed.steps, fresh.steps, schema.STEP_COLUMNS)


def test_singular_steps_are_recorded_not_fatal(tmp_path):
    # A fully stretched chain: J loses rank at the start pose.
    doc = document(["exact", "ie-rnn", "osqp"])
    doc["scenarios"][0].update(robot="chain-12", path="circle", q0=[0.0] * 12)
    report = run_matrix.run(matrix.parse(doc), tmp_path / "run", executor="serial", progress=None)
    meta = store.RunDirectory(report.directory).read_meta()
    steps = store.load_steps(report.directory, meta)
    first = steps[steps["step"] == 0]
    assert (first["cond_j"] > 1e8).all()  # the conditioning is in the table
    cells = by_cell(report.summary)
    for mode in ("closed-loop", "lockstep"):
        assert cells[f"exact/{mode}"]["status"] == "failed"
        assert "J is rank deficient" in cells[f"exact/{mode}"]["message"]
        assert cells[f"ie-rnn/{mode}"]["status"] == "failed"  # its KKT matrix is singular
        assert "singular" in cells[f"ie-rnn/{mode}"]["message"]
    assert cells["osqp/closed-loop"]["status"] == "failed"  # it cannot drive the arm on
    # the lockstep reference stops at the singular step: one step for every solver
    assert {cells[f"{name}/lockstep"]["steps"] for name in ("exact", "ie-rnn", "osqp")} == {1}
    assert report.complete


def test_a_full_disk_is_a_clear_error_and_leaves_nothing_half_written(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(store.os, "fsync", full)
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match=r"cannot write .*meta\.json: No space left on device"):
        run_matrix.run(matrix.parse(document(["exact"])), out, executor="serial", progress=None)
    leftovers = [p.name for p in out.rglob("*")] if out.exists() else []
    assert not [name for name in leftovers if name.endswith(".tmp") or name.endswith(".parquet")]


def test_ctrl_c_keeps_finished_cells_and_says_how_to_resume(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "bench.cli", "run", "quick", "--out", str(out), "--executor", "serial",
               "--quiet", "--no-report"]  # fmt: skip
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=sigint_default_in_child,
    )  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "shards").glob("*.summary.parquet"))) < 3:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    kept = list((out / "shards").glob("*.summary.parquet"))
    assert 3 <= len(kept) < 70
    assert not list(out.rglob("*.tmp"))
    finished = subprocess.run(
        [*command, "--resume"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert finished.returncode == 0 and f"{70 - len(kept)} run now" in finished.stdout


def test_a_path_that_crosses_a_singular_pose(tmp_path):
    """The 12-joint chain (1 m long, tip 0.957 m out) asked to follow a 5 cm Lissajous
    figure that leaves its reach: J loses rank on the way; every step is recorded with
    its status and the conditioning of J, and nothing crashes."""
    doc = document(["exact", "ie-rnn"], duration=2.0, record_every=1)
    doc["scenarios"][0].update(robot="chain-12", path="lissajous")
    report = run_matrix.run(matrix.parse(doc), tmp_path / "run", executor="serial", progress=None)
    meta = store.RunDirectory(report.directory).read_meta()
    steps = store.load_steps(report.directory, meta)
    lock = steps[(steps["mode"] == "lockstep") & (steps["solver"] == "exact")]
    assert (
        lock["cond_j"].iloc[0] < 1e3 < lock["cond_j"].max()
    )  # well conditioned at first, then not
    cells = by_cell(report.summary)
    assert report.complete and cells["exact/lockstep"]["status"] == "ok"
    assert cells["exact/closed-loop"]["status"] == "ok"
    # near the singularity the neural dynamics in lockstep lose the moving solution
    assert cells["ie-rnn/lockstep"]["status"] == "diverged"
    assert "||E||" in cells["ie-rnn/lockstep"]["message"]
