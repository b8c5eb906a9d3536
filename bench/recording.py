"""The steps of one cell, kept as the loop saw them, and the cell's two tables.

The loop appends each result and its solve time (cheap); when the cell ends, the
accuracy metrics of all steps are computed at once (:mod:`bench.metrics`), the summary
row is reduced from every step, and only the recorded steps become table rows.
"""

from __future__ import annotations

import json
import math
import numbers
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from bench import metrics, schema
from bench.matrix import Cell
from problems.step import QPStep
from solvers.base import Result


@dataclass
class CellOutput:
    """What one cell produced: the recorded steps and the summary row."""

    cell_id: str
    steps: pd.DataFrame
    summary: dict[str, Any]


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (for JSON)."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    return str(value)


def _json(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True, default=_plain)


def _number(params: dict[str, Any], name: str) -> float:
    """A parameter as a float column value: numbers (numpy's too) and booleans (1, 0);
    NaN when absent or not a number."""
    value = params.get(name)
    return float(value) if isinstance(value, numbers.Real) else math.nan


def cell_keys(
    cell: Cell, kind: str, scheme_params: dict[str, Any], solver_params: dict[str, Any]
) -> dict[str, Any]:
    """The key columns of a cell's rows (:data:`bench.schema.KEY_COLUMNS`): the scenario's
    (:meth:`Scenario.keys`), the scheme's resolved parameters and the solver's, as the
    built objects report them (``params()``), so that defaults are in the tables too."""
    spec = cell.solver
    solver_params = dict(solver_params) | ({"y0": spec.y0} if spec.y0 is not None else {})
    return {
        "cell": cell.id,
        **cell.scenario.keys(),
        **{name: _number(scheme_params, name) for name in schema.GAIN_NAMES},
        "scheme_params": _json(scheme_params),
        "solver": spec.label,
        "solver_name": spec.name,
        "kind": kind,
        **{name: _number(solver_params, name) for name in schema.SOLVER_PARAM_NAMES},
        "activation": str(solver_params.get("activation", "")),
        "profile": str(solver_params.get("profile", "")),
        "solver_params": _json(solver_params),
    }


class Recorder:
    """The steps of one cell: what the loop saw, kept per step in lists (cheap to append);
    the metrics are computed for all steps at once when the cell ends."""

    def __init__(self, cell: Cell, keys: dict[str, Any]) -> None:
        self.cell = cell
        self.keys = keys  # the key columns (see cell_keys)
        self.wall_start = time.perf_counter()
        self.results: list[Result] = []
        self.elapsed: list[float] = []

    def add(self, result: Result, elapsed: float) -> None:
        self.results.append(result)
        self.elapsed.append(elapsed)

    def output(self, clean: list[QPStep], columns: dict[str, Any], x_star=None) -> CellOutput:
        """The cell's tables from its results on the noise-free steps ``clean`` and the
        per-step ``columns`` the loop kept (step, t, q, dq, ddq, drift, ...). The summary
        uses every step; only the recorded steps become table rows (and only theirs
        need cond_j)."""
        cell, scenario, results = self.cell, self.cell.scenario, self.results
        count = len(results)
        status = np.array([r.status for r in results], dtype=object)
        ok = status == "ok"
        x = np.array([r.x for r in results], dtype=float).reshape(count, -1)
        lam = np.array([r.lam for r in results], dtype=float).reshape(count, -1)
        values = {name: column[:count] for name, column in columns.items()}
        keep = np.asarray(values["step"]) % scenario.record_every == 0
        keep[-1] = True  # always keep the last step
        keep |= ~ok  # and every failure
        rows = np.flatnonzero(keep)
        steps, star = clean[:count], None if x_star is None else x_star[:count]
        parts = metrics.stacked(steps)
        values.update(metrics.accuracy(steps, x, lam, ok, star, rows, parts))
        values.update(metrics.bounds(steps, x, ok, values["x_star"], parts[-1]))
        # What only the table's rows show (failures among them): taken at those rows.
        recorded = [results[k] for k in rows]
        message, backend, iterations = (np.full(count, v, dtype=d) for v, d in _ROW_ONLY)
        message[rows] = [r.message for r in recorded]
        backend[rows] = [np.nan if r.solve_s is None else r.solve_s for r in recorded]
        iterations[rows] = [np.nan if r.iterations is None else r.iterations for r in recorded]
        values.update(
            solve_s=np.array(self.elapsed, dtype=float), status=status, message=message,
            backend_solve_s=backend, iterations=iterations, x=np.where(ok[:, None], x, np.nan),
        )  # fmt: skip
        summary = _summarise(values, count, ok)
        summary.update(wall_s=time.perf_counter() - self.wall_start, **self.keys)
        return CellOutput(cell.id, step_table(values, rows, self.keys), summary)


