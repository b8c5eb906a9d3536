"""The run directory under hostile use: one writer at a time (the lock), --overwrite that
removes only what a run wrote and follows no link, resume that sets foreign shards aside
and says so, and ``complete`` only when the tables hold every cell of the matrix."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from bench import matrix, run_lock, run_matrix
from bench.cli import cli
from bench.store import RunDirectory
from problems.errors import ConfigError

ROOT = Path(__file__).parents[2]
DOCUMENT = {
    "name": "tiny",
    "settings": {"duration": 0.02, "record_every": 5, "warmup_steps": 0},
    "scenarios": [{"scheme": "repetitive-motion", "robot": "jaco2", "path": "starfish",
                   "path_size": 0.01, "noises": [{"kind": "harmonic"}]}],
    "solvers": [{"name": "exact"}, {"name": "z-rnn"}],
}  # fmt: skip


def _run(out: Path, **options):
    return run_matrix.run(matrix.parse(DOCUMENT), out, executor="serial", progress=None, **options)


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "run"
    _run(out)
    with run_lock.hold(out, "run"):
        with pytest.raises(ConfigError, match=r"in use by another ndqp \(pid \d+, ndqp run\)"):
            _run(out, overwrite=True)
        result = CliRunner().invoke(cli, ["report", str(out)])
        assert result.exit_code != 0 and "in use by another ndqp" in str(result.exception)
    # the holder's run is intact, and the lock is free again
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] and len(list((out / "shards").glob("*.summary.parquet"))) == 2
    _run(out, overwrite=True)


def test_a_concurrent_overwrite_cannot_delete_a_running_run(tmp_path):
    """The probe's case: run A in progress, run B --overwrite on the same --out; B is
    refused with one line, A completes with every cell."""
    out = tmp_path / "run"
    # A: a solver that hangs, cut by a step timeout of 8 s: a run that is surely in progress
    slow = _toml(DOCUMENT).replace('name = "z-rnn"', 'name = "test:hang"')
    (tmp_path / "slow.toml").write_text(
        slow.replace("[settings]\n", "[settings]\nstep_timeout = 8\n")
    )
    (tmp_path / "fast.toml").write_text(_toml(DOCUMENT))
    ndqp = [sys.executable, "-c", "import bench.cli; bench.cli.main()"]
    env = {**os.environ, "NDQP_PLUGINS": "tests.bench.faulty"}
    first = subprocess.Popen([*ndqp, "run", str(tmp_path / "slow.toml"), "--out", str(out),
                              "--executor", "serial", "--quiet", "--no-report"], env=env,
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / "meta.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    second = subprocess.run([*ndqp, "run", str(tmp_path / "fast.toml"), "--out", str(out),
                             "--overwrite", "--quiet"], capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and f"pid {first.pid}" in lines[0], second.stderr
    first.wait(timeout=120)
    assert first.returncode == 0, first.stderr.read()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] and meta["matrix_name"] == "tiny" and meta["lost_cells"] == []
    assert first.returncode == 0
    assert len(list((out / "shards").glob("*.summary.parquet"))) == 2


def _toml(document: dict) -> str:
    settings = ", ".join(f"{k} = {v}" for k, v in document["settings"].items())
    return (
        f'name = "{document["name"]}"\n[settings]\n{settings.replace(", ", chr(10))}\n'
        '[[scenarios]]\nscheme = "repetitive-motion"\nrobot = "jaco2"\npath = "starfish"\n'
        'path_size = 0.01\nnoises = [{ kind = "harmonic" }]\n'
        '[[solvers]]\nname = "exact"\n[[solvers]]\nname = "z-rnn"\n'
    )


def test_overwrite_removes_only_what_the_run_wrote(tmp_path):
    out = tmp_path / "run"
    _run(out)
    CliRunner().invoke(cli, ["report", str(out)], catch_exceptions=False)
    (out / "perf").mkdir()
    (out / "perf" / "perf.md").write_text("stale figures")  # as `ndqp perf` writes
    mine = [out / "shards" / "notes.txt", out / "figures" / "my-plot.png", out / "README.txt"]
    for path in mine:
        path.write_text("the user's own")
    _run(out, overwrite=True)
    for path in mine:
        assert path.read_text() == "the user's own"
    assert not (out / "perf" / "perf.md").exists(), "a stale perf/ would show in the new report"
    assert not (out / "report.md").exists() and not list((out / "figures").glob("error_norm*"))
    assert len(list((out / "shards").glob("*.summary.parquet"))) == 2


@pytest.mark.parametrize("folder", ["shards", "figures", "perf"])
def test_no_link_is_followed_out_of_the_run_directory(tmp_path, folder):
    out, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    _run(out)
    elsewhere.mkdir()
    (elsewhere / "keep.parquet").write_text("not the run's")
    target = out / folder
    if target.exists():
        for path in target.iterdir():
            path.rename(elsewhere / path.name)
        target.rmdir()
    target.symlink_to(elsewhere, target_is_directory=True)
    before = sorted(p.name for p in elsewhere.iterdir())
    with pytest.raises(ConfigError, match=rf"{folder}: is a symbolic link"):
        _run(out, overwrite=True)
    result = CliRunner().invoke(cli, ["report", str(out)])
    assert result.exit_code != 0 and "symbolic link" in str(result.exception)
    assert sorted(p.name for p in elsewhere.iterdir()) == before


def test_resume_sets_foreign_shards_aside_and_says_so(tmp_path):
    out = tmp_path / "run"
    _run(out)
    other = tmp_path / "other"
    run_matrix.run(matrix.parse({**DOCUMENT, "name": "other", "solvers": [{"name": "ie-rnn"}]}),
                   other, executor="serial", progress=None)  # fmt: skip
    (foreign,) = (other / "shards").glob("*.summary.parquet")
    (out / "shards" / foreign.name).write_bytes(foreign.read_bytes())
    result = CliRunner().invoke(cli, ["run", _write(tmp_path), "--out", str(out), "--resume",
                                      "--executor", "serial", "--quiet", "--no-report"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "1 shard files" in result.output and "set-aside" in result.output
    assert (out / "shards" / "set-aside" / foreign.name).read_bytes() == foreign.read_bytes()


def _write(tmp_path: Path) -> str:
    path = tmp_path / "tiny.toml"
    path.write_text(_toml(DOCUMENT))
    return str(path)


def test_complete_only_when_the_tables_hold_every_cell(tmp_path, monkeypatch):
    """If the consolidated rows are fewer than the matrix's cells (shards removed behind
    the run's back), the run is not complete and names the missing cells."""
    original = RunDirectory.consolidate

    def losing_one(self, matrix_hash):
        (first, *_) = sorted(self.shards.glob("*.summary.parquet"))
        first.unlink()
        return original(self, matrix_hash)

    monkeypatch.setattr(RunDirectory, "consolidate", losing_one)
    report = _run(tmp_path / "run")
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert not report.complete and not meta["complete"] and len(meta["lost_cells"]) == 1
    assert "missing" in report.lost[meta["lost_cells"][0]]


def test_resume_with_other_versions_is_refused_unless_asked(tmp_path):
    """A resume after a code or solver change says what changed and refuses to mix
    the two versions' results; --mixed-versions resumes and records both."""
    out = tmp_path / "run"
    _run(out)
    meta = json.loads((out / "meta.json").read_text())
    meta["git_commit"] = "0123456789abcdef"
    meta["solvers"]["exact"]["version"] = "0.0.1"
    (out / "meta.json").write_text(json.dumps(meta))
    (shard, *_) = sorted((out / "shards").glob("*.summary.parquet"))
    shard.unlink()  # one cell to run again
    with pytest.raises(
        ConfigError, match=r"git_commit 0123456789abcdef \(now .*solver exact 0\.0\.1"
    ):
        _run(out, resume=True)
    assert json.loads((out / "meta.json").read_text()) == meta  # nothing written
    report = _run(out, resume=True, mixed_versions=True)
    assert report.complete and len(report.ran) == 1
    recorded = json.loads((out / "meta.json").read_text())
    assert recorded["git_commit"] == "0123456789abcdef" and len(recorded["resumed_with"]) == 1
