"""``ndqp report DIR``: report.md and figures/*.png from a run's tables alone.

The report is a pure function of meta.json, summary.parquet and steps.parquet: it holds
no clock time of its own, so regenerating it from the same tables gives the same file.
It is written atomically, figures first, so a failure leaves no half report. The frames
(main cells, validation rows) are computed first; each section then only renders.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from bench import figures, validation
from bench.matrix import MATRIX_DIR, shipped_names
from bench.report.html import HTML, render_html
from bench.report.limits_section import limits_figures, limits_section
from bench.report.performance_section import performance_section
from bench.report.sections import (
    headline,
    headline_cells,
    limitations_section,
    metadata_section,
    noise_section,
    ranking_section,
    results_section,
)
from bench.report.seeds_section import seeds_section, sweep_figures, swept
from bench.report.validation_section import validation_section
from bench.store import atomic_write_bytes, load_run, load_steps
from problems.errors import ConfigError

REPORT = "report.md"
FIGURES = "figures"


def main_cells(summary: pd.DataFrame) -> pd.DataFrame:
    """The cells of the matrix's main scenarios (role "main"); the validation scenarios
    appear in the Validation section only."""
    return summary[summary["role"] == "main"]


def _figures(
    directory: Path, meta: dict, summary: pd.DataFrame, steps: pd.DataFrame
) -> tuple[list[tuple[str, Path]], list[str]]:
    """The figures of the main cells (title, path) and a sentence for each figure the
    run's cells cannot give (every cell of a scheme stopped at its first step, say)."""
    out = directory / FIGURES
    palette = figures.colours(sorted(summary["solver"].unique()))
    made, missing = [], []
    # Replicates would give the error-norm figure one panel per seed: it shows the
    # first seed of each scenario (the statistics over seeds have the rest).
    first = first_seed_cells(summary)
    several = first is not None
    if several:
        steps = steps[steps["cell"].isin(first)]
    recorded = set(steps["cell"])
    for scheme in sorted(summary["scheme"].unique()):
        words = figures.SCHEME_TITLES.get(scheme, scheme)
        closed = summary[(summary["scheme"] == scheme) & (summary["mode"] == "closed-loop")]
        chosen = headline_cells(closed, scheme) if len(closed) else closed
        cells = {
            title: chosen.loc[name, "cell"]
            for name, title in (("z-rnn", "Z-RNN"), ("ie-rnn", "IE-RNN"))
            if name in chosen.index and chosen.loc[name, "cell"] in recorded
        }
        if cells:
            made.append((
                f"{words}: the paper's panels",
                figures.paper_panels(steps, meta, scheme, cells, out / f"paper_panels_{scheme}.png"),
            ))  # fmt: skip
        if len(closed) and closed["cell"].isin(recorded).any():
            made.append((
                f"{words}: error norm of every solver"
                + (" (the first seed of each scenario)" if several else ""),
                figures.error_norms(steps, scheme, palette, out / f"error_norm_{scheme}.png"),
            ))  # fmt: skip
        if len(figures.timed_steps(steps, scheme)):
            made.append((
                f"{words}: solve time per step",
                figures.solve_times(steps, scheme, palette, out / f"solve_times_{scheme}.png"),
            ))  # fmt: skip
        else:  # every cell of the scheme stopped at its first step, or ran compiled
            missing.append(
                f"{words}: no solve-time figure, no recorded step of the scheme ended ok with "
                "a solve time (the compiled engine times no solve on its own)."
            )
    if len(figures.measured(summary)):
        made.append((
            "Accuracy against solve time",
            figures.accuracy_vs_time(summary, palette, out / "accuracy_vs_time.png"),
        ))  # fmt: skip
    else:
        missing.append(
            "No accuracy figure: no cell has both a median solve time and a median x_err."
        )
    made += sweep_figures(summary, out) + limits_figures(out, summary, steps, palette)
    return made, missing


