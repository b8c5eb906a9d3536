"""Executors: where jobs run. Serial (in process), a local process pool, or Dask.

Every job runs through :func:`execute`, which pins BLAS to one thread (threadpoolctl) so
that timings are single-threaded and cells do not compete for cores. Workers encode
their cells' shards (Parquet bytes) and return them to the parent, which writes them;
no shared file system is needed, and the parent's serial share of the work is I/O only.

Stopping: the parent decides. Pool workers ignore Ctrl-C (a terminal sends it to the
whole process group) and die with their parent (Linux: PR_SET_PDEATHSIG); on an
interrupt (KeyboardInterrupt, :class:`bench.interrupts.Terminated`) or any error the
parent kills them at once rather than waiting for the cells in flight, which may take
hours; the cells finished before are kept by the caller. A serial job stops at its next
step (:class:`bench.interrupts.HeldInterrupt`).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from typing import Any

from bench.job import run_job
from bench.matrix import Job
from bench.shard_codec import EncodedCell, encode_cells
from problems.errors import ConfigError

EXECUTORS = ("serial", "process", "dask")

#: The signals the parent acts on; a worker never does (SIGTERM kills it by default).
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}
#: How long the parent waits for killed workers and the pool's thread to be gone [s].
_REAP_S = 2.0


def execute(job: Job, matrix_hash: str) -> list[EncodedCell]:
    """Run one job with BLAS limited to one thread; its cells' shards, encoded."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        outputs = run_job(job)
    return encode_cells(outputs, matrix_hash)


