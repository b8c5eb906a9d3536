"""Signals from outside a run: SIGTERM and SIGINT sent to the parent only (a supervisor,
``kill``, ``timeout -s INT``), and a second Ctrl-C while it stops. The run stops at once
(not after the cells in flight), keeps every finished cell, says how to resume and
leaves no process behind, whether its workers are pool processes or it runs serially.

The cells: three fast ones and slow ones (``test:slow``, 0.2 s a step, 10 s a cell) in
flight when the signal comes; the 143 of SIGTERM and its resume hint come from the CLI
(``bench.interrupts.Terminated`` caught there).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.bench.helpers import descendants, signals_default_in_child, still_running

ROOT = Path(__file__).resolve().parents[2]

MATRIX = """
name = "signals"
[settings]
duration = 0.05
record_every = 5
warmup_steps = 0

[[scenarios]]
scheme = "repetitive-motion"
robot = "jaco2"
path = "starfish"
path_size = 0.01
modes = {modes}
noises = [{{ kind = "none" }}]

[[solvers]]
name = "exact"
[[solvers]]
name = "ie-rnn"
[[solvers]]
name = "z-rnn"
[[solvers]]
name = "test:slow"
"""
#: Fast cells that finish before the signal is sent.
FAST = 3
#: How soon a stopped run must have exited [s] (the target is 2 s; a loaded CI machine
#: gets some slack) and a run left alone would take at least (a slow cell) [s].
PROMPT_S, SLOW_S = 5.0, 10.0


class Run:
    """A ``ndqp run`` child process of the signals matrix, in a session of its own."""

    def __init__(self, tmp_path: Path, executor: str) -> None:
        # serial: closed-loop cells only, so that the fast ones finish first (the longest
        # job, the lockstep one, would run first); process: the lockstep job holds one
        # worker, the slow closed-loop cell the other.
        modes = '["closed-loop"]' if executor == "serial" else '["closed-loop", "lockstep"]'
        (tmp_path / "signals.toml").write_text(MATRIX.format(modes=modes), encoding="utf-8")
        self.out = tmp_path / "run"
        env = {**os.environ, "NDQP_PLUGINS": "tests.bench.faulty", "PYTHONPATH": str(ROOT)}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "bench.cli", "run", str(tmp_path / "signals.toml"), "--out",
             str(self.out), "--executor", executor, "--jobs", "2", "--quiet", "--no-report"],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=signals_default_in_child, start_new_session=True,
        )  # fmt: skip
        self.children: list[int] = []
        self.stop_s = float("nan")

    def shards(self) -> list[Path]:
        return list((self.out / "shards").glob("*.summary.parquet"))

    def wait_for_fast_cells(self, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.shards()) < FAST:
            assert self.process.poll() is None, self.process.communicate()[1][-3000:]
            assert time.monotonic() < deadline, "the fast cells did not finish"
            time.sleep(0.05)
        self.children = descendants(self.process.pid)

    def signal(self, *signums: int, gap: float = 0.1) -> tuple[int, str]:
        """Send ``signums`` to the parent alone (``gap`` s apart); its exit status and
        stderr."""
        start = time.monotonic()
        for k, signum in enumerate(signums):
            if k:
                time.sleep(gap)
            self.process.send_signal(signum)
        try:
            _, stderr = self.process.communicate(timeout=SLOW_S * 3)
        finally:
            self.stop_s = time.monotonic() - start
        return self.process.returncode, stderr

    def kill(self) -> None:
        """Whatever is left, at the end of a test (even a failed one)."""
        for pid in [self.process.pid, *self.children]:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self.process.communicate()

    def meta(self) -> dict:
        return json.loads((self.out / "meta.json").read_text(encoding="utf-8"))


@pytest.fixture
def started(tmp_path, request):
    run = Run(tmp_path, request.param)
    yield run
    run.kill()


def check_stopped(run: Run, status: int, stderr: str) -> None:
    """At once, nothing left running, the finished cells kept, how to resume said."""
    assert run.stop_s < PROMPT_S, f"stopped after {run.stop_s:.1f} s; stderr: {stderr[-2000:]}"
    print(f"stopped in {run.stop_s:.2f} s")  # shown with -s: the target is 2 s
    assert not still_running(run.children), "processes left behind"
    assert len(run.shards()) == FAST  # and the cells in flight not half-written
    assert not list(run.out.rglob("*.tmp"))
    assert "Traceback" not in stderr, stderr[-3000:]
    assert "--resume" in stderr, stderr[-3000:]
    assert run.meta()["complete"] is False and run.meta().get("elapsed_s")


@pytest.mark.parametrize("started", ["process"], indirect=True)
def test_sigint_to_the_parent_only_stops_the_workers_at_once(started):
    """Before: 'interrupted' printed, then the parent waited for the cells in flight."""
    started.wait_for_fast_cells()
    assert len(started.children) >= 2  # the pool's workers
    status, stderr = started.signal(signal.SIGINT)
    assert status == 130, stderr[-3000:]
    check_stopped(started, status, stderr)


@pytest.mark.parametrize("started", ["process"], indirect=True)
def test_a_second_ctrl_c_while_stopping_neither_tracebacks_nor_hangs(started):
    """Before: a traceback, and the wait for the cells in flight went on.

    The exit status needs the CLI's wiring: bench.interrupts.ignore_interrupts() once
    interrupted, else a Ctrl-C during the interpreter's exit (which puts SIGINT back to
    its default) kills the process by SIGINT (a shell shows 130 too, Python -2)."""
    started.wait_for_fast_cells()
    status, stderr = started.signal(signal.SIGINT, signal.SIGINT, gap=0.05)
    assert status == 130, stderr[-3000:]  # CLI wiring
    check_stopped(started, status, stderr)


@pytest.mark.parametrize("started", ["process"], indirect=True)
def test_sigterm_stops_the_workers_with_the_parent(started):
    """Before: the parent died at once and its workers ran on, orphaned.

    Needs the CLI's wiring for the exit status and the hint (bench.cli: SIGTERM raises
    bench.interrupts.Terminated, caught as KeyboardInterrupt is, exit 143)."""
    started.wait_for_fast_cells()
    status, stderr = started.signal(signal.SIGTERM)
    assert not still_running(started.children), "workers left behind"
    assert status == 143, stderr[-3000:]  # CLI wiring
    check_stopped(started, status, stderr)


@pytest.mark.parametrize("started", ["process"], indirect=True)
def test_workers_die_with_a_parent_killed_outright(started):
    """SIGKILL leaves the parent no say: the workers go by PR_SET_PDEATHSIG (before: they
    ran their cells on, orphaned). The finished cells are kept all the same."""
    started.wait_for_fast_cells()
    status, _ = started.signal(signal.SIGKILL)
    assert status == -signal.SIGKILL
    assert not still_running(started.children), "workers left behind"
    assert started.stop_s < PROMPT_S and len(started.shards()) == FAST


@pytest.mark.parametrize("started", ["serial"], indirect=True)
def test_sigterm_stops_a_serial_run_between_two_steps(started):
    """Needs the CLI's wiring, as above: before it, SIGTERM killed the run outright."""
    started.wait_for_fast_cells()
    status, stderr = started.signal(signal.SIGTERM)
    assert status == 143, stderr[-3000:]  # CLI wiring
    check_stopped(started, status, stderr)


@pytest.mark.parametrize("started", ["serial"], indirect=True)
def test_sigint_stops_a_serial_run_between_two_steps(started):
    started.wait_for_fast_cells()
    status, stderr = started.signal(signal.SIGINT)
    assert status == 130, stderr[-3000:]
    check_stopped(started, status, stderr)
