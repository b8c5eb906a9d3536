"""The run directory: shards written atomically, consolidated tables, meta.json.

Layout::

    DIR/meta.json           the run's metadata and the resolved matrix (and its hash)
    DIR/shards/*.parquet    one steps and one summary shard per finished cell
    DIR/steps.parquet       all recorded steps, sorted by (cell, step)
    DIR/summary.parquet     one row per cell, sorted by cell
    DIR/summary.csv         the same, as CSV

Every file is written to a temporary name in its directory and renamed into place, so a
file either is complete or is not there. Shards carry the matrix hash; a shard whose
hash differs from meta.json's is never used.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from bench import run_files, run_lock, schema
from bench.matrix import hash_difference
from problems.errors import ConfigError

if TYPE_CHECKING:
    from bench import shard_codec

META = "meta.json"
STEPS = "steps.parquet"
SUMMARY = "summary.parquet"
SUMMARY_CSV = "summary.csv"
SHARDS = "shards"
_HASH_KEY = b"ndqp_matrix_hash"
_CELL_KEY = b"ndqp_cell"
_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    Raises
    ------
    ConfigError
        If the file cannot be written (read-only or full disk, no permission); the
        target is then unchanged and no temporary file is left behind.
    """
    try:
        _atomic_write(path, data)
    except OSError as exc:
        raise ConfigError(
            f"cannot write {path}: {exc.strerror or exc}; free some space or choose another --out"
        ) from None


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the usual mode
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _table(frame: pd.DataFrame, matrix_hash: str, cell: str = "") -> pa.Table:
    table = pa.Table.from_pandas(frame, preserve_index=False)
    metadata = dict(table.schema.metadata or {})
    metadata[_HASH_KEY] = matrix_hash.encode()
    if cell:
        metadata[_CELL_KEY] = cell.encode()
    return table.replace_schema_metadata(metadata)


def parquet_bytes(frame: pd.DataFrame, matrix_hash: str, cell: str = "") -> bytes:
    """``frame`` as Parquet (zstd), tagged with the matrix hash (and the cell)."""
    return _encoded(_table(frame, matrix_hash, cell))


