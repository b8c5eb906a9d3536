"""Figures of a run, drawn from its tables (and meta.json) alone, with matplotlib.

Every function writes one PNG and returns its path. Figures carry no timestamp, so the
same tables give the same files.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import solvers
from bench.scenarios import desired_path

plt.rcParams.update(
    {
        "font.size": 10,
        "axes.titlesize": 10,
        "axes.labelsize": 10,
        "legend.fontsize": 8,
        "figure.dpi": 110,
        "axes.grid": True,
        "grid.alpha": 0.3,
    }
)
_PNG = {"Software": None}  # no version string: identical bytes for identical tables

SCHEME_TITLES = {"repetitive-motion": "Repetitive Motion", "hybrid-torque": "Hybrid Torque"}


def colours(labels: list[str]) -> dict[str, tuple]:
    """A colour per solver label. A registered name has the same colour in every figure
    of every run: that of its place among all registered names (tab20 and tab20b: 40
    colours, enough for every registry entry). Any other label (a grid point such as
    ``ie-rnn@nu1=100``, a ``-default`` label, a plugin) takes the next of the 16
    saturated colours of tab10 and Dark2 (their greys left out) in the sorted order of
    such labels in the run: distinct within a run, the same in runs with the same labels.
    """
    names = solvers.names()
    fixed = plt.get_cmap("tab20").colors + plt.get_cmap("tab20b").colors
    extra = tuple(c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 7)
    extra += tuple(c for i, c in enumerate(plt.get_cmap("Dark2").colors) if i != 7)
    others = sorted(label for label in set(labels) if label not in names)
    out = {label: fixed[names.index(label) % len(fixed)] for label in labels if label in names}
    out |= {label: extra[k % len(extra)] for k, label in enumerate(others)}
    return out


#: (line style, marker) of the k-th solver in a panel of lines that may coincide.
_LINE_STYLES = (
    ("-", "o"),
    ("--", "s"),
    (":", "^"),
    ("-.", "D"),
    ("-", "v"),
    ("--", "x"),
    (":", "+"),
)


def plain_log_ticks(axis) -> None:
    """Tick labels of a log axis in plain numbers (5, 10, 50, 100 [us]) rather than
    powers with mantissas (6x10^0): majors labelled, minors not."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(NullFormatter())


