"""The run directory (bench/store.py): never mixed, never half read, only its own files
replaced, damaged shards named."""

from __future__ import annotations

import shutil

import pytest

from bench import matrix, run_matrix, schema, store
from problems.errors import ConfigError


def _listing(path):
    """Every file and its mtime, but the lock, which each command takes (and names
    itself in), refused or not."""
    return sorted((p.relative_to(path), p.stat().st_mtime_ns) for p in path.rglob("*")
                  if p.name != ".ndqp.lock")  # fmt: skip


def test_runs_are_never_mixed(quick_run, tmp_path):
    other = matrix.load("quick").select(solvers=["exact"], modes=["lockstep"])
    before = _listing(quick_run.directory)
    with pytest.raises(ConfigError, match=r"holds a run of matrix 'quick'.*runs are never mixed"):
        run_matrix.run(other, quick_run.directory, executor="serial", resume=True, progress=None)
    assert _listing(quick_run.directory) == before
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        run_matrix.run(other, a_file, executor="serial", progress=None)
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty and holds no ndqp run"):
        run_matrix.run(other, stranger, executor="serial", progress=None)
    assert [p.name for p in stranger.iterdir()] == ["notes.txt"]


def test_foreign_or_truncated_tables_are_refused(quick_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(quick_run.directory, copy)
    (copy / store.SUMMARY).write_bytes((copy / store.SUMMARY).read_bytes()[:100])
    with pytest.raises(ConfigError, match=r"summary\.parquet: unreadable or truncated"):
        store.load_run(copy)
    shutil.copy(quick_run.directory / store.SUMMARY, copy / store.SUMMARY)
    meta = (copy / store.META).read_text().replace(quick_run_hash(quick_run), "0000000000000000")
    (copy / store.META).write_text(meta)
    with pytest.raises(ConfigError, match="belongs to another run"):
        store.load_run(copy)


def quick_run_hash(report) -> str:
    return store.RunDirectory(report.directory).read_meta()["matrix_hash"]


def test_overwrite_replaces_only_a_runs_files(quick_run, tmp_path):
    other = matrix.load("quick").select(solvers=["exact"], modes=["lockstep"])
    copy = tmp_path / "copy"
    shutil.copytree(quick_run.directory, copy)
    (copy / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="--resume and --overwrite exclude each other"):
        run_matrix.run(other, copy, executor="serial", resume=True, overwrite=True, progress=None)
    report = run_matrix.run(other, copy, executor="serial", overwrite=True, progress=None)
    assert len(report.summary) == len(other.cells) == 5
    assert (copy / "notes.txt").read_text() == "mine"
    assert len(list((copy / store.SHARDS).glob("*.summary.parquet"))) == 5


def test_a_shard_with_other_columns_stops_consolidation_and_is_named(quick_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(quick_run.directory, copy)
    directory, matrix_hash = store.RunDirectory(copy), quick_run_hash(quick_run)
    shard = sorted(directory.shards.glob("*.steps.parquet"))[3]
    frame = store.read_parquet(shard, schema.STEP_COLUMNS, matrix_hash).drop(columns=["drift"])
    store.write_parquet(shard, frame, matrix_hash)
    with pytest.raises(ConfigError, match=rf"{shard.name}: not an ndqp table .*'drift'"):
        directory.consolidate(matrix_hash)
    assert store.load_run(copy)[1].equals(quick_run.summary)  # the run's tables untouched
