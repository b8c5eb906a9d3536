"""``ndqp show``: a run's summary table as text, Markdown, CSV or JSON, filtered."""

from __future__ import annotations

import click

import solvers
from bench.cli_run import _modes, _split
from problems.errors import ConfigError

_SHOW_COLUMNS = ["cell", "steps", "failures", "pos_err_max", "pos_err_final", "x_err_max",
                 "residual_final", "drift_final", "solve_us_median", "solve_us_p99", "status"]  # fmt: skip


@click.command("show")
@click.argument("directory", type=click.Path(file_okay=False))
@click.option("--format", "fmt", type=click.Choice(["text", "md", "csv", "json"]), default="text",
              show_default=True, help="How to print the table.")  # fmt: skip
@click.option("--solvers", "solver_filter", default=None, help="Comma-separated solver labels.")
@click.option("--schemes", "scheme_filter", default=None, help="Comma-separated scheme names.")
@click.option("--modes", "mode_filter", default=None, callback=_modes,
              help="closed-loop, lockstep or both (comma-separated).")  # fmt: skip
@click.option(
    "--status", "status_filter", default=None, help="Comma-separated statuses (ok, failed, ...)."
)
@click.option("--columns", "column_list", default=None,
              help="Comma-separated summary columns (default: the main ones).")  # fmt: skip
def show_command(directory: str, fmt: str, solver_filter, scheme_filter, mode_filter, status_filter,
                 column_list) -> None:  # fmt: skip
    """Print the summary table of a run DIRECTORY.

    \b
    Examples:
      ndqp show runs/latest
      ndqp show runs/latest --solvers exact,ie-rnn --modes lockstep --format md
      ndqp show runs/latest --status failed,diverged --columns cell,status,message --format csv
    """
    import pandas as pd

    from bench.store import load_run

    meta, summary = load_run(directory)
    columns = _split(column_list) or _SHOW_COLUMNS
    unknown = [c for c in columns if c not in summary.columns]
    if unknown:
        raise ConfigError(
            f"--columns: {', '.join(unknown)} not in the summary; it has: {', '.join(summary.columns)}"
        )
    statuses = _split(status_filter)
    bad = [x for x in statuses or [] if x not in solvers.STATUSES]
    if bad:
        raise ConfigError(
            f"--status: {', '.join(map(repr, bad))}; valid: {', '.join(solvers.STATUSES)}"
        )
    if statuses:  # a status no cell has is an answer (none), not an error
        summary = summary[summary["status"].isin(statuses)]
    for flag, column, wanted in (("--solvers", "solver", _split(solver_filter)),
                                 ("--schemes", "scheme", _split(scheme_filter)),
                                 ("--modes", "mode", mode_filter)):  # fmt: skip
        if wanted:
            present = sorted(summary[column].unique())
            missing = [w for w in wanted if w not in present]
            if missing:
                raise ConfigError(
                    f"{flag}: {', '.join(map(repr, missing))} not in this run; it has: {', '.join(present)}"
                )
            summary = summary[summary[column].isin(wanted)]
    table = summary[columns]
    if fmt == "csv":
        click.echo(table.to_csv(index=False), nl=False)
        return
    if fmt == "json":
        click.echo(table.to_json(orient="records", indent=1))
        return
    if fmt == "md":
        from bench.markdown import number
        from bench.markdown import table as md_table

        rows = (
            [number(v) if isinstance(v, float) else v for v in row]
            for row in table.itertuples(index=False)
        )
        click.echo(md_table(columns, rows))
        return
    click.echo(f"{meta.get('matrix_name')} (hash {meta.get('matrix_hash')}), started {meta.get('started')}, "
               f"complete: {meta.get('complete')}")  # fmt: skip
    with pd.option_context(
        "display.width", 250, "display.max_colwidth", 90, "display.max_rows", None
    ):
        click.echo(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
