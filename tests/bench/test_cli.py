"""The ndqp command line: version, listings, one-line user errors."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from bench import __version__
from bench.cli import cli


def test_version():
    result = CliRunner().invoke(cli, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output and __version__ != "0+unknown"


def test_list_everything():
    result = CliRunner().invoke(cli, ["list"])
    assert result.exit_code == 0
    for name in ("jaco2", "starfish", "butterfly", "repetitive-motion", "hybrid-torque",
                 "harmonic", "zhang-li"):  # fmt: skip
        assert name in result.output


def test_list_one_kind():
    result = CliRunner().invoke(cli, ["list", "paths"])
    assert result.exit_code == 0
    assert "lissajous" in result.output and "jaco2" not in result.output


def test_unknown_listing_is_a_one_line_error():
    completed = subprocess.run(
        [sys.executable, "-m", "bench.cli", "list", "wombats"], capture_output=True, text=True
    )
    assert completed.returncode == 2
    assert "Traceback" not in completed.stderr
    assert "wombats" in completed.stderr and "robots" in completed.stderr


def test_list_solvers_shows_kind_and_version():
    result = CliRunner().invoke(cli, ["list", "solvers"])
    assert result.exit_code == 0
    lines = {line.split()[0]: line for line in result.output.splitlines()[1:]}
    assert "neural" in lines["ie-rnn"] and "conventional-warm" in lines["osqp"]
    assert "conventional-cold" in lines["qpsolvers:osqp"]
    import osqp

    assert osqp.__version__ in lines["osqp"]
