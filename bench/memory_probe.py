"""The peak resident memory of a run: this process and its children, sampled.

Linux reports a process's own peak (``ru_maxrss``) and the largest finished child's, not
their sum at one moment; a run's memory is the parent's and its workers' together. A
daemon thread reads the resident sets of this process and of its children from /proc
every ``interval`` seconds and keeps the largest sum (a peak shorter than the interval
can be missed: the figure is a lower bound, :func:`bench.run_matrix._peak_rss_mb`'s
``bound`` an upper one).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

_PAGE = os.sysconf("SC_PAGE_SIZE")


def _rss(pid: str) -> int:
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return 0


def _children(parent: int) -> list[str]:
    out = []
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(entry.path, "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == parent:  # field 4: the parent's pid
            out.append(entry.name)
    return out


class TreeMemory:
    """A context that samples this process's and its children's resident memory;
    ``peak_mb`` [MB] is the largest sum seen (0 where /proc cannot be read)."""

    def __init__(self, interval: float = 0.25) -> None:
        self.interval = interval
        self.peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="ndqp-memory")

    def sample(self) -> None:
        pid = os.getpid()
        total = _rss(str(pid)) + sum(_rss(child) for child in _children(pid))
        self.peak_mb = max(self.peak_mb, total / 2**20)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self.interval)

    def __enter__(self) -> TreeMemory:
        if Path("/proc/self/statm").is_file():
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        if Path("/proc/self/statm").is_file():
            self.sample()
