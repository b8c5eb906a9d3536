"""Executors: where jobs run. Serial (in process), a local process pool, or Dask.

Every job runs through :func:`execute`, which pins BLAS to one thread (threadpoolctl) so
that timings are single-threaded and cells do not compete for cores. Workers return
their results to the parent, which writes the shards; no shared file system is needed.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

from bench.matrix import Job
from bench.runner import CellOutput, run_job
from problems.errors import ConfigError

EXECUTORS = ("serial", "process", "dask")


def execute(job: Job) -> list[CellOutput]:
    """Run one job with BLAS limited to one thread."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return run_job(job)


class LostJob(Exception):
    """A job whose worker died (the pool was broken) or that raised."""


@contextmanager
def executor(
    kind: str, jobs: int, scheduler: str | None = None, timeout: float = 10.0
) -> Iterator[Callable]:
    """A ``submit_all(jobs) -> iterator of (job, outputs | exception)`` for ``kind``."""
    if kind not in EXECUTORS:
        raise ConfigError(f"unknown executor {kind!r}; valid executors: {', '.join(EXECUTORS)}")
    if scheduler and kind != "dask":
        raise ConfigError("--scheduler goes with --executor dask")
    if kind == "serial":
        yield _serial
    elif kind == "process":
        context = multiprocessing.get_context("spawn")  # no fork of a threaded BLAS
        pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=context)
        try:
            yield lambda items: _futures(pool, items)
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
    else:
        with _dask_client(jobs, scheduler, timeout) as client:
            yield lambda items: _dask(client, items)


def _serial(items: Iterable[Job]) -> Iterator[tuple[Job, Any]]:
    for job in items:
        try:
            yield job, execute(job)
        except Exception as exc:  # a bug in a cell must not end the run
            yield job, exc


def _futures(pool: cf.Executor, items: Iterable[Job]) -> Iterator[tuple[Job, Any]]:
    futures = {pool.submit(execute, job): job for job in items}
    try:
        for future in cf.as_completed(futures):
            job = futures[future]
            try:
                yield job, future.result()
            except Exception as exc:  # BrokenProcessPool included: the job is lost
                yield job, exc
    finally:
        for future in futures:
            future.cancel()


@contextmanager
def _dask_client(jobs: int, scheduler: str | None, timeout: float):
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
        with client:
            yield client
    else:
        cluster = LocalCluster(
            n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
            host="127.0.0.1", silence_logs=40,
        )  # fmt: skip
        with cluster, Client(cluster) as client:
            yield client


def _dask(client, items: Iterable[Job]) -> Iterator[tuple[Job, Any]]:
    from dask.distributed import as_completed

    futures = {client.submit(execute, job, pure=False): job for job in items}
    try:
        for future in as_completed(futures):
            job = futures[future]
            try:
                yield job, future.result()
            except Exception as exc:
                yield job, exc
    finally:
        client.cancel(list(futures))
