"""The ``ndqp`` command line."""

from __future__ import annotations

import sys

import click

import solvers
from bench import __version__
from problems import noise, paths, robots, schemes, synthetic
from problems.errors import ConfigError

_LISTS = {
    "robots": (robots.REGISTRY, "robot"),
    "paths": (paths.REGISTRY, "path"),
    "schemes": (schemes.REGISTRY, "scheme"),
    "noises": (noise.REGISTRY, "noise kind"),
    "synthetic": (synthetic.REGISTRY, "synthetic problem"),
}


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="ndqp")
def cli() -> None:
    """ndqp-bench: neural-dynamics against conventional QP solvers on robot control QPs."""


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


@cli.command("list")
@click.argument("what", required=False, type=click.Choice(sorted([*_LISTS, "solvers"])))
def list_command(what: str | None) -> None:
    """List what can be benchmarked (default: everything)."""
    for key in [what] if what else sorted([*_LISTS, "solvers"]):
        if key == "solvers":
            _list_solvers()
            continue
        registry, _ = _LISTS[key]
        click.echo(f"{key}:")
        width = max(len(name) for name in registry.names())
        for name in registry.names():
            click.echo(f"  {name:<{width}}  {registry.describe(name)}")


def main() -> None:
    """Entry point: user errors print one line and exit with status 2."""
    try:
        cli.main(standalone_mode=True)
    except ConfigError as exc:
        click.echo(f"ndqp: error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