def first_seed_cells(summary: pd.DataFrame) -> set[str] | None:
    """The cells of the smallest seed of each group of replicates (cells equal in all
    but the seed), or None when no cell has a replicate."""
    frame, own, _ = swept(summary)
    keys = [
        "base_scenario",
        "noise",
        "scale",
        "channel",
        "mode",
        "solver",
        *(f"dim:{d}" for d in own),
    ]
    if (frame.groupby(keys, dropna=False)["seed"].nunique() < 2).all():
        return None
    lowest = frame.groupby(keys, dropna=False)["seed"].transform("min")
    return set(frame.loc[frame["seed"] == lowest, "cell"])


def render(
    directory: Path,
    meta: dict,
    summary: pd.DataFrame,
    figure_list: list[tuple[str, Path]],
    extra_sections: list[str] = (),
    every_cell: pd.DataFrame | None = None,
    missing: list[str] = (),
) -> str:
    """report.md from the main cells ``summary`` (the metadata and the limitations take
    ``every_cell``, validation cells included); ``missing``: a sentence per figure the
    run cannot give, listed after the figures."""
    every_cell = summary if every_cell is None else every_cell
    name = meta.get("matrix_name")
    lines = [
        f"# ndqp-bench report: `{name}`\n",
        f"{meta.get('matrix', {}).get('description', '')}\n",
        f"Regenerate: `ndqp run {_matrix_argument(meta)} --out {directory}` runs the matrix and "
        f"writes this report; `ndqp report {directory}` rewrites it from the tables "
        "(steps.parquet, summary.parquet, meta.json).\n",
        "## Headline\n",
        *[f"- {line}" for line in headline(summary)],
        "",
        metadata_section(meta, every_cell),
        "",
    ]
    if len(summary):  # the main cells' sections (a matrix may hold validation cells only)
        lines += [
            "## Figures\n",
            *[f"### {title}\n\n![{title}]({FIGURES}/{path.name})\n" for title, path in figure_list],
            *[f"- {sentence}" for sentence in missing],
            *([""] if missing else []),
            ranking_section(summary),
            "",
        ]
        seeds = seeds_section(summary)
        lines += [seeds, ""] if seeds else []
        lines += [noise_section(summary), ""]
        limits = limits_section(summary)
        lines += [limits, ""] if limits else []
    lines += [*extra_sections, limitations_section(every_cell, meta), ""]
    if len(summary):  # the per-scenario tables last: the body stays short
        first = first_seed_cells(summary)
        if first is None:
            lines += [results_section(summary), ""]
        else:  # a table per seed would bury the report: the first seed's, and a pointer
            lines += [results_section(summary[summary["cell"].isin(first)], replicates=True), ""]
    return "\n".join(lines)


def _matrix_argument(meta: dict) -> str:
    """How ``ndqp run`` names this run's matrix: a shipped name, or the file's path."""
    source = Path(str(meta.get("matrix_source", "")))
    # a shipped matrix, whichever checkout ran it (bench/matrices/<name>.toml)
    shipped = source.parent.resolve() == MATRIX_DIR.resolve() or source.parts[-3:-1] == (
        "bench",
        "matrices",
    )
    if shipped and source.stem in shipped_names():
        return source.stem
    return str(source)


def write_report(directory: str | Path) -> Path:
    """Write DIR/report.md, DIR/figures/ and DIR/report.html from the run's tables.

    Raises
    ------
    ConfigError
        If a table is missing, truncated or foreign (naming the file); no report is
        written then.
    """
    directory = Path(directory)
    meta, summary = load_run(directory)
    steps = load_steps(directory, meta)
    if not len(summary):
        raise ConfigError(f"{directory}: the run has no finished cell to report")
    main = main_cells(summary)
    figure_list, missing = (
        _figures(directory, meta, main, steps[steps["role"] == "main"]) if len(main) else ([], [])
    )
    extra = [validation_section(summary, meta, validation.load(directory), steps), "",
             performance_section(directory, meta), ""]  # fmt: skip
    text = render(directory, meta, main, figure_list, extra, every_cell=summary, missing=missing)
    # Both pages made before either is written: a failure leaves the previous pair.
    page = render_html(directory, meta, text, figure_list, main, steps[steps["role"] == "main"])
    path = directory / REPORT
    atomic_write_bytes(path, text.encode())
    atomic_write_bytes(directory / HTML, page)
    return path