#: (fill, dtype) of the message, backend_solve_s and iterations arrays, filled at the
#: table's rows only (the summary reads the message of the first failure, a table row).
_ROW_ONLY = (("", object), (np.nan, float), (np.nan, float))


def step_table(values: dict[str, Any], rows: np.ndarray, keys: dict[str, Any]) -> pd.DataFrame:
    """The step table: the recorded ``rows`` of every step's ``values`` and the key
    columns, built column by column in :data:`bench.schema.STEP_COLUMNS`' order and
    dtypes (what :func:`bench.schema.conform` would make of them, without its copies).
    Both engines make their tables with it (:mod:`bench.engine`)."""
    count, data = len(rows), {}
    # The string keys converted once, then each repeated by a take (not row by row).
    strings = [c.name for c in schema.STEP_COLUMNS if c.name in keys and c.dtype == "string"]
    texts = [v if v is None or isinstance(v, str) else str(v) for v in map(keys.get, strings)]
    template = pd.array(texts, dtype="string")
    for column in schema.STEP_COLUMNS:
        name, dtype = column.name, column.dtype
        if name in keys:
            value = keys[name]
            if dtype == "string":
                data[name] = template.take(np.full(count, strings.index(name), np.intp))
            else:
                data[name] = np.full(count, value).astype(dtype, copy=False)
            continue
        values_of = values.get(name)
        if values_of is None:
            picked = np.full(count, np.nan)
        elif isinstance(values_of, list):  # per-step arrays (q, dq, ddq)
            picked = [values_of[k] for k in rows]
        else:
            picked = values_of[rows]
        if dtype == "list":  # one float array per row
            data[name] = pd.Series([np.asarray(v, dtype=float) for v in picked], dtype=object)
        elif dtype == "string":
            data[name] = pd.array(picked, dtype="string")
        else:
            data[name] = np.asarray(picked).astype(dtype, copy=False)
    return pd.DataFrame(data, copy=False)  # the columns are new arrays: no copy needed


#: A bound violation above this counts in ``violation_fraction`` [units of x].
VIOLATION = 1e-9


def _nan_reduce(function, values: np.ndarray) -> float:
    """function over the non-NaN values, NaN when there are none."""
    values = np.asarray(values, dtype=float)
    valid = values[~np.isnan(values)]
    return float(function(valid)) if valid.size else np.nan


def _last(values: np.ndarray) -> float:
    return _nan_reduce(lambda valid: valid[-1], values)


def _summarise(values: dict[str, Any], count: int, ok: np.ndarray) -> dict[str, Any]:
    """The summary row from every step's values (arrays of length ``count``)."""
    nan = np.full(count, np.nan)
    pos_err, x_err = values.get("pos_err", nan), values["x_err"]
    times_us = values["solve_s"][ok] * 1e6
    percentiles = np.percentile(times_us, [50, 90, 99]) if len(times_us) else [np.nan] * 3
    bad = np.flatnonzero(~ok)
    return {
        "steps": count,
        "failures": len(bad),
        "pos_err_max": _nan_reduce(np.max, pos_err),
        "pos_err_final": float(pos_err[-1]) if count else np.nan,
        "x_err_max": _nan_reduce(np.max, x_err),
        "x_err_final": _last(x_err),
        "x_err_median": _nan_reduce(np.median, x_err),
        "residual_final": _last(values["residual"]),
        "residual_median": _nan_reduce(np.median, values["residual"]),
        "drift_final": float(values["drift"][-1]) if count else np.nan,
        "bound_violation_max": _nan_reduce(np.max, values["bound_violation"]),
        "violation_fraction": _nan_reduce(
            lambda v: np.mean(v > VIOLATION), values["bound_violation"]
        ),
        "active_bounds_max": _nan_reduce(np.max, values["active_bounds"]),
        "active_match_fraction": _nan_reduce(np.mean, values["active_match"]),
        "q_violation_max": _nan_reduce(np.max, values.get("q_violation", nan)),
        "dq_violation_max": _nan_reduce(np.max, values.get("dq_violation", nan)),
        "solve_us_median": float(percentiles[0]),
        "solve_us_p90": float(percentiles[1]),
        "solve_us_p99": float(percentiles[2]),
        "status": str(values["status"][bad[0]]) if len(bad) else "ok",
        "message": str(values["message"][bad[0]]) if len(bad) else "",
    }
