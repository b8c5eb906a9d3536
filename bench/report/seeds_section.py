"""Replicates and sweeps: statistics over seeds, and figures along swept dimensions.

Cells that differ only by their seed are replicates. Their swept values come from the
ids :mod:`bench.grid` writes: a scenario's name ends in ``/name=value,...`` and a grid
point's solver label in ``@name=value,...``. For every group of replicates the section
gives, per metric, the median over the seeds and the 5-95 % band of the seeds' values
(``numpy.percentile``, linear interpolation: with 5 seeds close to the min and max),
and each solver's rank by the largest position error, seed by seed, with its median and
range. A run with one seed per cell has no such section (it reads as before).

Figures: for every swept numeric dimension with at least three values (a gain, a solver
parameter, the period...), the metric against that dimension per solver, the median over
seeds with the band shaded; log axes where the values span a decade or more.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bench.markdown import table as md_table

#: Metrics summarised over seeds: column, heading, scale factor.
METRICS = (
    ("pos_err_max", "pos err max [mm]", 1e3),
    ("x_err_median", "x err median", 1.0),
    ("solve_us_median", "solve median [us]", 1.0),
)
#: Added where the run has compiled-engine cells (their time: the whole loop's per step).
COMPILED_METRIC = ("rollout_us_per_step", "compiled rollout [us/step]", 1.0)
_STYLES = ("-", "--", ":", "-.")


def metrics_of(summary: pd.DataFrame) -> tuple[tuple[str, str, float], ...]:
    """:data:`METRICS`, and :data:`COMPILED_METRIC` where a cell ran compiled."""
    compiled = "engine" in summary and (summary["engine"].astype(str) == "compiled").any()
    return (*METRICS, COMPILED_METRIC) if compiled else METRICS


_PAIR = re.compile(r"^([A-Za-z_][\w.]*)=(.+)$")


def dimensions(text: str) -> dict[str, str]:
    """The swept values of one id part ("seed=3,kappa=6" -> {"seed": "3", "kappa": "6"};
    {} for a part that holds none)."""
    out = {}
    for item in text.split(","):
        found = _PAIR.match(item)
        if not found:
            return {}
        out[found.group(1)] = found.group(2)
    return out


def swept(summary: pd.DataFrame) -> tuple[pd.DataFrame, list[str], list[str]]:
    """The cells with their swept dimensions as columns "dim:<name>", the scenario's
    name without them ("base_scenario") and the solver's base label ("base_solver");
    and the names of the scenario's and of the solvers' dimensions (the seed is not one:
    the ``seed`` column is)."""
    frame = summary.copy()
    scenario_parts = [name.rsplit("/", 1) for name in frame["scenario"]]
    scenario_dims = [dimensions(p[-1]) if len(p) > 1 else {} for p in scenario_parts]
    frame["base_scenario"] = [
        p[0] if dims else "/".join(p) for p, dims in zip(scenario_parts, scenario_dims, strict=True)
    ]
    label_parts = [label.split("@", 1) for label in frame["solver"]]
    solver_dims = [dimensions(p[1]) if len(p) > 1 else {} for p in label_parts]
    frame["base_solver"] = [p[0] for p in label_parts]
    own = sorted({k for dims in scenario_dims for k in dims} - {"seed"})
    params = sorted({k for dims in solver_dims for k in dims} - set(own))
    for name in own:
        frame[f"dim:{name}"] = [dims.get(name) for dims in scenario_dims]
    for name in params:
        frame[f"dim:{name}"] = [dims.get(name) for dims in solver_dims]
    return frame, own, params


def _band(values: pd.Series, scale: float) -> str:
    values = values.dropna().to_numpy(dtype=float) * scale
    if not len(values):
        return "–"
    low, mid, high = np.percentile(values, [5, 50, 95])
    return f"{mid:.3g} [{low:.3g}, {high:.3g}]"


def replicate_frame(summary: pd.DataFrame) -> pd.DataFrame:
    """One row per group of replicates (cells equal in everything but the seed) with at
    least two seeds: counts, each metric's median and band, and the rank statistics;
    empty when no cell has a replicate."""
    frame, own, _ = swept(summary)
    problem = ["base_scenario", "noise", "scale", "channel", "mode", *(f"dim:{d}" for d in own)]
    # A cell that did not finish (diverged, failed ...) has metrics over part of the task
    # only: it ranks last among its problem's solvers, and its metrics are left out.
    ok = frame["status"] == "ok"
    frame["rank_key"] = frame["pos_err_max"].where(ok, np.inf)
    frame["rank"] = frame.groupby([*problem, "seed"], dropna=False)["rank_key"].rank(method="min")
    keys = [*problem, "solver"]
    rows = []
    for values, group in frame.groupby(keys, dropna=False, sort=True):
        seeds = group["seed"].nunique()
        if seeds < 2:
            continue
        row = dict(zip(keys, values, strict=True))
        row["seeds"] = seeds
        row["ok"] = int((group["status"] == "ok").sum())
        finished = group[group["status"] == "ok"]
        for column, heading, scale in metrics_of(summary):
            row[heading] = _band(finished[column], scale)
        ranks = group["rank"].dropna()
        row["rank (median, range)"] = (
            f"{ranks.median():g} ({ranks.min():g}-{ranks.max():g})" if len(ranks) else "–"
        )
        rows.append(row)
    return pd.DataFrame(rows)


def seeds_section(summary: pd.DataFrame) -> str:
    """The section, or "" when no cell has a replicate."""
    frame = replicate_frame(summary)
    if not len(frame):
        return ""
    renamed = frame.rename(columns={"base_scenario": "scenario"})
    renamed = renamed.rename(columns={c: c[4:] for c in frame.columns if c.startswith("dim:")})
    columns = ["scenario", "noise", "scale", "mode", "solver",
               *[c[4:] for c in frame.columns if c.startswith("dim:")],
               "seeds", "ok", *[h for _, h, _ in metrics_of(summary)], "rank (median, range)"]  # fmt: skip
    rows = renamed[columns].itertuples(index=False)
    return "\n".join(
        [
            "## Statistics over seeds\n",
            f"{len(frame)} groups of cells differ only by their seed ({int(frame['seeds'].max())} "
            "seeds at most). Each metric: the median over the seeds and, in brackets, the 5-95 % "
            "band of the seeds' values (percentiles with linear interpolation). Rank: each "
            "solver's place by the largest position error among the solvers of the same "
            "problem and seed (a cell that did not finish ranks last), median and range over "
            "the seeds; the metrics are over the finished (ok) cells only.\n",
            md_table(columns, rows),
        ]
    )


def seed_band(line: pd.DataFrame) -> pd.DataFrame:
    """One line of a sweep figure: at each swept value ``x``, the median and the 5-95 %
    band (columns median, low, high) of the seeds' largest position errors [m]."""
    return line.groupby("x")["pos_err_max"].agg(
        median="median",
        low=lambda v: np.percentile(v, 5),
        high=lambda v: np.percentile(v, 95),
    )


