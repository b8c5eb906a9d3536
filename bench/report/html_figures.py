"""Interactive (plotly) versions of the report's main figures, for report.html.

Each is drawn from the same frames as its PNG (:func:`bench.report.document._figures`):
the main cells, the first seed of each group of replicates for the lines over time, the
same colour per solver (:func:`bench.figures.colours`) and log axes where the PNG has
them. :func:`interactive` maps a PNG's file name to the figure that replaces it in the
page. The lines over time keep at most :data:`MAX_POINTS` points each (evenly spaced
samples, the first and the last kept), in single precision: the page stays small.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from bench import figures
from bench.report.seeds_section import _STYLES, _line_label, seed_band, swept

#: Points kept per line over time.
MAX_POINTS = 500
#: matplotlib's line styles as plotly's dashes.
DASHES = {"-": "solid", "--": "dash", ":": "dot", "-.": "dashdot"}
_TEMPLATE = "plotly_white"
_FONT = {"family": "DejaVu Sans, Arial, sans-serif", "size": 12}
FLOOR = 1e-17  # where an exact x err is drawn on a log axis (as the PNG)


def css(colour: tuple) -> str:
    """A matplotlib colour (r, g, b in 0..1) as CSS ``rgb(...)``."""
    r, g, b = (round(255 * float(c)) for c in colour[:3])
    return f"rgb({r},{g},{b})"


def translucent(colour: tuple, alpha: float) -> str:
    r, g, b = (round(255 * float(c)) for c in colour[:3])
    return f"rgba({r},{g},{b},{alpha:g})"


def decimate(x: np.ndarray, y: np.ndarray, limit: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """At most ``limit`` evenly spaced samples of (x, y), the first and the last kept."""
    if len(x) <= limit:
        return x, y
    keep = np.unique(np.linspace(0, len(x) - 1, limit).round().astype(int))
    return x[keep], y[keep]


def _f32(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float32)


def interactive(summary: pd.DataFrame, steps: pd.DataFrame) -> dict[str, Callable[[], go.Figure]]:
    """PNG file name -> a function that draws its interactive figure; ``summary`` and
    ``steps`` are the report's main cells and their steps (as given to ``_figures``)."""
    from bench.report.document import first_seed_cells  # document imports this module

    if not len(summary):
        return {}
    palette = figures.colours(sorted(summary["solver"].unique()))
    first = first_seed_cells(summary)
    lines = steps if first is None else steps[steps["cell"].isin(first)]
    out: dict[str, Callable[[], go.Figure]] = {}
    for scheme in sorted(summary["scheme"].unique()):
        out[f"error_norm_{scheme}.png"] = lambda s=scheme: error_norms(lines, s, palette)
        out[f"solve_times_{scheme}.png"] = lambda s=scheme: solve_times(lines, s, palette)
    out["accuracy_vs_time.png"] = lambda: accuracy_vs_time(summary, palette)
    frame, own, params = swept(summary)
    for name in [*own, *params]:
        if pd.to_numeric(frame[f"dim:{name}"], errors="coerce").nunique() >= 3:
            key = f"sweep_{re.sub(r'[^A-Za-z0-9_]+', '_', name)}.png"
            out[key] = lambda n=name: sweep(frame, own, params, n)
    return out


def _layout(fig: go.Figure, title: str, height: int) -> go.Figure:
    fig.update_layout(
        title={"text": title, "x": 0.01, "xanchor": "left"},
        template=_TEMPLATE,
        font=_FONT,
        height=height,
        margin={"l": 70, "r": 20, "t": 80, "b": 60},
        hoverlabel={"namelength": -1},
        legend={"itemclick": "toggle", "itemdoubleclick": "toggleothers"},
    )
    return fig


def _noise_title(scenario: str, kind: str, scale: float, channel: str, several: bool) -> str:
    title = "no noise" if kind == "none" else f"{kind} x{scale:g} ({channel})"
    return f"{scenario}: {title}" if several else title