def save(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` (parents made, no version string: identical bytes for
    identical tables) and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata=_PNG, bbox_inches="tight")
    plt.close(fig)
    return path


def stack_rows(series: pd.Series) -> np.ndarray:
    """A column of per-step arrays (q, dq, ...) as one (steps, n) array."""
    return np.vstack([np.asarray(v, dtype=float) for v in series])


def paper_panels(
    steps: pd.DataFrame, meta: dict, scheme: str, cells: dict[str, str], out: Path
) -> Path:
    """The paper's ten panels: rows Z-RNN and IE-RNN, columns trajectory, joint
    velocities, joint accelerations, position errors x/y/z, error norm.

    ``cells`` maps a row title to a cell id (closed loop).
    """
    fig, axes = plt.subplots(len(cells), 5, figsize=(17, 3.3 * len(cells)), squeeze=False)
    letters = iter("abcdefghij")
    for row, (title, cell) in enumerate(cells.items()):
        data = steps[steps["cell"] == cell]
        t = data["t"].to_numpy()
        error = data[["pos_err_x", "pos_err_y", "pos_err_z"]].to_numpy()
        problem = data["problem"].iloc[0]
        _, desired = desired_path(meta, problem)
        actual = desired_path(meta, problem, times=t)[1] + error
        ax = axes[row, 0]
        ax.plot(desired[:, 0], desired[:, 1], "k--", lw=1.2, label="desired path")
        ax.plot(actual[:, 0], actual[:, 1], color="tab:red", lw=1.0, label="actual trajectory")
        ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
        for col, (name, unit, label) in enumerate(
            (("dq", "rad/s", "joint velocity"), ("ddq", "rad/s$^2$", "joint acceleration")), start=1
        ):
            values = stack_rows(data[name])
            ax = axes[row, col]
            for j in range(values.shape[1]):
                ax.plot(t, values[:, j], lw=0.9, label=f"joint {j + 1}")
            ax.set(xlabel="t [s]", ylabel=f"{label} [{unit}]")
        ax = axes[row, 3]
        for k, axis in enumerate("xyz"):
            ax.plot(t, 1e3 * error[:, k], lw=1.0, label=f"$\\epsilon_{axis}$")
        ax.set(xlabel="t [s]", ylabel="position error [mm]")
        ax = axes[row, 4]
        ax.plot(t, 1e3 * data["pos_err"], color="tab:purple", lw=1.0)
        ax.set(xlabel="t [s]", ylabel="error norm [mm]")
        for col in range(5):
            axes[row, col].set_title(f"({next(letters)}) {title}")
    fig.suptitle(
        f"{SCHEME_TITLES.get(scheme, scheme)} scheme, closed loop, {_noise_label(steps, cells)}"
    )
    # The path's, the joints' and the error axes' legends once, below the panels (off the data).
    handles, names = [], []
    for col in (0, 1, 3):  # the path, the joints, the error axes
        more, more_names = axes[0, col].get_legend_handles_labels()
        handles, names = handles + more, names + more_names
    fig.legend(handles, names, loc="lower center", ncol=len(names), bbox_to_anchor=(0.5, 0.0))
    fig.tight_layout(rect=(0, 0.06 / len(cells), 1, 1))
    return save(fig, out)


def _noise_label(steps: pd.DataFrame, cells: dict[str, str]) -> str:
    row = steps[steps["cell"] == next(iter(cells.values()))].iloc[0]
    return f"{row['noise']} noise x{row['scale']:g} on the {row['channel']} channel"


def timed_steps(steps: pd.DataFrame, scheme: str) -> pd.DataFrame:
    """The recorded steps of ``scheme`` that ended ok and were timed: those the solve-time
    figures show (none where every cell of the scheme stopped at its first step, or ran
    on the compiled engine, which times no solve on its own)."""
    return steps[(steps["scheme"] == scheme) & (steps["status"] == "ok") & steps["solve_s"].notna()]


def solve_times(steps: pd.DataFrame, scheme: str, palette: dict, out: Path) -> Path:
    """Box plot of per-step solve times per solver (all recorded steps of the scheme that
    ended ok; :func:`timed_steps` must hold some)."""
    data = timed_steps(steps, scheme)
    labels = sorted(
        data["solver"].unique(), key=lambda s: data.loc[data["solver"] == s, "solve_s"].median()
    )
    values = [data.loc[data["solver"] == s, "solve_s"].to_numpy() * 1e6 for s in labels]
    fig, ax = plt.subplots(figsize=(8, 0.42 * len(labels) + 1.5))
    parts = ax.boxplot(values, orientation="horizontal", tick_labels=labels, showfliers=True, patch_artist=True,
                       flierprops={"markersize": 2, "alpha": 0.4}, medianprops={"color": "black"})  # fmt: skip
    for patch, label in zip(parts["boxes"], labels, strict=True):
        patch.set_facecolor(palette[label])
    ax.set_xscale("log")
    plain_log_ticks(ax.xaxis)
    ax.set(xlabel="solve time per step [us] (log scale)",
           title=f"{SCHEME_TITLES.get(scheme, scheme)}: solve time per step, every recorded step")  # fmt: skip
    fig.tight_layout()
    return save(fig, out)


def accuracy_vs_time(
    summary: pd.DataFrame,
    palette: dict,
    out: Path,
    floor: float = 1e-17,
    bounded: set[str] | frozenset = frozenset(),
    by_noise: bool = False,
) -> Path:
    """Median x_err against median solve time, one point per solver, one panel per
    scheme (lockstep harmonic cells where the run has them, else closed loop).

    ``bounded``: the labels of the neural solvers that respect bounds (their own marker;
    the other neural ones are then labelled as ignoring them). ``by_noise``: one row of
    panels per noise (none first), lockstep where the run has it. A cell that did not end
    ok is drawn hollow, its status after its label. Only the :func:`measured` cells are
    drawn (the caller checks there are some).
    """
    panels = _accuracy_panels(measured(summary), by_noise)
    rows_n = max(r for r, _, _ in panels) + 1
    cols_n = max(c for _, c, _ in panels) + 1
    fig, axes = plt.subplots(rows_n, cols_n, figsize=(6.5 * cols_n, 4.8 * rows_n), squeeze=False)
    neural = "neural, ignores bounds" if bounded else "neural"
    styles = {"bounded": ("D", "neural, respects bounds"), "neural": ("*", neural),
              "conventional-warm": ("s", "conventional, warm"), "other": ("o", "conventional, cold")}  # fmt: skip
    labelled, used = [], set()
    for ax in axes.flat:
        ax.set_visible(False)
    for r, c, rows in panels:
        ax = axes[r, c]
        ax.set_visible(True)
        points = []
        for _, row in rows.iterrows():
            y = max(row["x_err_median"], floor)
            style = ("bounded" if row["solver"] in bounded else "neural") if row["kind"] == "neural" else (
                "conventional-warm" if row["kind"] == "conventional-warm" else "other")  # fmt: skip
            used.add(style)
            ok = row.get("status", "ok") == "ok"
            colour = palette[row["solver"]]
            ax.scatter(row["solve_us_median"], y, marker=styles[style][0], s=70, zorder=3,
                       color=colour if ok else "none", edgecolor="black" if ok else colour,
                       linewidth=0.5 if ok else 1.5)  # fmt: skip
            label = row["solver"] if ok else f"{row['solver']} ({row['status']})"
            points.append((row["solve_us_median"], y, label))
        labelled.append((ax, points))
        ax.set_xscale("log")
        ax.set_yscale("log")
        plain_log_ticks(ax.xaxis)
        ys = [y for _, y, _ in points]
        ax.set_ylim(min(ys) / 8, max(ys) * 30)  # room for the labels above the top point
        first = rows.iloc[0]
        scheme = first["scheme"]
        where = first["scenario"] if by_noise else SCHEME_TITLES.get(scheme, scheme)
        ax.set(xlabel="median solve time per step [us]", ylabel=f"median ||x - x*|| (exact plotted at {floor:g})",
               title=f"{where}, {first['mode']}, {_noise_words(first)}")  # fmt: skip
    handles = [plt.Line2D([], [], marker=styles[key][0], ls="", color="grey", markeredgecolor="black",
                          label=styles[key][1]) for key in styles if key in used]  # fmt: skip
    axes[0, -1].legend(handles=handles, loc="best")
    fig.tight_layout()
    for ax, points in labelled:  # after the layout: the label offsets are in screen units
        _label_points(ax, points)
    return save(fig, out)


def _noise_words(row) -> str:
    if row["noise"] == "none":
        return "no noise"
    return f"{row['noise']} x{row['scale']:g} ({row['channel']})"


def _accuracy_panels(summary: pd.DataFrame, by_noise: bool) -> list[tuple[int, int, pd.DataFrame]]:
    """(row, column, cells) of each accuracy panel: per scheme one representative problem;
    by noise, per scheme and noise the first lockstep problem (else closed loop)."""
    schemes = sorted(summary["scheme"].unique())
    if not by_noise:
        return [(0, c, representative(summary[summary["scheme"] == s])) for c, s in enumerate(schemes)]  # fmt: skip
    keys = summary[["noise", "scale", "channel"]].drop_duplicates()
    noises = sorted(keys.itertuples(index=False, name=None), key=lambda k: (k[0] != "none", k))
    panels = []
    for r, (noise, scale, channel) in enumerate(noises):
        for c, scheme in enumerate(schemes):
            rows = summary[(summary["scheme"] == scheme) & (summary["noise"] == noise)
                           & (summary["scale"] == scale) & (summary["channel"] == channel)]  # fmt: skip
            lockstep = rows[rows["mode"] == "lockstep"]
            rows = lockstep if len(lockstep) else rows
            if len(rows):
                first = rows[rows["problem"] == rows["problem"].min()]
                panels.append((r, c, first.sort_values("solver")))
    return panels


#: Vertical offsets [pt] tried in turn for a point's label: beside the point first, then
#: alternately below and above it, further each time.
_LABEL_OFFSETS = (4, -11, 15, -22, 26, -33, 37, -44)


def _label_points(ax, points: list[tuple[float, float, str]], fontsize: float = 8) -> None:
    """Name each point beside it (on its left near the right edge), moving a label up or
    down (with a leader line) where it would cover a marker or a label placed before;
    points are taken left to right."""
    to_pixels, scale = ax.transData.transform, ax.figure.dpi / 72.0
    height, right_edge = (fontsize + 2) * scale, ax.get_window_extent().x1
    pixels = [to_pixels((x, y)) for x, y, _ in points]
    marker = 5 * scale  # half the size of a marker (s = 70 pt^2)
    placed = [(px - marker, py - marker, 2 * marker, 2 * marker) for px, py in pixels]
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    for i in order:
        x, y, text = points[i]
        px, py = pixels[i]
        width = 0.6 * fontsize * len(text) * scale
        left = px + 5 * scale + width > right_edge
        dx = -5 if left else 5
        x0 = px - 5 * scale - width if left else px + 5 * scale
        for dy in _LABEL_OFFSETS:
            box = (x0, py + dy * scale, width, height)
            if not any(_overlap(box, other) for other in placed):
                break
        placed.append(box)
        arrow = None if dy == _LABEL_OFFSETS[0] else {"arrowstyle": "-", "color": "0.5", "lw": 0.5}
        ax.annotate(text, (x, y), textcoords="offset points", xytext=(dx, dy), fontsize=fontsize,
                    ha="right" if left else "left", arrowprops=arrow)  # fmt: skip


def _overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def measured(summary: pd.DataFrame) -> pd.DataFrame:
    """The cells the accuracy figures can place on their log axes: a positive median
    solve time and a finite median x_err (a cell stopped at its first step, infeasible
    there, has neither)."""
    time = pd.to_numeric(summary["solve_us_median"], errors="coerce")
    error = pd.to_numeric(summary["x_err_median"], errors="coerce")
    return summary[(time > 0) & np.isfinite(time) & np.isfinite(error)]


def representative(rows: pd.DataFrame) -> pd.DataFrame:
    """The cells of one problem of a scheme that best isolates the solvers: lockstep with
    the harmonic noise if present (on the rate channel first), else closed loop harmonic,
    else the first problem; one point per solver."""
    for mode in ("lockstep", "closed-loop"):
        chosen = rows[(rows["mode"] == mode) & (rows["noise"] == "harmonic")]
        if len(chosen):
            rate = chosen[chosen["channel"] == "rate"]
            rows = rate if len(rate) else chosen
            break
    return rows[rows["problem"] == rows["problem"].min()].sort_values("solver")


def error_norms(steps: pd.DataFrame, scheme: str, palette: dict, out: Path) -> Path:
    """Position-error norm over time of every solver, one panel per scenario and noise
    (closed loop)."""
    data = steps[(steps["scheme"] == scheme) & (steps["mode"] == "closed-loop")]
    panels = data[["scenario", "noise", "scale", "channel"]].drop_duplicates()
    several = panels["scenario"].nunique() > 1
    noises = sorted(panels.itertuples(index=False, name=None))
    columns = min(3, len(noises))
    rows = -(-len(noises) // columns)
    fig, axes = plt.subplots(
        rows, columns, figsize=(5.6 * columns, 3.6 * rows), squeeze=False, sharex=True
    )
    for ax, (scenario, kind, scale, channel) in zip(axes.flat, noises, strict=False):
        subset = data[
            (data["scenario"] == scenario) & (data["noise"] == kind) & (data["scale"] == scale)
            & (data["channel"] == channel)
        ]  # fmt: skip
        for k, label in enumerate(sorted(subset["solver"].unique())):
            line = subset[subset["solver"] == label]
            # Conventional solvers often coincide to rounding: a style and sparse markers
            # of their own keep each one visible under the others.
            style = _LINE_STYLES[k % len(_LINE_STYLES)]
            ax.plot(line["t"], 1e3 * line["pos_err"], lw=1.0, color=palette[label], label=label, ls=style[0],
                    marker=style[1], markevery=((k % 7) / 49, 1 / 7), markersize=4)  # fmt: skip
        later = 1e3 * subset.loc[subset["t"] > 0, "pos_err"]
        if later.gt(0).any():  # the error is 0 at t = 0; scale the axis to the rest
            ax.set_yscale("log")
            ax.set_ylim(bottom=later[later > 0].min() / 2)
            plain_log_ticks(ax.yaxis)
        # else no positive error after t = 0 (cells stopped at their first step): a
        # log axis has nothing to show, the linear one shows the zeros
        title = "no noise" if kind == "none" else f"{kind} x{scale:g} ({channel})"
        title = f"{scenario}: {title}" if several else title
        ax.set(title=title, xlabel="t [s]", ylabel="||F(q) - R(t)|| [mm]")
    spare = list(axes.flat)[len(noises) :]
    for ax in spare:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.suptitle(
        f"{SCHEME_TITLES.get(scheme, scheme)}: error norm over time, closed loop, every solver"
    )
    if spare:  # the legend in an empty panel, off the data
        spare[0].set_visible(True)
        spare[0].axis("off")
        spare[0].legend(handles, labels, loc="center", ncol=1 + (len(labels) > 8))
        fig.tight_layout()
        return save(fig, out)
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncol=min(len(labels), 5),
        bbox_to_anchor=(0.5, -0.02 - 0.03 * (len(labels) > 5)),
    )
    fig.tight_layout(rect=(0, 0.07 if len(labels) <= 5 else 0.1, 1, 1))
    return save(fig, out)
