"""The timed solve's machinery (bench/interrupts.py): Ctrl-C and SIGTERM held over a
job's solves, the solver's own exceptions told from real signals, the step alarm."""

from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest

from bench.interrupts import HeldInterrupt, Terminated, handle_termination, timed_solve
from solvers.exact import ExactKKT
from tests.builders import random_step


def test_a_ctrl_c_during_a_solve_loop_is_delivered_between_solves(sigint_raises):
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with pytest.raises(KeyboardInterrupt), HeldInterrupt(interval=0.0) as held:
        signal.raise_signal(signal.SIGINT)  # held: pending, not raised here
        reached = True
        held.poll()  # delivered here
        reached = False
    assert reached and held.received == signal.SIGINT
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == previous  # mask restored
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler too


def test_a_ctrl_c_held_until_the_loop_ends_is_still_delivered(sigint_raises):
    with pytest.raises(KeyboardInterrupt):
        with HeldInterrupt(interval=3600.0) as held:
            signal.raise_signal(signal.SIGINT)
            held.poll()  # too early to look: still held
            still_running = True
    assert still_running


def test_a_ctrl_c_taken_by_another_thread_is_held_too(sigint_raises):
    """The kernel gives a process's signal to any thread that does not block it (a BLAS
    pool's, started before the hold); Python then raised KeyboardInterrupt in the main
    thread wherever it was, inside a solver's code (before: here, in the sleep)."""
    go, sent = threading.Event(), threading.Event()

    def blas_thread():  # started before the hold: SIGINT not blocked here
        go.wait()
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)
        sent.set()

    thread = threading.Thread(target=blas_thread)
    thread.start()
    reached = False
    with pytest.raises(KeyboardInterrupt), HeldInterrupt(interval=0.0) as held:
        go.set()
        sent.wait(5)
        thread.join()
        time.sleep(0.05)  # a solve: Python code and calls, where it used to be raised
        reached = True
        held.poll()
        reached = False
    assert reached


def test_sigterm_is_held_and_raised_as_terminated_between_solves():
    previous = signal.getsignal(signal.SIGTERM)
    reached = False
    with handle_termination():
        with pytest.raises(Terminated), HeldInterrupt(interval=0.0) as held:
            signal.raise_signal(signal.SIGTERM)  # held: pending
            reached = True
            held.poll()
            reached = False
    assert reached and held.received == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is previous


def test_a_second_signal_while_stopping_is_absorbed(sigint_raises):
    with pytest.raises(KeyboardInterrupt) as raised, HeldInterrupt(interval=0.0) as held:
        signal.raise_signal(signal.SIGINT)
        try:
            held.poll()
        finally:  # still inside the hold, stopping: one more Ctrl-C
            signal.raise_signal(signal.SIGINT)
    # the first KeyboardInterrupt alone (before: a second one raised over it), none pending
    assert raised.value.__context__ is None
    assert signal.SIGINT not in signal.sigpending()


class Raising(ExactKKT):
    """raises ``error`` from the named phase."""

    name, kind = "test:raising", "conventional-cold"

    def __init__(self, phase: str, error: BaseException) -> None:
        super().__init__()
        self.phase, self.error = phase, error

    def prepare(self, step):
        if self.phase == "prepare":
            raise self.error
        return None

    def _solve(self, step, h, prepared):
        if self.phase == "solve":
            raise self.error
        return super()._solve(step, h, prepared)


@pytest.mark.parametrize("phase", ["prepare", "solve"])
@pytest.mark.parametrize("error", [KeyboardInterrupt(), SystemExit(3), Terminated()])
def test_a_solvers_own_base_exception_is_its_failure(rng, phase, error, sigint_raises):
    step = random_step(rng)
    with HeldInterrupt():
        result, elapsed = timed_solve(Raising(phase, error), step, 1e-3)
    assert result.status == "failed" and result.message.startswith(f"{phase}() raised")
    assert np.isnan(elapsed) == (phase == "prepare")


def test_a_ctrl_c_a_backend_caught_is_passed_on(rng, sigint_raises):
    """OSQP's handler can take a Ctrl-C from a thread that does not hold it; its status
    OSQP_SIGINT is passed on as the user's KeyboardInterrupt, not a failure."""
    osqp = pytest.importorskip("osqp")
    from solvers.osqp_warm import raise_if_interrupted

    class CaughtByOSQP(ExactKKT):
        def _solve(self, step, h, prepared):
            raise_if_interrupted(osqp.SolverStatus.OSQP_SIGINT)

    with pytest.raises(KeyboardInterrupt), HeldInterrupt():
        timed_solve(CaughtByOSQP(), random_step(rng), 1e-3)


def test_prepare_is_under_the_step_alarm_but_not_timed(rng):
    class SlowPrepare(ExactKKT):
        def prepare(self, step):
            time.sleep(self.sleep)

    solver, step = SlowPrepare(), random_step(rng)
    solver.sleep = 0.05
    result, elapsed = timed_solve(solver, step, 1e-3, limit=1.0)
    assert result.ok and elapsed < 0.04  # solve alone
    solver.sleep = 5.0
    start = time.perf_counter()
    result, elapsed = timed_solve(solver, step, 1e-3, limit=0.1)
    assert time.perf_counter() - start < 2.0
    assert result.status == "timeout" and "prepare() ran past step_timeout" in result.message
    assert np.isnan(elapsed)
