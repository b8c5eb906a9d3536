"""The ``ndqp`` command line.

    ndqp run [MATRIX] --out DIR [--jobs N] [--executor serial|process|dask] ...
    ndqp show DIR
    ndqp list [solvers|robots|paths|schemes|noises|matrices|synthetic]

User errors print one line per problem (``ndqp: error: ...``) and exit with status 2;
an interrupted run exits with 130 and says how to resume; a run with lost cells exits 1.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click

import solvers
from bench import __version__
from bench import matrix as matrices
from bench.cli_run import DEFAULT_OUT, run_command, write_report_locked
from bench.cli_show import show_command
from problems import noise, paths, robots, schemes, synthetic
from problems.errors import ConfigError

_REGISTRIES = {
    "robots": robots.REGISTRY,
    "paths": paths.REGISTRY,
    "schemes": schemes.REGISTRY,
    "noises": noise.REGISTRY,
    "synthetic": synthetic.REGISTRY,
}
_LISTS = sorted([*_REGISTRIES, "solvers", "matrices"])


#: Show the traceback of an unexpected error (--debug, or NDQP_DEBUG=1).
_DEBUG = {"on": bool(os.environ.get("NDQP_DEBUG")), "argv": []}


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="ndqp")
@click.option("--debug", is_flag=True, help="Show the traceback of an unexpected error.")
def cli(debug: bool) -> None:
    """ndqp-bench: neural-dynamics against conventional QP solvers on robot control QPs."""
    _DEBUG["on"] |= debug
    if not {"--help", "-h"} & set(_DEBUG["argv"]):  # help works with broken plugins
        solvers.check_plugins()


def _list_solvers() -> None:
    rows = solvers.info()
    width = max(len(row.name) for row in rows)
    click.echo("solvers:")
    for row in rows:
        if row.available:
            state = row.version
        else:
            state = (
                f"not installed: pip install 'ndqp-bench[{row.extra}]'"
                if row.extra
                else row.missing
            )
        click.echo(f"  {row.name:<{width}}  {row.kind:<17}  {state:<10}  {row.description}")


def _list_matrices() -> None:
    click.echo("matrices:")
    for name in matrices.shipped_names():
        loaded = matrices.load(name)
        click.echo(f"  {name:<6}  {len(loaded.cells):>4} cells  {loaded.description}")


@cli.command("list")
@click.argument("what", required=False, type=click.Choice(_LISTS))
def list_command(what: str | None) -> None:
    """List what can be benchmarked (default: everything)."""
    for key in [what] if what else _LISTS:
        if key == "solvers":
            _list_solvers()
        elif key == "matrices":
            _list_matrices()
        else:
            registry = _REGISTRIES[key]
            click.echo(f"{key}:")
            width = max(len(name) for name in registry.names())
            for name in registry.names():
                click.echo(f"  {name:<{width}}  {registry.describe(name)}")


cli.add_command(run_command)
cli.add_command(show_command)


@cli.command("schema")
def schema_command() -> None:
    """Print the JSON Schema of a matrix file (for editor completion; the shipped copy is
    bench/matrices/matrix.schema.json, used with `#:schema ./matrix.schema.json`)."""
    from bench.matrix_schema import json_schema

    click.echo(json_schema(), nl=False)


@cli.command("report")
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--readme", type=click.Path(dir_okay=False), default=None,
              help="Also rewrite this README's results block from the run.")  # fmt: skip
def report_command(directory: str, readme: str | None) -> None:
    """Write DIRECTORY/report.md, report.html and figures/ from a run's tables."""
    from bench.report import update_readme

    if readme and not Path(readme).is_file():
        raise ConfigError(f"--readme {readme}: no such file; give the README to update")
    write_report_locked(directory)
    if readme:
        changed = update_readme(readme, directory)
        click.echo(f"{readme}: results block {'updated' if changed else 'already up to date'}")


@cli.command("perf")
@click.option(
    "--out", default=DEFAULT_OUT, show_default=True, help="Run directory; figures go to OUT/perf/."
)
@click.option("--no-cores", is_flag=True, help="Skip the multi-process and Dask measurements.")
def perf_command(out: str, no_cores: bool) -> None:
    """Measure the suite's own costs as ratios (pose, neural step, adapters, harness,
    real-time factor, scaling) and write OUT/perf/perf.csv and perf.md."""
    from bench import run_files, run_lock
    from bench.perf import main as perf_main
    from bench.store import load_run

    load_run(out)  # a run directory: its report shows these figures beside its results
    with run_lock.hold(out, "perf"), run_files.tracking(out):
        run_files.refuse_links(Path(out))
        perf_main(out, cores=not no_cores)


@cli.command("validate")
@click.argument("directory", type=click.Path(file_okay=False))
def validate_command(directory: str) -> None:
    """Compute DIRECTORY/validation.json (theory on the synthetic problem, the authors'
    simulation) and rewrite the report with its Validation section."""
    from bench import run_files, run_lock
    from bench.store import load_run
    from bench.validation import compute

    load_run(directory)  # a clear error for a directory that holds no run
    with run_lock.hold(directory, "validate"), run_files.tracking(directory):
        click.echo(f"validation: {compute(directory)}")
    write_report_locked(directory)


@cli.command("compare")
@click.argument("first", type=click.Path(file_okay=False))
@click.argument("second", type=click.Path(file_okay=False))
@click.option("--rtol", type=float, default=0.0, show_default=True,
              help="Relative tolerance of numeric columns (0: exact).")  # fmt: skip
@click.option("--common", is_flag=True,
              help="Compare only the cells both runs have (a matrix that gained scenarios).")  # fmt: skip
def compare_command(first: str, second: str, rtol: float, common: bool) -> None:
    """Compare two run directories' tables, timing columns left out; exit 1 if they differ."""
    from bench.compare import compare_runs

    differences = compare_runs(first, second, rtol, common)
    for difference in differences:
        click.echo(f"{difference.table}: {difference.column or '-'}: {difference.detail}")
    if any(not difference.note for difference in differences):
        sys.exit(1)
    click.echo("same results (timing columns aside)")


#: Exit status of an unexpected internal error (EX_SOFTWARE).
INTERNAL_ERROR = 70


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors print their lines and exit with status 2; an unexpected
    error says that it is one (status 70) and how to see its traceback."""
    _DEBUG["argv"] = list(sys.argv[1:] if argv is None else argv)
    try:
        cli.main(args=argv, prog_name="ndqp", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("ndqp: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        click.echo(f"ndqp: error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except ConfigError as exc:
        for line in str(exc).splitlines():
            click.echo(f"ndqp: error: {line}", err=True)
        sys.exit(2)
    except OSError as exc:  # the environment: a path, a disk, a permission
        if _DEBUG["on"]:
            raise
        where = f"{os.fsdecode(exc.filename)}: " if exc.filename is not None else ""
        click.echo(f"ndqp: error: {where}{exc.strerror or exc}", err=True)
        sys.exit(2)
    except UnicodeError as exc:
        if _DEBUG["on"]:
            raise
        click.echo(f"ndqp: error: a path or name is not valid UTF-8 ({exc.reason}); "
                   "rename it or choose another", err=True)  # fmt: skip
        sys.exit(2)
    except Exception as exc:
        if _DEBUG["on"]:
            raise
        click.echo(
            f"ndqp: internal error: {type(exc).__name__}: {exc}. This is a bug in ndqp-bench: "
            "please report it with the command line; `ndqp --debug ...` (or NDQP_DEBUG=1) "
            "shows the traceback",
            err=True,
        )
        sys.exit(INTERNAL_ERROR)


if __name__ == "__main__":
    main()
