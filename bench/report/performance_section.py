"""The report's Performance section: the run's wall time and what ``ndqp perf`` measured
(DIR/perf/)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from bench.markdown import number as fmt
from bench.markdown import table
from bench.perf.targets import DEFAULT_RUN_S


def performance_section(directory: Path, meta: dict) -> str:
    """The suite's own costs (from DIR/perf/, written by ``ndqp perf``)."""
    perf = directory / "perf"
    lines = ["## Performance\n"]
    elapsed = meta.get("elapsed_s")
    if elapsed is None and meta.get("started") and meta.get("finished"):  # older runs
        import datetime as dt

        elapsed = (
            dt.datetime.fromisoformat(meta["finished"]) - dt.datetime.fromisoformat(meta["started"])
        ).total_seconds()
    if elapsed is not None:
        sessions = " (its sessions summed: it was resumed)" if meta.get("resumed") else ""
        # The target is the default run's (the paper matrix): other matrices get no target.
        target = (
            f" (target for the default run: under {DEFAULT_RUN_S / 60:g} min)"
            if meta.get("matrix_name") == "paper"
            else ""
        )
        lines.append(
            f"This run took {elapsed / 60:.1f} min of wall time{sessions} with {meta.get('jobs')} "
            f"{meta.get('executor')} workers{target}.\n"
        )
    if not (perf / "perf.md").is_file():
        lines.append("Not measured for this run: `ndqp perf --out DIR` measures it.")
        return "\n".join(lines)
    lines.append(
        "Measured by `ndqp perf` (bench/perf/): each figure is a ratio to a baseline timed in the same process, "
        "interleaved, median over rounds.\n"
    )
    lines.append((perf / "perf.md").read_text(encoding="utf-8"))
    steps_csv = perf / "scaling_steps.csv"
    if steps_csv.is_file():
        frame = pd.read_csv(steps_csv)
        rows = [[fmt(r["duration_s"]), str(int(r["steps"])), fmt(r["wall_s"]), fmt(1e6 * r["wall_s"] / r["steps"])]
                for _, r in frame.iterrows()]  # fmt: skip
        lines.append(
            "\nCell cost against the task length (Repetitive Motion, closed loop, ie-rnn):\n"
        )
        lines.append(table(["duration [s]", "steps", "wall [s]", "us per step"], rows))
    cores_csv = perf / "scaling_cores.csv"
    if cores_csv.is_file():
        frame = pd.read_csv(cores_csv)
        rows = [
            [r["executor"], str(int(r["jobs"])), str(int(r["cells"])), fmt(r["wall_s"])]
            for _, r in frame.iterrows()
        ]
        task = float(frame["task_s"].iloc[0]) if "task_s" in frame else 0.5  # older runs: 0.5
        lines.append(
            f"\nThe paper matrix shortened to {task:g} s per task, by executor (the process "
            "pool's best of two interleaved runs, Dask once):\n"
        )
        lines.append(table(["executor", "workers", "cells", "wall [s]"], rows))
    if (perf / "scaling_dof.png").is_file():
        lines.append("\n![Per-step cost against the number of joints](perf/scaling_dof.png)\n")
    return "\n".join(lines)


def engine_words(summary: pd.DataFrame) -> str:
    """Which engine produced the run's times, in words (the metadata table's row)."""
    engines = summary["engine"].astype(str) if "engine" in summary else pd.Series(dtype=str)
    compiled = int((engines == "compiled").sum())
    if not compiled:
        return "reference: every solve timed on its own (solve columns)"
    reference = len(summary) - compiled
    words = (
        f"compiled for {compiled} cells: each ran whole in one compiled call, so no solve is "
        "timed on its own; their time is the rollout's per step (posing, noise, solver, "
        "metrics), not comparable with a solve time"
    )
    if reference:
        words += f"; reference for {reference} cells (every solve timed)"
    return words
