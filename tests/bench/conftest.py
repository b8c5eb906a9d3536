"""A quick-matrix run shared by the bench tests (it takes a few seconds)."""

from __future__ import annotations

import pytest

from bench import matrix, run_matrix


@pytest.fixture(scope="session")
def quick_matrix():
    return matrix.load("quick")


@pytest.fixture(scope="session")
def quick_run(quick_matrix, tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / "run"
    return run_matrix.run(quick_matrix, out, executor="serial", progress=None)


@pytest.fixture(scope="session")
def study(tmp_path_factory):
    """The study of tests.bench.helpers.STUDY run through the CLI (report included)."""
    from click.testing import CliRunner

    from bench.cli import cli
    from tests.bench.helpers import STUDY

    root = tmp_path_factory.mktemp("study")
    (root / "study.toml").write_text(STUDY)
    result = CliRunner().invoke(
        cli, ["run", str(root / "study.toml"), "--out", str(root / "run"), "--quiet"]
    )
    assert result.exit_code == 0, result.output
    return root