def error_norms(steps: pd.DataFrame, scheme: str, palette: dict) -> go.Figure:
    """Position-error norm over time of every solver, one panel per scenario and noise
    (closed loop), log y; one legend entry per solver toggles it in every panel."""
    data = steps[(steps["scheme"] == scheme) & (steps["mode"] == "closed-loop")]
    panels = data[["scenario", "noise", "scale", "channel"]].drop_duplicates()
    several = panels["scenario"].nunique() > 1
    noises = sorted(panels.itertuples(index=False, name=None))
    columns = max(1, min(3, len(noises)))
    rows = max(1, -(-len(noises) // columns))
    titles = [_noise_title(*key, several) for key in noises]
    fig = make_subplots(rows=rows, cols=columns, subplot_titles=titles,
                        vertical_spacing=min(0.12, 0.6 / rows), horizontal_spacing=0.07)  # fmt: skip
    shown = set()
    for i, (scenario, kind, scale, channel) in enumerate(noises):
        row, col = i // columns + 1, i % columns + 1
        subset = data[(data["scenario"] == scenario) & (data["noise"] == kind)
                      & (data["scale"] == scale) & (data["channel"] == channel)]  # fmt: skip
        for k, label in enumerate(sorted(subset["solver"].unique())):
            line = subset[subset["solver"] == label].sort_values("t")
            t, err = decimate(line["t"].to_numpy(), 1e3 * line["pos_err"].to_numpy())
            style = figures._LINE_STYLES[k % len(figures._LINE_STYLES)][0]
            fig.add_trace(go.Scatter(
                x=_f32(t), y=_f32(err), mode="lines", name=label, legendgroup=label,
                showlegend=label not in shown,
                line={"color": css(palette[label]), "width": 1.4, "dash": DASHES[style]},
                hovertemplate="%{fullData.name}<br>t = %{x:.3f} s<br>error = %{y:.3g} mm<extra></extra>",
            ), row=row, col=col)  # fmt: skip
            shown.add(label)
        positive = subset.loc[subset["pos_err"] > 0, "pos_err"]
        decades = np.log10(positive.max() / positive.min()) if len(positive) else 0.0
        # plain numbers (as the PNG's plain_log_ticks), a label per decade when they span two
        fig.update_yaxes(type="log", tickformat="~g", dtick=1 if decades >= 2 else None,
                         title_text="||F(q) - R(t)|| [mm]" if col == 1 else None, row=row, col=col)  # fmt: skip
        last = i + columns >= len(noises)  # no panel below: the column's axis title
        fig.update_xaxes(title_text="t [s]" if last else None, row=row, col=col)
    title = f"{figures.SCHEME_TITLES.get(scheme, scheme)}: error norm over time, closed loop, every solver"
    return _layout(fig, title, 130 + 290 * rows)


def _box_stats(values: np.ndarray) -> dict:
    """matplotlib's box: quartiles (linear percentiles), whiskers at the furthest points
    within 1.5 IQR, the points beyond them as fliers."""
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    iqr = q3 - q1
    inside = values[(values >= q1 - 1.5 * iqr) & (values <= q3 + 1.5 * iqr)]
    low, high = (inside.min(), inside.max()) if len(inside) else (q1, q3)
    fliers = np.sort(values[(values < low) | (values > high)])
    if len(fliers) > MAX_POINTS:  # evenly over the sorted fliers: the extremes stay
        fliers = fliers[np.unique(np.linspace(0, len(fliers) - 1, MAX_POINTS).round().astype(int))]
    return {"q1": q1, "median": median, "q3": q3, "low": low, "high": high, "fliers": fliers}


def solve_times(steps: pd.DataFrame, scheme: str, palette: dict) -> go.Figure:
    """Per-step solve time per solver (all recorded ok steps of the scheme): boxes from
    the same statistics as the PNG's, fliers as points, log x."""
    data = steps[(steps["scheme"] == scheme) & (steps["status"] == "ok")]
    labels = sorted(
        data["solver"].unique(), key=lambda s: data.loc[data["solver"] == s, "solve_s"].median()
    )
    fig = go.Figure()
    for label in labels:
        stats = _box_stats(data.loc[data["solver"] == label, "solve_s"].to_numpy() * 1e6)
        colour = css(palette[label])
        fig.add_trace(go.Box(
            y=[label], q1=[stats["q1"]], median=[stats["median"]], q3=[stats["q3"]],
            lowerfence=[stats["low"]], upperfence=[stats["high"]], orientation="h", name=label,
            legendgroup=label, fillcolor=colour, line={"color": "black", "width": 1},
            hoverinfo="x+name", showlegend=False,
        ))  # fmt: skip
        if len(stats["fliers"]):
            fig.add_trace(go.Scatter(
                x=_f32(stats["fliers"]), y=[label] * len(stats["fliers"]), mode="markers",
                marker={"color": colour, "size": 4, "opacity": 0.5}, legendgroup=label,
                name=label, showlegend=False, hovertemplate="%{y}<br>%{x:.3g} us<extra>flier</extra>",
            ))  # fmt: skip
    fig.update_xaxes(type="log", title_text="solve time per step [us] (log scale)")
    fig.update_yaxes(categoryorder="array", categoryarray=labels)
    title = f"{figures.SCHEME_TITLES.get(scheme, scheme)}: solve time per step, every recorded step"
    return _layout(fig, title, 140 + 34 * len(labels))


_MARKERS = {
    "neural": ("star", "neural"),
    "conventional-warm": ("square", "conventional, warm"),
    "other": ("circle", "conventional, cold"),
}


def accuracy_vs_time(summary: pd.DataFrame, palette: dict) -> go.Figure:
    """Median x err against median solve time, one point per solver, one panel per
    scheme (its representative problem, as the PNG), log axes; a cell that did not end
    ok is hollow, its status after its label."""
    summary = figures.measured(summary)  # the PNG's points: those a log axis can place
    schemes = sorted(summary["scheme"].unique())
    panels = [figures.representative(summary[summary["scheme"] == s]) for s in schemes]
    titles = []
    for rows in panels:
        first = rows.iloc[0]
        where = figures.SCHEME_TITLES.get(first["scheme"], first["scheme"])
        titles.append(f"{where}, {first['mode']}, {figures._noise_words(first)}")
    fig = make_subplots(rows=1, cols=len(panels), subplot_titles=titles, horizontal_spacing=0.08)
    shown = set()
    for col, rows in enumerate(panels, start=1):
        x = np.log10(rows["solve_us_median"].clip(lower=1e-3).to_numpy(dtype=float))
        y = np.log10(np.maximum(rows["x_err_median"].to_numpy(dtype=float), FLOOR))
        ok = (rows["status"] == "ok").to_numpy()
        labels = [s if good else f"{s} ({status})"
                  for s, status, good in zip(rows["solver"], rows["status"], ok, strict=True)]  # fmt: skip
        xr, yr = _padded(x, 0.12), _padded(y, 0.08)
        places = _label_places(x, y, labels, xr, yr, 740 / len(panels), 380)  # about
        for i, (_, row) in enumerate(rows.iterrows()):
            kind = row["kind"] if row["kind"] in _MARKERS else "other"
            fig.add_trace(go.Scatter(
                x=[row["solve_us_median"]], y=[10 ** y[i]], mode="markers+text", text=[labels[i]],
                textposition=places[i], textfont={"size": 10}, name=row["solver"],
                legendgroup=row["solver"], showlegend=row["solver"] not in shown,
                marker={"symbol": _MARKERS[kind][0] + ("" if ok[i] else "-open"), "size": 13,
                        "color": css(palette[row["solver"]]), "line": {"color": "black", "width": 0.6}},
                customdata=[[_MARKERS[kind][1], row["x_err_median"]]],
                hovertemplate=f"{labels[i]}<br>%{{customdata[0]}}<br>solve median = %{{x:.3g}} us"
                "<br>x err median = %{customdata[1]:.3g}<extra></extra>",
            ), row=1, col=col)  # fmt: skip
            shown.add(row["solver"])
        fig.update_xaxes(type="log", range=xr, title_text="median solve time per step [us]",
                         row=1, col=col)  # fmt: skip
        fig.update_yaxes(type="log", range=yr, exponentformat="power", row=1, col=col)
    fig.update_yaxes(title_text=f"median ||x - x*|| (exact plotted at {FLOOR:g})", row=1, col=1)
    title = "Accuracy against solve time (star: neural, square: conventional warm, circle: cold)"
    return _layout(fig, title, 520)


def _padded(values: np.ndarray, share: float) -> list[float]:
    """An axis range (log10 units) around ``values`` with ``share`` of the span, and at
    least half a decade, free on each side."""
    low, high = float(values.min()), float(values.max())
    pad = max(share * (high - low), 0.5)
    return [low - pad, high + pad]


#: Candidate label places, in turn: plotly's text position, and where the label's box
#: starts beside the point: dx, dy in units of the box's width and height (0: at the
#: marker's edge, on the right of or above the point).
_PLACES = (("top right", 0, 0), ("bottom right", 0, -1), ("top left", -1, 0),
           ("bottom left", -1, -1), ("middle right", 0, -0.5), ("middle left", -1, -0.5))  # fmt: skip
_GAP = 7  # pixels from the point to its label (about a marker's radius)


def _box(px: float, py: float, w: float, h: float, fx: float, fy: float) -> tuple:
    x0 = px + _GAP if fx == 0 else px - _GAP - w
    y0 = {0: py + _GAP, -1: py - _GAP - h}.get(fy, py - h / 2)
    return (x0, y0, w, h)


def _label_places(x, y, labels, xr, yr, width: float, height: float) -> list[str]:
    """A text position per point (log10 coordinates ``x``, ``y`` on axes of ranges
    ``xr``, ``yr``, a plot area of about ``width`` x ``height`` pixels): the first place
    whose label box stays in the panel and overlaps no marker and no label placed before,
    points taken left to right; else the first that stays in the panel, else the first."""
    px = (np.asarray(x) - xr[0]) / (xr[1] - xr[0]) * width
    py = (np.asarray(y) - yr[0]) / (yr[1] - yr[0]) * height
    boxes = [(a - 6, b - 6, 12, 12) for a, b in zip(px, py, strict=True)]  # the markers
    places = [""] * len(labels)
    for i in sorted(range(len(labels)), key=lambda k: (px[k], py[k])):
        w, h = 6.2 * len(labels[i]), 13
        candidates = [(place, _box(px[i], py[i], w, h, fx, fy)) for place, fx, fy in _PLACES]
        inside = [(place, box) for place, box in candidates if 0 <= box[0] <= width - w]
        free = [(place, box) for place, box in inside if not any(_overlap(box, b) for b in boxes)]
        places[i], box = (free or inside or candidates)[0]
        boxes.append(box)
    return places


def _overlap(a: tuple, b: tuple) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def sweep(frame: pd.DataFrame, own: list[str], params: list[str], name: str) -> go.Figure:
    """The largest position error against the swept ``name`` (frame from
    :func:`bench.report.seeds_section.swept`): one panel per scenario, one line per solver
    and combination of the other swept values, the median over seeds with the 5-95 %
    band shaded (the PNG's lines, colours and styles)."""
    values = pd.to_numeric(frame[f"dim:{name}"], errors="coerce")
    data = frame.assign(x=values).dropna(subset=["x"])
    data = data[data["status"] == "ok"]  # finished cells only, as the PNG
    others = [f"dim:{d}" for d in [*own, *params] if d != name]
    panels = sorted(data["base_scenario"].unique())
    cols = max(1, min(2, len(panels)))
    rows = max(1, -(-len(panels) // cols))
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=panels, horizontal_spacing=0.08,
                        vertical_spacing=min(0.15, 0.5 / rows))  # fmt: skip
    line_keys = ["base_solver" if name in params else "solver", "noise", "scale", "mode", *others]
    palette = figures.colours(sorted({str(v) for v in data[line_keys[0]]}))
    shown = set()
    for i, panel in enumerate(panels):
        row, col = i // cols + 1, i % cols + 1
        mine = data[data["base_scenario"] == panel]
        styles = Counter()
        for key, line in mine.groupby(line_keys, dropna=False, sort=True):
            stats = seed_band(line)
            label = _line_label(key, line_keys)
            colour = palette[str(key[0])]
            style = _STYLES[styles[key[0]] % len(_STYLES)]
            styles[key[0]] += 1
            x = stats.index.to_numpy(dtype=float)
            fig.add_trace(go.Scatter(
                x=np.concatenate([x, x[::-1]]),
                y=1e3 * np.concatenate([stats["high"].to_numpy(), stats["low"].to_numpy()[::-1]]),
                fill="toself", fillcolor=translucent(palette[str(key[0])], 0.2), mode="none",
                legendgroup=label, showlegend=False, hoverinfo="skip", name=f"{label}, 5-95 %",
            ), row=row, col=col)  # fmt: skip
            fig.add_trace(go.Scatter(
                x=x, y=1e3 * stats["median"].to_numpy(), mode="lines+markers", name=label,
                legendgroup=label, showlegend=label not in shown,
                line={"color": css(colour), "dash": DASHES[style]},
                customdata=1e3 * stats[["low", "high"]].to_numpy(),
                hovertemplate=f"{label}<br>{name} = %{{x:g}}<br>median = %{{y:.3g}} mm"
                "<br>5-95 %: [%{customdata[0]:.3g}, %{customdata[1]:.3g}]<extra></extra>",
            ), row=row, col=col)  # fmt: skip
            shown.add(label)
        ticks = sorted(mine["x"].unique())
        log = ticks[0] > 0 and ticks[-1] / ticks[0] >= 10
        fig.update_xaxes(type="log" if log else "linear", tickvals=ticks,
                         ticktext=[f"{t:g}" for t in ticks], title_text=name, row=row, col=col)  # fmt: skip
        ytitle = "max position error [mm]" if col == 1 else None
        fig.update_yaxes(title_text=ytitle, row=row, col=col)
    title = f"Max position error against {name}: median over seeds, 5-95 % band"
    return _layout(fig, title, 140 + 330 * rows)
