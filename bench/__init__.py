"""bench: runs benchmark matrices and records results (harness, tables, reports, CLI)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ndqp-bench")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
