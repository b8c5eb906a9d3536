"""Fault-injecting solvers, registered only in tests.

Each misbehaves in one way a real backend might: raising, returning None, wrong shapes,
NaN, hanging, or killing its worker process; or outside its solve call: a ``reset`` or
``prepare`` that raises or hangs, ``sys.exit``, a KeyboardInterrupt of its own, a result
of the wrong type. ``test:slow`` is the exact solver, slowly (a cell long in flight). Tests call :func:`install` (and
:func:`uninstall` after, so that no other test sees them); worker processes get them
through NDQP_PLUGINS=tests.bench.faulty, which imports this module and installs them.
"""

from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np

import solvers
from solvers.base import Result, Solver
from solvers.exact import ExactKKT


class Raises(Solver):
    name, kind = "test:raises", "conventional-cold"

    def _solve(self, step, h, prepared):
        if step.t >= 0.01:
            raise RuntimeError("backend exploded")
        return Result(*step.exact())


class ReturnsNone(Solver):
    name, kind = "test:none", "conventional-cold"

    def _solve(self, step, h, prepared):
        return None


class WrongShapes(Solver):
    name, kind = "test:shape", "conventional-cold"

    def _solve(self, step, h, prepared):
        return Result(np.zeros(step.n + 1), np.zeros(step.m))


class NotANumber(Solver):
    name, kind = "test:nan", "conventional-cold"

    def _solve(self, step, h, prepared):
        x, lam = step.exact()
        return Result(np.full_like(x, np.nan) if step.t >= 0.01 else x, lam)


class Hangs(Solver):
    name, kind = "test:hang", "conventional-cold"

    def _solve(self, step, h, prepared):
        if step.t >= 0.01:
            time.sleep(30)
        return Result(*step.exact())


class KillsItsWorker(ExactKKT):
    """Kills the process it runs in at its first solve, unless NDQP_TEST_NO_KILL is set;
    otherwise it is the exact solver."""

    name, kind = "test:kill", "conventional-cold"

    def _solve(self, step, h, prepared):
        if not os.environ.get("NDQP_TEST_NO_KILL"):
            os.kill(os.getpid(), signal.SIGKILL)
        return super()._solve(step, h, prepared)


class ExitsInSolve(ExactKKT):
    name, kind = "test:exit", "conventional-cold"

    def _solve(self, step, h, prepared):
        if step.t >= 0.01:
            sys.exit(3)
        return super()._solve(step, h, prepared)


class ExitsInReset(ExactKKT):
    name, kind = "test:exit-reset", "conventional-cold"

    def reset(self, step0, y0=None):
        sys.exit(3)


class ExitsInPrepare(ExactKKT):
    name, kind = "test:exit-prepare", "conventional-cold"

    def prepare(self, step):
        if step.t >= 0.01:
            sys.exit(3)
        return super().prepare(step)


class InterruptsItself(ExactKKT):
    """Raises KeyboardInterrupt with no Ctrl-C anywhere (a backend's bad idea)."""

    name, kind = "test:interrupt", "conventional-cold"

    def _solve(self, step, h, prepared):
        if step.t >= 0.01:
            raise KeyboardInterrupt
        return super()._solve(step, h, prepared)


class RaisesInReset(ExactKKT):
    name, kind = "test:reset", "conventional-cold"

    def reset(self, step0, y0=None):
        raise RuntimeError("reset exploded")


class RaisesInPrepare(ExactKKT):
    name, kind = "test:prepare", "conventional-cold"

    def prepare(self, step):
        if step.t >= 0.01:
            raise RuntimeError("prepare exploded")
        return super().prepare(step)


class WrongType(ExactKKT):
    """Overrides solve itself (as a backend may) and returns a tuple, not a Result."""

    name, kind = "test:type", "conventional-cold"

    def solve(self, step, h, prepared=None):
        return step.exact()


class HangsInPrepare(ExactKKT):
    name, kind = "test:hang-prepare", "conventional-cold"

    def prepare(self, step):
        if step.t >= 0.01:
            time.sleep(5)
        return super().prepare(step)


class Slow(ExactKKT):
    """The exact solver, 0.2 s a step: a cell that stays in flight (signal tests)."""

    name, kind = "test:slow", "conventional-cold"

    def _solve(self, step, h, prepared):
        time.sleep(0.2)
        return super()._solve(step, h, prepared)


FAULTY = (
    Raises, ReturnsNone, WrongShapes, NotANumber, Hangs, KillsItsWorker, ExitsInSolve,
    ExitsInReset, ExitsInPrepare, InterruptsItself, RaisesInReset, RaisesInPrepare, WrongType,
    HangsInPrepare, Slow,
)  # fmt: skip


def install() -> None:
    for cls in FAULTY:
        if cls.name not in solvers.names():
            solvers.register(
                cls.name, cls, cls.kind, f"fault injection: {cls.__doc__ or cls.__name__}"
            )


def uninstall() -> None:
    for cls in FAULTY:
        solvers._INFO.pop(cls.name, None)
        solvers._FACTORIES.pop(cls.name, None)


if __name__ in os.environ.get("NDQP_PLUGINS", ""):
    install()