@contextmanager
def executor(
    kind: str, jobs: int, scheduler: str | None = None, timeout: float = 10.0
) -> Iterator[Callable]:
    """A ``submit_all(jobs, matrix_hash) -> iterator of (job, encoded cells | exception)``
    for ``kind``. Leaving it by an exception (an interrupt) stops the workers at once."""
    if kind not in EXECUTORS:
        raise ConfigError(f"unknown executor {kind!r}; valid executors: {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError("--scheduler goes with --executor dask")
    if kind == "serial":
        yield _serial
    elif kind == "process":
        context = multiprocessing.get_context("spawn")  # no fork of a threaded BLAS
        pool = cf.ProcessPoolExecutor(
            max_workers=jobs, mp_context=context, initializer=_init_worker,
            initargs=(os.getpid(),),
        )  # fmt: skip
        stopper = _Stopper(lambda: _kill_pool(pool))
        try:
            yield lambda items, matrix_hash: _futures(pool, items, matrix_hash, stopper)
        except BaseException:
            stopper.stop()  # no waiting for the jobs in flight
            raise
        finally:
            if not stopper.stopped:
                pool.shutdown(wait=False, cancel_futures=True)
            stopper.done()
    else:
        with _dask_client(jobs, scheduler, timeout) as (client, stopper):
            yield lambda items, matrix_hash: _dask(client, items, matrix_hash, stopper)


def _init_worker(parent: int) -> None:
    """The first thing a pool worker runs. It dies with its parent: a parent killed
    outright (SIGKILL, or SIGTERM before Python handles it) would otherwise leave it
    running its cells for nothing. Ctrl-C is the parent's to act on, SIGTERM kills."""
    if sys.platform.startswith("linux"):
        with suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # Born with both blocked (see _futures); SIGTERM's default action is wanted.
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


@contextmanager
def _signals_blocked() -> Iterator[None]:
    """Ctrl-C and SIGTERM held in this thread (delivered on exit)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class _Stopper:
    """Stops an executor's workers once, at once (``kill``), on an interrupt or error:
    from the generator that was waiting for them when it came, or else when the
    executor is left.

    From then on further Ctrl-C and SIGTERM are ignored: a second Ctrl-C must neither
    print a traceback over the first nor keep the parent waiting (the caller writes its
    meta in between). :meth:`done`, when the executor is left, restores the handlers,
    so that a caller in a longer-lived process (a notebook, a test) gets its Ctrl-C back."""

    def __init__(self, kill: Callable[[], None]) -> None:
        self.kill = kill
        self.stopped = False
        self._handlers: dict[int, Any] = {}

    def stop(self) -> None:
        if self.stopped:
            return
        self.stopped = True
        if threading.current_thread() is threading.main_thread():
            for signum in _STOP_SIGNALS:
                self._handlers[signum] = signal.signal(signum, signal.SIG_IGN)
        self.kill()

    def done(self) -> None:
        for signum, handler in self._handlers.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        self._handlers.clear()


def _kill_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Kill a process pool's workers (a solve in C cannot be interrupted any other way)
    and reap them; its thread is joined too, which interpreter exit would otherwise do,
    maybe later."""
    processes = list((pool._processes or {}).values())
    for process in processes:
        with suppress(OSError, ValueError):  # already gone, or closed
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with suppress(AssertionError, ValueError):
            process.join(_REAP_S)  # no zombie left behind
    manager = pool._executor_manager_thread
    if manager is not None:
        manager.join(_REAP_S)


def _serial(items: Iterable[Job], matrix_hash: str) -> Iterator[tuple[Job, Any]]:
    for job in items:
        try:
            yield job, execute(job, matrix_hash)
        except Exception as exc:  # a bug in a cell must not end the run
            yield job, exc


def _futures(
    pool: cf.ProcessPoolExecutor, items: Iterable[Job], matrix_hash: str, stopper: _Stopper
) -> Iterator[tuple[Job, Any]]:
    # The workers are started by submit, in this thread: with Ctrl-C and SIGTERM blocked
    # here they are born with them blocked in every thread, so that no backend's handler
    # in them (OSQP's, installed during a solve) can take a terminal's Ctrl-C.
    with _signals_blocked():
        futures = {pool.submit(execute, job, matrix_hash): job for job in items}
    try:
        for future in cf.as_completed(futures):
            job = futures[future]
            error = future.exception()  # done: no waiting
            yield job, future.result() if error is None else _lost(error)
    except BaseException:  # an interrupt while waiting: stop the workers now
        stopper.stop()
        raise
    finally:
        for future in futures:
            future.cancel()


def _lost(error: BaseException) -> Exception:
    """What a job that raised (or whose worker died: BrokenProcessPool) is reported as:
    an Exception, its cells lost. A SystemExit or KeyboardInterrupt that escaped a job in
    a worker is that job's, not the parent's: it must not end or interrupt the run."""
    if isinstance(error, Exception):
        return error
    return RuntimeError(f"the job raised {type(error).__name__}: {error}")


@contextmanager
def _dask_client(jobs: int, scheduler: str | None, timeout: float):
    """(client, stopper): a remote scheduler's workers are not ours to kill (the jobs
    are cancelled); a local cluster's are killed on an interrupt."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            "the dask executor needs dask.distributed: pip install 'ndqp-bench[dask]'"
        ) from None
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(
                f"--scheduler {scheduler}: cannot reach a Dask scheduler within {timeout:g} s ({exc})"
            ) from None
        stopper = _Stopper(lambda: None)
        try:
            with client:
                yield client, stopper
        finally:
            stopper.done()
        return
    cluster = LocalCluster(
        n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
        host="127.0.0.1", silence_logs=40,
    )  # fmt: skip
    client = Client(cluster)
    stopper = _Stopper(lambda: _kill_cluster(client, cluster))
    try:
        yield client, stopper
    except BaseException:
        stopper.stop()
        raise
    else:
        client.close()
        cluster.close()
    finally:
        stopper.done()


def _kill_cluster(client, cluster) -> None:
    """Kill a local cluster's worker processes, then close it without waiting long. Each
    nanny is told first that it is closing: it would start a killed worker again."""
    from distributed.core import Status

    # The cluster's complaints about the connections closed under it are noise now.
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    nannies = list(cluster.workers.values())
    for nanny in nannies:
        nanny.status = Status.closing_gracefully  # closes itself when its worker exits
        _kill_pid(getattr(nanny, "pid", None))
    for closing in (client, cluster):
        with suppress(Exception):
            closing.close(timeout=_REAP_S / 2)
    for nanny in nannies:  # one started meanwhile all the same
        _kill_pid(getattr(nanny, "pid", None))


def _kill_pid(pid: int | None) -> None:
    if pid:
        with suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def _dask(
    client, items: Iterable[Job], matrix_hash: str, stopper: _Stopper
) -> Iterator[tuple[Job, Any]]:
    from dask.distributed import as_completed

    futures = {client.submit(execute, job, matrix_hash, pure=False): job for job in items}
    try:
        for future in as_completed(futures):
            job = futures[future]
            if future.status == "error":  # the job's exception, not raised here
                yield job, _lost(future.exception())
                continue
            try:
                yield job, future.result()
            except Exception as exc:  # cancelled or lost
                yield job, exc
    except BaseException:  # an interrupt while waiting: stop the workers now
        client.cancel(list(futures), force=True)
        stopper.stop()
        raise
    finally:
        with suppress(Exception):  # the client may be closed by now
            client.cancel(list(futures), force=True)
