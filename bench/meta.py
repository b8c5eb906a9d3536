"""Run metadata: versions of everything that produced the numbers, and the machine."""

from __future__ import annotations

import datetime as dt
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

import solvers
from bench import __version__
from solvers.base import package_version

_DISTRIBUTIONS = ("numpy", "scipy", "pandas", "pyarrow", "pin", "qpsolvers", "threadpoolctl")


def now() -> str:
    """Current UTC time, ISO 8601."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> str:
    """The commit of the source tree (with "-dirty" for uncommitted changes), or ""."""
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root, capture_output=True, text=True, timeout=5,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return ""
    return f"{commit}-dirty" if commit and dirty else commit


def blas_info() -> list[dict[str, Any]]:
    """The BLAS/OpenMP libraries loaded here and their thread counts (threadpoolctl)."""
    from threadpoolctl import threadpool_info

    keys = ("internal_api", "version", "num_threads", "threading_layer")
    return [{k: lib.get(k) for k in keys} for lib in threadpool_info()]


def collect(matrix, executor: str, jobs: int) -> dict[str, Any]:
    """Metadata of a run that is starting."""
    used = sorted({spec.name for spec in matrix.solvers})
    return {
        "package": "ndqp-bench",
        "version": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "git_commit": git_commit(),
        "distributions": {name: package_version(name) for name in _DISTRIBUTIONS},
        "solvers": {
            name: {"kind": solvers.info(name)[0].kind, "version": solvers.info(name)[0].version}
            for name in used
        },
        "matrix_name": matrix.name,
        "matrix_source": matrix.source,
        "matrix_hash": matrix.hash,
        "matrix": matrix.to_dict(),
        "executor": executor,
        "jobs": jobs,
        "blas_threads_per_worker": 1,
        "blas": blas_info(),
        "timing": "perf_counter_ns around Solver.solve only; prepare, posing, noise and metrics outside",
        "started": now(),
        "finished": None,
        "elapsed_s": 0.0,  # wall time of the run's sessions [s], summed over resumes
        "complete": False,
    }
