"""The timed solve and what may interrupt a job: Ctrl-C, SIGTERM, step and cell timeouts,
and the solver's own exceptions.

Only ``Solver.solve`` is inside the timer (perf_counter_ns); ``prepare`` is inside the
step alarm (``step_timeout``) but outside the timer, and the result checks are outside
both.

Signals: a job runs inside a :class:`HeldInterrupt`, so that a real Ctrl-C (SIGINT) or
SIGTERM reaches the job only where it polls, between two solves. Anything a solver's
code raises is therefore the solver's doing, even a KeyboardInterrupt or SystemExit,
and becomes that step's ``failed`` result (:func:`solver_failure`). The one exception
is a backend that caught a real Ctrl-C itself and reports it (OSQP): see
:func:`solver_failure`.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from bench.matrix import Scenario
from problems.step import QPStep
from solvers.base import Result


class StepTimeout(BaseException):
    """Raised by the step alarm; a BaseException so that Solver.solve lets it through."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread while :func:`handle_termination` is active.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` (in solvers and
    in the harness) lets it through; a run stops on it as on Ctrl-C."""


def _on_alarm(signum, frame):
    raise StepTimeout


def _raise_terminated(signum, frame):
    raise Terminated


@contextmanager
def handle_termination() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while inside; the previous
    handler is restored on exit. Elsewhere than in the main thread (where Python cannot
    set handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def ignore_interrupts() -> None:
    """Ignore further Ctrl-C and SIGTERM in this process, for a command that is about to
    exit after an interrupt: a second Ctrl-C while it stops must neither print a traceback
    nor keep it waiting. Main thread only."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


def _held_signals() -> set[int]:
    """SIGINT always (some backends catch it during a solve); SIGTERM when Python handles
    it (:func:`handle_termination`): its default action kills the process whatever the
    backends do, which a worker relies on."""
    held = {signal.SIGINT}
    if callable(signal.getsignal(signal.SIGTERM)):
        held.add(signal.SIGTERM)
    return held


class HeldInterrupt:
    """Holds Ctrl-C (SIGINT) and a handled SIGTERM over a job and lets them through
    between two solves (:meth:`poll`, at most every ``interval`` seconds), or at the end.

    Why: some backends (OSQP, SCS) catch SIGINT during a solve and return a status
    instead, so the run would go on; and a KeyboardInterrupt raised at an arbitrary
    point of a solver's code could not be told from the solver's own. Two layers:

    * the signal mask of this thread: a signal sent while it is held stays pending;
      one mask for the job, not two system calls around every solve, which would cost
      more than the cheapest solve;
    * in the main thread, the Python handlers are replaced by one that only notes the
      signal: other threads of the process (BLAS pools) do not share this thread's mask,
      the kernel hands them the signal, and Python would then raise KeyboardInterrupt in
      this thread wherever it happens to be.

    ``received`` is the signal delivered (raised) by :meth:`poll` or on exit, if any.
    """

    def __init__(self, interval: float = 0.05) -> None:
        self.interval = interval
        self.received: int | None = None
        self._mask: set | None = None
        self._held: set[int] = set()
        self._previous: dict[int, Callable] = {}
        self._noted: list[int] = []
        self._last = 0.0

    def __enter__(self) -> HeldInterrupt:
        self._held = _held_signals()
        # The mask to restore; a signal that arrived just before is raised here (Python
        # runs its handlers after the call), outside the hold, where it belongs.
        self._mask = signal.pthread_sigmask(signal.SIG_BLOCK, set())
        try:
            signal.pthread_sigmask(signal.SIG_BLOCK, self._held)
            if threading.current_thread() is threading.main_thread():
                for signum in self._held:
                    handler = signal.getsignal(signum)
                    if callable(handler):  # an ignored SIGINT (a worker) stays ignored
                        self._previous[signum] = handler
                        signal.signal(signum, self._note)
        except BaseException as exc:  # raised by a signal's handler meanwhile: undo, pass on
            self.__exit__(type(exc))
            raise
        self._last = time.perf_counter()
        return self

    def _note(self, signum, frame) -> None:
        self._noted.append(signum)

    def poll(self) -> None:
        """Deliver a pending Ctrl-C (as KeyboardInterrupt) or SIGTERM (as the handler
        makes it, e.g. :class:`Terminated`) now, if one is waiting."""
        now = time.perf_counter()
        if now - self._last < self.interval:
            return
        self._last = now
        if self._held & signal.sigpending():
            signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)  # noted, or ignored
            signal.pthread_sigmask(signal.SIG_BLOCK, self._held)
        if self._noted:
            self._deliver(self._previous)

    def _deliver(self, handlers: dict[int, Callable]) -> None:
        signum = self._noted[0]
        self._noted.clear()
        self.received = signum
        handlers[signum](signum, None)  # raises: KeyboardInterrupt, Terminated

    def __exit__(self, exc_type, *exc_info) -> None:
        signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)  # pending ones: noted now
        handlers, self._previous = self._previous, {}
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        if exc_type is None and self._noted:
            self._deliver(handlers)
        # Otherwise the job is already stopping (an interrupt, or an error): a second
        # Ctrl-C meanwhile is absorbed rather than raised over the first.