def sweep_figures(summary: pd.DataFrame, out: Path) -> list[tuple[str, Path]]:
    """One figure per swept numeric dimension with at least three values: the largest
    position error against it, one panel per scenario (robots never share a line), one
    line per solver and combination of the other swept values, the median over seeds
    with the 5-95 % band shaded."""
    from bench.figures import colours, save

    frame, own, params = swept(summary)
    made = []
    for name in [*own, *params]:
        values = pd.to_numeric(frame[f"dim:{name}"], errors="coerce")
        if values.nunique() < 3:
            continue
        # finished cells only (a diverged cell's metrics cover part of the task)
        data = frame.assign(x=values).dropna(subset=["x"])
        data = data[data["status"] == "ok"]
        if not len(data):  # every cell along it stopped early (infeasible at step 1, say)
            continue
        others = [f"dim:{d}" for d in [*own, *params] if d != name]
        panels = sorted(data["base_scenario"].unique())
        cols = min(2, len(panels))
        rows = -(-len(panels) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 3.6 * rows), squeeze=False)
        # one palette over the figure's labels: labels outside the registry stay distinct
        palette = colours(sorted(data["base_solver" if name in params else "solver"].unique()))
        for ax, panel in zip(axes.flat, panels, strict=False):
            mine = data[data["base_scenario"] == panel]
            line_keys = [
                "base_solver" if name in params else "solver",
                "noise",
                "scale",
                "mode",
                *others,
            ]
            styles = Counter()  # lines of one solver share its colour: vary the style
            for key, line in mine.groupby(line_keys, dropna=False, sort=True):
                stats = seed_band(line)
                label = _line_label(key, line_keys)
                colour = palette[key[0]]
                style = _STYLES[styles[key[0]] % len(_STYLES)]
                styles[key[0]] += 1
                ax.plot(
                    stats.index,
                    1e3 * stats["median"],
                    marker="o",
                    color=colour,
                    label=label,
                    ls=style,
                )
                ax.fill_between(
                    stats.index, 1e3 * stats["low"], 1e3 * stats["high"], color=colour, alpha=0.2
                )
            ticks = sorted(mine["x"].unique())
            if ticks[0] > 0 and ticks[-1] / ticks[0] >= 10:
                ax.set_xscale("log")
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
            ax.set_title(panel, fontsize=9)
            ax.set_xlabel(name)
            ax.set_ylabel("max position error [mm]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        for ax in list(axes.flat)[len(panels) :]:
            ax.set_visible(False)
        fig.suptitle(f"Max position error against {name}: median over seeds, 5-95 % band")
        fig.tight_layout()
        path = save(fig, out / f"sweep_{re.sub(r'[^A-Za-z0-9_]+', '_', name)}.png")
        made.append((f"Max position error against {name}", path))
    return made


def _line_label(key: tuple, names: list[str]) -> str:
    """A line's legend entry: the solver, then the values that differ from line to line."""
    parts = [str(key[0])]
    for name, value in zip(names[1:], key[1:], strict=True):
        if name == "noise":
            parts.append(str(value))
        elif name == "scale":
            parts.append(f"x{value:g}")
        elif name == "mode":
            parts.append(str(value))
        elif value is not None and value == value:
            parts.append(f"{name[4:]}={value}")
    return ", ".join(parts)