def _encoded(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_parquet(path: Path, frame: pd.DataFrame, matrix_hash: str, cell: str = "") -> None:
    """Atomically write ``frame`` as Parquet, tagged with the matrix hash."""
    atomic_write_bytes(path, parquet_bytes(frame, matrix_hash, cell))


def read_parquet(
    path: Path, columns: tuple[schema.Column, ...], matrix_hash: str | None
) -> pd.DataFrame:
    """Read a table and check its schema and (when given) its matrix hash."""
    return _frame(_read_table(path, matrix_hash), columns, str(path))


def _read_table(path: Path, matrix_hash: str | None) -> pa.Table:
    """The Arrow table in ``path``, its matrix hash checked (when given)."""
    try:
        # ParquetFile, not read_table: the dataset layer costs more than a small shard.
        table = pq.ParquetFile(path).read(use_threads=False)
    except FileNotFoundError:
        raise ConfigError(f"{path}: missing") from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise ConfigError(f"{path}: unreadable or truncated Parquet ({exc})") from None
    found = (table.schema.metadata or {}).get(_HASH_KEY, b"").decode()
    if matrix_hash is not None and found != matrix_hash:
        raise ConfigError(
            f"{path}: belongs to another run (matrix hash {found or 'none'}, expected {matrix_hash})"
        )
    return table


def _frame(table: pa.Table, columns: tuple[schema.Column, ...], source: str) -> pd.DataFrame:
    frame = table.to_pandas()
    for column in columns:
        if column.dtype == "string" and column.name in frame:
            frame[column.name] = frame[column.name].astype("string")
    return schema.check(frame, columns, source)


def _gather(
    paths: list[Path], columns: tuple[schema.Column, ...], sort: tuple[str, ...], matrix_hash: str
) -> pa.Table | None:
    """The shards in ``paths`` as one Arrow table sorted by ``sort`` (stable), or None
    when there are none. Concatenated in Arrow: one pandas conversion, not one per shard."""
    names = [column.name for column in columns]
    tables = []
    for path in paths:
        table = _read_table(path, matrix_hash)
        if table.column_names != names:
            _frame(table, columns, str(path))  # raises, naming what is wrong
        tables.append(table)
    if not tables:
        return None
    try:
        table = pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise ConfigError(f"{paths[0].parent}: shards of different schemas ({exc})") from None
    metadata = dict(table.schema.metadata or {})
    metadata.pop(_CELL_KEY, None)
    table = table.replace_schema_metadata(metadata)
    return table.sort_by([(name, "ascending") for name in sort])


def shard_name(cell_id: str) -> str:
    """A file-system safe, unique stem for a cell's shards."""
    slug = "".join(c if c.isalnum() or c in "-_." else "_" for c in cell_id)[:80]
    digest = hashlib.sha1(cell_id.encode()).hexdigest()[:10]
    return f"{slug}-{digest}"


class RunDirectory:
    """A run directory and the rules for creating, resuming and completing it."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.shards = self.path / SHARDS
        self.set_aside: list[str] = []  # shards resume moved aside (see finished)

    # -- metadata -----------------------------------------------------------------------

    def read_meta(self) -> dict[str, Any] | None:
        """meta.json, or None when there is none.

        Raises
        ------
        ConfigError
            If it is unreadable, not UTF-8, not JSON, or not a run's metadata (a JSON
            object with the matrix hash and name).
        """
        meta = self.path / META
        if not meta.is_file():
            return None
        try:
            data = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{meta}: unreadable ({exc}); {_DAMAGED}") from None
        if not isinstance(data, dict) or not {"matrix_hash", "matrix_name"} <= set(data):
            raise ConfigError(
                f"{meta}: not an ndqp run's metadata (a JSON object with matrix_hash and "
                f"matrix_name, got {type(data).__name__}); {_DAMAGED}"
            )
        return data

    def write_meta(self, meta: dict[str, Any]) -> None:
        text = json.dumps(meta, indent=2, sort_keys=True, default=str) + "\n"
        atomic_write_bytes(self.path / META, text.encode())

    #: What a run writes at the top of its directory, by name (a run made before the
    #: manifest of :mod:`bench.run_files` existed is cleared by these names).
    RUN_FILES = (META, STEPS, SUMMARY, SUMMARY_CSV, "report.md", "report.html", "validation.json")
    #: The figures and performance files such a run wrote, by pattern.
    LEGACY_PATTERNS = ("figures/paper_panels_*.png", "figures/error_norm_*.png",
                       "figures/solve_times_*.png", "figures/accuracy_vs_time.png",
                       "figures/sweep_*.png", "figures/limits_*.png", "perf/perf.csv",
                       "perf/perf.md", "perf/scaling_*.csv", "perf/scaling_dof.png")  # fmt: skip

    def open(
        self, matrix_hash: str, matrix_name: str, resume: bool, overwrite: bool = False,
        matrix=None,
    ) -> set[str]:  # fmt: skip
        """Check that the run may write here; return the ids of finished cells.

        ``matrix`` (the :class:`bench.matrix.Matrix`) lets a mismatch name the fields
        that differ. With ``overwrite`` a previous run here counts as absent; the caller removes its
        files with :meth:`clear` once the new run can start. A directory that holds no
        ndqp run is never cleared.

        Raises
        ------
        ConfigError
            If the path is a file, holds something else, holds another matrix's run,
            or holds this run and neither ``resume`` nor ``overwrite`` is given.
        """
        if resume and overwrite:
            raise ConfigError("--resume and --overwrite exclude each other")
        if self.path.exists() and not self.path.is_dir():
            raise ConfigError(f"--out {self.path}: is a file; give a directory")
        run_files.refuse_links(self.path)
        meta = self.read_meta() if self.path.is_dir() else None
        if meta is not None and overwrite:
            return set()
        if meta is None:
            own = {run_lock.LOCK, run_files.MANIFEST}
            if self.path.is_dir() and any(p.name not in own for p in self.path.iterdir()):
                raise ConfigError(
                    f"--out {self.path}: not empty and holds no ndqp run; choose another directory"
                )
            return set()
        if meta.get("matrix_hash") != matrix_hash:
            differs = hash_difference(meta.get("matrix"), matrix) if matrix is not None else []
            more = f" and {len(differs) - 4} more" if len(differs) > 4 else ""
            detail = f"; they differ in: {'; '.join(differs[:4])}{more}" if differs else ""
            raise ConfigError(
                f"--out {self.path}: holds a run of matrix {meta.get('matrix_name')!r} "
                f"(hash {meta.get('matrix_hash')}), not of {matrix_name!r} with these settings "
                f"(hash {matrix_hash}){detail}; runs are never mixed: choose another --out, or "
                "replace it with --overwrite"
            )
        if not resume:
            raise ConfigError(
                f"--out {self.path}: already holds a run of {matrix_name!r}; "
                "pass --resume to complete it, or choose another --out"
            )
        return self.finished(matrix_hash)

    def clear(self) -> list[str]:
        """Remove a previous run's files: those it listed in its manifest, its shards, and
        the files such a run writes by name; never a user's file beside them, never
        through a symbolic link. Returns the removed relative paths."""
        if self.read_meta() is None:
            return []
        removed = run_files.remove_written(self.path, lambda p: run_files.is_shard(p, _HASH_KEY))
        legacy = [self.path / name for name in self.RUN_FILES]
        legacy += [p for pattern in self.LEGACY_PATTERNS for p in self.path.glob(pattern)]
        for path in legacy:
            if path.is_file() and not path.is_symlink():
                path.unlink()
                removed.append(str(path.relative_to(self.path)))
        for name in run_files.RUN_FOLDERS:
            folder = self.path / name
            if folder.is_dir() and not folder.is_symlink() and not any(folder.iterdir()):
                folder.rmdir()
        return removed

    # -- shards -------------------------------------------------------------------------

    def finished(self, matrix_hash: str) -> set[str]:
        """Cells whose two shards are present and belong to this matrix; partial or
        foreign shards are removed so that they are run again."""
        done: set[str] = set()
        if not self.shards.is_dir():
            return done
        for leftover in self.shards.glob(".*.tmp"):
            leftover.unlink(missing_ok=True)  # a write cut short: never a finished file
        for summary in self.shards.glob("*.summary.parquet"):
            steps = summary.with_name(summary.name.replace(".summary.", ".steps."))
            try:
                frame = read_parquet(summary, schema.SUMMARY_COLUMNS, matrix_hash)
                read_parquet(steps, schema.STEP_COLUMNS, matrix_hash)
            except ConfigError:
                # another run's, damaged or half there: kept, out of the way, and said
                for path in (summary, steps):
                    if path.is_file():
                        aside = self.shards / SET_ASIDE / path.name
                        aside.parent.mkdir(exist_ok=True)
                        os.replace(path, aside)
                        self.set_aside.append(path.name)
                continue
            done.update(str(cell) for cell in frame["cell"])  # one cell, or a job's (shared)
        return done

    def write_encoded(self, cell: shard_codec.EncodedCell) -> None:
        """Write a cell's encoded shards: steps first, summary last (it marks it done)."""
        stem = shard_name(cell.cell_id)
        atomic_write_bytes(self.shards / f"{stem}.steps.parquet", cell.steps)
        atomic_write_bytes(self.shards / f"{stem}.summary.parquet", cell.summary)

    def consolidate(self, matrix_hash: str) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Gather the shards into the sorted run tables (written atomically)."""
        tables = []
        for pattern, columns, sort, name in (
            ("*.steps.parquet", schema.STEP_COLUMNS, schema.STEP_SORT, STEPS),
            ("*.summary.parquet", schema.SUMMARY_COLUMNS, schema.SUMMARY_SORT, SUMMARY),
        ):
            table = _gather(sorted(self.shards.glob(pattern)), columns, sort, matrix_hash)
            if table is None:
                frame = _empty(columns)
                write_parquet(self.path / name, frame, matrix_hash)
            else:
                frame = _frame(table, columns, str(self.shards / pattern))
                atomic_write_bytes(self.path / name, _encoded(table))
            tables.append(frame)
        step_table, summary = tables
        atomic_write_bytes(self.path / SUMMARY_CSV, summary.to_csv(index=False).encode())
        return step_table, summary


_DAMAGED = "move it away or choose another directory (--overwrite replaces the run)"
#: Where resume moves shards it cannot use (another run's, damaged, half written).
SET_ASIDE = "set-aside"


def _empty(columns: tuple[schema.Column, ...]) -> pd.DataFrame:
    return schema.conform(pd.DataFrame({c.name: [] for c in columns}), columns)


def load_run(path: str | Path) -> tuple[dict[str, Any], pd.DataFrame]:
    """meta.json and the summary table of a finished run, checked.

    Raises
    ------
    ConfigError
        Naming the file that is missing, unreadable or foreign.
    """
    directory = RunDirectory(Path(path))
    if not directory.path.is_dir():
        raise ConfigError(f"{directory.path}: not a directory")
    meta = directory.read_meta()
    if meta is None:
        raise ConfigError(f"{directory.path / META}: missing; not an ndqp run directory")
    summary = read_parquet(
        directory.path / SUMMARY, schema.SUMMARY_COLUMNS, meta.get("matrix_hash")
    )
    return meta, summary


def load_steps(path: str | Path, meta: dict[str, Any]) -> pd.DataFrame:
    """The steps table of a run, checked against its meta.json."""
    return read_parquet(Path(path) / STEPS, schema.STEP_COLUMNS, meta.get("matrix_hash"))