def _reports_a_caught_ctrl_c(exc: BaseException) -> bool:
    """True for the KeyboardInterrupt by which a backend passes on a real Ctrl-C that it
    caught itself (OSQP's status OSQP_SIGINT, :func:`solvers.osqp_warm.raise_if_interrupted`):
    OSQP's own handler can take the signal from a thread that does not hold it."""
    if not isinstance(exc, KeyboardInterrupt):
        return False
    tb = exc.__traceback__
    while tb is not None:
        code, module = tb.tb_frame.f_code, tb.tb_frame.f_globals.get("__name__")
        if code.co_name == "raise_if_interrupted" and module == "solvers.osqp_warm":
            return True
        tb = tb.tb_next
    return False


def solver_failure(exc: BaseException, phase: str) -> str | None:
    """The message of the failure ``exc`` means when a solver's ``phase`` (reset, prepare,
    solve) raised it, or None when it must go on: a step timeout, or a real Ctrl-C that a
    backend reports. Anything else is the solver's failure, SystemExit and
    KeyboardInterrupt included: real signals are held while its code runs."""
    if isinstance(exc, StepTimeout) or _reports_a_caught_ctrl_c(exc):
        return None
    text = str(exc)
    return f"{phase}() raised {type(exc).__name__}" + (f": {text}" if text else "")


def reset_failure(solver, step0: QPStep, y0: Any) -> Result | None:
    """Reset ``solver`` on ``step0``: None, or the failed result of the cell's first step
    when reset raised (the cell then ends there)."""
    try:
        solver.reset(step0, y0=y0)
    except BaseException as exc:
        message = solver_failure(exc, "reset")
        if message is None:
            raise
        return Result.failure(step0, message)
    return None


def _checked(solver, result: Any, step: QPStep) -> Result:
    """The result's own checks (shapes, finiteness), after checking it is a Result."""
    if not isinstance(result, Result):
        name = getattr(solver, "name", "") or type(solver).__name__
        return Result.failure(
            step, f"{name}: solve() returned {type(result).__name__}, not a solvers.base.Result"
        )
    try:
        return result.checked(step)
    except Exception as exc:  # fields of the wrong kind (a string for x, ...)
        return Result.failure(step, f"unusable result: {type(exc).__name__}: {exc}")


def timed_solve(solver, step: QPStep, h: float, limit: float = 0.0):
    """(checked result, solve time [s]). With a limit [s], ``prepare`` and ``solve`` running
    past it together are interrupted by SIGALRM where signals can be used (a worker's
    main thread) and are a "timeout"; elsewhere a step that returns after the limit is
    one. Only ``solve`` is timed; the time is NaN when it did not run. Call it inside a
    :class:`HeldInterrupt`."""
    armed = limit > 0 and threading.current_thread() is threading.main_thread()
    if armed:
        previous = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, limit)
    phase, result, elapsed = "prepare", None, np.nan
    began = time.perf_counter_ns()
    start = began
    try:
        try:
            prepared = solver.prepare(step)
            phase = "solve"
            start = time.perf_counter_ns()
            result = solver.solve(step, h, prepared)
            elapsed = (time.perf_counter_ns() - start) * 1e-9
        finally:
            if armed:  # first: an alarm must not fire in the handlers below
                signal.setitimer(signal.ITIMER_REAL, 0)
    except StepTimeout:
        result = None
        elapsed = limit if phase == "solve" else np.nan
    except BaseException as exc:
        message = solver_failure(exc, phase)
        if message is None:
            raise
        result = Result.failure(step, message)
        if phase == "solve":
            elapsed = (time.perf_counter_ns() - start) * 1e-9
    finally:
        if armed:
            signal.signal(signal.SIGALRM, previous)
    over = limit > 0 and (time.perf_counter_ns() - began) * 1e-9 > limit
    if result is None or over:
        what = "the solve" if phase == "solve" else "prepare()"
        result = Result.failure(
            step, f"{what} ran past step_timeout = {limit:g} s", status="timeout"
        )
    return _checked(solver, result, step), elapsed


def cell_timed_out(scenario: Scenario, start: float) -> bool:
    return scenario.cell_timeout > 0 and time.perf_counter() - start > scenario.cell_timeout


def cell_timeout_result(step: QPStep, scenario: Scenario) -> Result:
    message = f"the cell ran past cell_timeout = {scenario.cell_timeout:g} s"
    return Result.failure(step, message, status="timeout")
