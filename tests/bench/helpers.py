"""Helpers of the bench tests: comparing run tables, child processes that take Ctrl-C."""

from __future__ import annotations

import signal

import numpy as np
import pandas as pd

from bench import schema
from bench.compare import LAST_BITS, LAST_BITS_ATOL, LAST_BITS_RTOL


def assert_tables_equal(left: pd.DataFrame, right: pd.DataFrame, columns) -> None:
    """Equal apart from the timing columns: bit for bit, except the rows of the solvers
    in LAST_BITS, whose floats are compared within bench.compare's tolerances."""
    skip = set(schema.timing_columns(columns))
    assert list(left.columns) == list(right.columns)
    assert len(left) == len(right)
    assert list(left["cell"]) == list(right["cell"])
    loose = left["solver_name"].astype(str).isin(LAST_BITS).to_numpy()
    for column in columns:
        if column.name in skip:
            continue
        a, b = left[column.name], right[column.name]
        if column.dtype == "list":
            for u, v, near in zip(a, b, loose, strict=True):
                if near:
                    np.testing.assert_allclose(
                        u, v, rtol=LAST_BITS_RTOL, atol=LAST_BITS_ATOL, err_msg=column.name
                    )
                else:
                    np.testing.assert_array_equal(u, v, err_msg=column.name)
        elif column.dtype == "float64":
            pd.testing.assert_series_equal(a[~loose], b[~loose], check_names=True, obj=column.name)
            np.testing.assert_allclose(
                a[loose], b[loose], rtol=LAST_BITS_RTOL, atol=LAST_BITS_ATOL, err_msg=column.name
            )
        else:
            pd.testing.assert_series_equal(a, b, check_names=True, obj=column.name)


def sigint_default_in_child() -> None:
    """``preexec_fn`` of a child process that must react to Ctrl-C: an ignored SIGINT (a
    suite started in the background or under nohup) is inherited across exec, and
    Python then leaves it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: A user's own study (the studies issue's "done when"): a grid of nu1 (3 values) x
#: seeds (5) x two robots, nothing named (tests/bench/test_study.py, report/test_html.py).
STUDY = """\
name = "my-study"
description = "z-rnn over a nu1 grid, five seeds, two robots"

[settings]
duration = 0.04
record_every = 4
warmup_steps = 0

[[scenarios]]
scheme = "repetitive-motion"
robot = ["jaco2", "panda"]
path = "starfish"
path_size = 0.01
seeds = 5
noises = [{ kind = "random-gaussian", scale = 0.1 }]

[[solvers]]
name = "z-rnn"
params = { nu1 = [10.0, 100.0, 1000.0] }

[[solvers]]
name = "exact"
"""
CELLS = 2 * 5 * (3 + 1)


def signals_default_in_child() -> None:
    """``preexec_fn`` of a child process that must react to Ctrl-C and SIGTERM as a
    command started from a shell does, whatever this process inherited (see
    :func:`sigint_default_in_child`)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_DFL)


def descendants(pid: int) -> list[int]:
    """The pids of every process below ``pid`` (workers, the resource tracker)."""
    import psutil

    try:
        return [child.pid for child in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def still_running(pids, grace: float = 2.0) -> list[int]:
    """Those of ``pids`` still running after up to ``grace`` seconds (a zombie, dead but
    not yet reaped by whoever inherited it, is not running)."""
    import time

    import psutil

    def running(pid: int) -> bool:
        try:
            return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    deadline = time.monotonic() + grace
    while True:
        left = [pid for pid in pids if running(pid)]
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)
