"""One line for every error a user can cause, never a traceback (the hostile probe's
cases): paths that cannot hold a run, damaged metadata, bad options, broken plugins;
and an unexpected error says it is one and how to see its traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench import cli as cli_module
from bench.cli import main

ROOT = Path(__file__).parents[2]


def _ndqp(*args, env=None, cwd=ROOT) -> subprocess.CompletedProcess:
    """ndqp in a child process (bytes arguments allowed), its output as text."""
    return subprocess.run([sys.executable, "-c", "import bench.cli; bench.cli.main()", *args],
                          capture_output=True, cwd=cwd, env={**os.environ, **(env or {})},
                          timeout=300)  # fmt: skip


class _Done:
    """What an in-process ``main(args)`` did: its exit status and its stderr (bytes)."""

    def __init__(self, args, capsys) -> None:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            self.returncode = 0
        except SystemExit as stopped:
            self.returncode = stopped.code or 0
        self.stderr = capsys.readouterr().err.encode()


def _one_line(done, status: int, *words: str) -> str:
    err = done.stderr.decode(errors="replace")
    assert done.returncode == status, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, err
    return err


def _quick(out, *more) -> list:
    return ["run", "quick", "--out", str(out), "--duration", "0.02", "--quiet", "--executor",
            "serial", *more]  # fmt: skip


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("under-a-file", ["Not a directory"]),
        ("dangling-link", ["symbolic link"]),
        ("proc", ["/proc/"]),
        ("too-long", ["File name too long"]),
    ],
)
def test_an_out_that_cannot_hold_a_run_is_one_line(tmp_path, case, words, capsys):
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "missing")
    out = {
        "under-a-file": tmp_path / "file.txt" / "run",
        "dangling-link": tmp_path / "link",
        "proc": Path("/proc/ndqp-test/run"),
        "too-long": tmp_path / ("x" * 300),
    }[case]
    _one_line(_Done(_quick(out), capsys), 2, *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "link"]


def test_a_path_that_is_not_utf8_is_one_line(tmp_path):
    out = os.fsencode(tmp_path) + b"/run-\xff"
    done = _ndqp(b"run", b"quick", b"--out", out, b"--duration", b"0.02", b"--quiet")
    err = done.stderr.decode(errors="replace")
    assert "Traceback" not in err, err
    # either it runs (the path is only bytes to the file system) or it says why not
    assert done.returncode == 0 or len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("content", [b"[]", b"null", b"{}", b'{"matrix_hash": 1', b"\xff\xfe"])
def test_a_damaged_meta_json_is_one_line_for_every_command(tmp_path, content, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "meta.json").write_bytes(content)
    for args in (_quick(out, "--resume"), ["report", str(out)], ["show", str(out)],
                 ["validate", str(out)], ["perf", "--out", str(out), "--no-cores"]):  # fmt: skip
        _one_line(_Done(args, capsys), 2, "meta.json")
    assert (out / "meta.json").read_bytes() == content  # nothing overwritten


def test_report_readme_to_a_missing_file_and_perf_without_a_run(tmp_path, quick_run, capsys):
    readme = ["report", quick_run.directory, "--readme", tmp_path / "NOPE.md"]
    _one_line(_Done(readme, capsys), 2, "NOPE.md", "no such file")
    (tmp_path / "a-file").write_text("x")
    _one_line(_Done(["perf", "--out", tmp_path / "a-file"], capsys), 2, "a-file")
    (tmp_path / "empty").mkdir()
    _one_line(_Done(["perf", "--out", tmp_path / "empty"], capsys), 2, "meta.json")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--executor", "dask", "--scheduler", "not a url"], ["--scheduler"]),
        (["--connect-timeout", "-1"], ["--connect-timeout"]),
        (["--jobs", "0"], ["--jobs"]),
    ],
)
def test_bad_options_are_one_line(tmp_path, args, words, capsys):
    _one_line(_Done(_quick(tmp_path / "run", *args), capsys), 2, *words)
    assert not (tmp_path / "run").exists()


def test_a_broken_plugin_leaves_help_working_and_stops_a_run_in_one_line(tmp_path):
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('plugin bug')\n")
    env = {"NDQP_PLUGINS": "broken_plugin", "PYTHONPATH": f"{tmp_path}:{ROOT}"}
    for args in (["--help"], ["run", "--help"]):
        helped = _ndqp(*args, env=env)
        assert helped.returncode == 0 and b"Usage" in helped.stdout, helped.stderr
    _one_line(_ndqp(*_quick(tmp_path / "run"), env=env), 2, "NDQP_PLUGINS", "broken_plugin",
              "plugin bug")  # fmt: skip
    _one_line(_ndqp("list", "solvers", env={**env, "NDQP_PLUGINS": "no_such_module"}), 2,
              "no_such_module")  # fmt: skip


def test_an_unexpected_error_says_it_is_one_and_how_to_see_the_traceback(monkeypatch, capsys):
    def broken() -> None:
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli_module, "_list_solvers", broken)
    monkeypatch.setitem(cli_module._DEBUG, "on", False)
    with pytest.raises(SystemExit) as stopped:
        main(["list", "solvers"])
    err = capsys.readouterr().err
    assert stopped.value.code == cli_module.INTERNAL_ERROR
    assert "internal error: RuntimeError: a bug" in err and "--debug" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(RuntimeError, match="a bug"):
        main(["--debug", "list", "solvers"])


def test_a_refused_run_writes_nothing(tmp_path, capsys):
    """A refused run writes nothing: the directory of another matrix's run is intact."""
    out = tmp_path / "run"
    _Done(_quick(out, "--no-report"), capsys)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    _one_line(
        _ndqp("run", "paper", "--out", str(out), "--resume", "--quiet"), 2, "runs are never mixed"
    )
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert {k: v for k, v in after.items() if k != ".ndqp.lock"} == {
        k: v for k, v in before.items() if k != ".ndqp.lock"
    }
    assert json.loads(after["meta.json"])["matrix_name"] == "quick"


def test_runaway_work_is_refused_through_the_cli_and_jobs_are_capped(tmp_path, capsys):
    """The probe's --period 1e-300 grew to 24 GB: the run is refused before anything is
    written, with its numbers; --jobs above the cores is capped with a warning."""
    out = tmp_path / "run"
    err = _one_line(_Done(["run", "quick", "--out", out, "--period", "1e-9"], capsys), 2,
                    "steps", "GB", "--yes")  # fmt: skip
    assert "2.1e+10 steps" in err and not out.exists()
    capped = _Done(["run", "quick", "--out", out, "--jobs", "4096", "--dry-run"], capsys)
    err = capped.stderr.decode()
    assert capped.returncode == 0 and "warning: --jobs 4096 is more than" in err, err
