"""The result tables: every column's name, dtype, unit and meaning, in one place.

A run directory holds ``steps.parquet`` (one row per cell and recorded step),
``summary.parquet`` / ``summary.csv`` (one row per cell) and ``meta.json``. Tables are
checked against these schemas when written and when read back; columns marked
``timing`` are the only ones allowed to differ between two runs of the same matrix.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd

from problems.errors import ConfigError


class Column(NamedTuple):
    """One column of a result table."""

    name: str
    dtype: str  # pandas dtype name; "list" for list<float64> traces
    unit: str
    description: str
    timing: bool = False


#: Scheme gains with a column of their own (NaN where a scheme has no such gain); every
#: parameter of the scheme, these included, is also in ``scheme_params``.
GAIN_NAMES = ("kappa", "feedback", "drift_rate", "mu", "alpha", "beta", "xi1", "xi2")
#: Solver parameters with a column of their own (NaN where a solver has none); every
#: parameter, these included, is also in ``solver_params``.
SOLVER_PARAM_NAMES = ("nu1", "nu2", "xi", "p")

KEY_COLUMNS = (
    Column("cell", "string", "", "cell id: problem and solver label (an opaque key)"),
    Column("problem", "string", "", "problem id: the expanded scenario the solvers share"),
    Column("scenario", "string", "", "the scenario's name in the matrix"),
    Column("role", "string", "", "main, or the validation check the cell serves"),
    Column("scheme", "string", "", "scheme name"),
    Column("robot", "string", "", "robot name"),
    Column("path", "string", "", "path name"),
    Column("path_size", "float64", "m", "path size, NaN for the path's default"),
    Column("noise", "string", "", "noise kind"),
    Column("scale", "float64", "", "noise scale"),
    Column("channel", "string", "", "noise channel: rate, value or state"),
    Column("noise_vector", "string", "", "the noise's own vector (JSON), '' for the default"),
    Column("q0", "string", "rad", "the start configuration (JSON), '' for the robot's"),
    Column("limits", "string", "", "the joint limits posed as bounds (JSON), '' for none"),
    Column("mode", "string", "", "lockstep or closed-loop"),
    Column("seed", "int64", "", "seed of the random noises"),
    Column("period", "float64", "s", "control period h"),
    Column("duration", "float64", "s", "task duration T"),
    *(Column(name, "float64", "", f"scheme gain {name}, NaN if the scheme has none")
      for name in GAIN_NAMES),
    Column("scheme_params", "string", "", "every scheme parameter, defaults resolved (JSON)"),
    Column("solver", "string", "", "solver label in the matrix"),
    Column("solver_name", "string", "", "registry name of the solver"),
    Column("kind", "string", "", "neural, conventional-cold or conventional-warm"),
    *(Column(name, "float64", "", f"solver parameter {name}, NaN if the solver has none")
      for name in SOLVER_PARAM_NAMES),
    Column("activation", "string", "", "activation of a neural solver, '' if none"),
    Column("profile", "string", "", "accuracy profile of a conventional solver, '' if none"),
    Column("solver_params", "string", "", "every solver parameter, defaults resolved (JSON)"),
)  # fmt: skip

STEP_COLUMNS = (
    *KEY_COLUMNS,
    Column("step", "int64", "", "control step index k"),
    Column("t", "float64", "s", "time t_k = k h"),
    Column("solve_s", "float64", "s", "wall time of the solve call alone", timing=True),
    Column(
        "backend_solve_s", "float64", "s", "the solver's own solve time, NaN if none", timing=True
    ),
    Column("iterations", "float64", "", "iterations or sub-steps, NaN if unknown"),
    Column("x_err", "float64", "x units", "||x - x*||, x* exact on the noise-free step"),
    Column("residual", "float64", "", "||A Y - Z|| on the noise-free step (paper's residual)"),
    Column("primal_res", "float64", "", "||J x - b|| on the noise-free step"),
    Column("dual_res", "float64", "", "||Q x + p + J' lam|| on the noise-free step"),
    Column("cond_j", "float64", "", "condition number of J (sigma_max / sigma_min)"),
    Column("pos_err_x", "float64", "m", "F(q) - R(t), x (closed loop; NaN in lockstep)"),
    Column("pos_err_y", "float64", "m", "F(q) - R(t), y"),
    Column("pos_err_z", "float64", "m", "F(q) - R(t), z"),
    Column("pos_err", "float64", "m", "||F(q) - R(t)||"),
    Column("drift", "float64", "rad", "||q - q0||"),
    Column(
        "bound_violation", "float64", "x units", "max(lb - x, x - ub, 0): the bounds' violation"
    ),
    Column("active_bounds", "float64", "", "components of x on a bound"),
    Column("active_match", "float64", "", "1 if x's active bounds are the reference's, else 0"),
    Column(
        "q_violation", "float64", "rad", "the robot's joint angle limits' violation (closed loop)"
    ),
    Column(
        "dq_violation",
        "float64",
        "rad/s",
        "the robot's joint speed limits' violation (closed loop)",
    ),
    Column("status", "string", "", "ok, failed, diverged, timeout or infeasible"),
    Column("message", "string", "", "why a step is not ok"),
    Column("q", "list", "rad", "joint angles at t_k"),
    Column("dq", "list", "rad/s", "joint velocities at t_k"),
    Column("ddq", "list", "rad/s^2", "joint accelerations over [t_k, t_k+1]"),
    Column(
        "x", "list", "x units", "the solver's x (dq for velocity schemes, ddq for acceleration)"
    ),
)

SUMMARY_COLUMNS = (
    *KEY_COLUMNS,
    Column("steps", "int64", "", "steps run"),
    Column("failures", "int64", "", "steps whose status is not ok"),
    Column("pos_err_max", "float64", "m", "max ||F(q) - R(t)|| (closed loop)"),
    Column("pos_err_final", "float64", "m", "||F(q) - R(t)|| at the last step"),
    Column("x_err_max", "float64", "x units", "max ||x - x*||"),
    Column("x_err_final", "float64", "x units", "||x - x*|| at the last step"),
    Column("x_err_median", "float64", "x units", "median ||x - x*|| over the steps"),
    Column("residual_final", "float64", "", "||A Y - Z|| at the last step"),
    Column("residual_median", "float64", "", "median ||A Y - Z|| over the steps"),
    Column("drift_final", "float64", "rad", "||q - q0|| at the last step"),
    Column("bound_violation_max", "float64", "x units", "max bound violation over the steps"),
    Column("violation_fraction", "float64", "", "fraction of steps violating a bound by > 1e-9"),
    Column("active_bounds_max", "float64", "", "the largest active set (bounds x lies on)"),
    Column(
        "active_match_fraction", "float64", "", "fraction of steps with the reference's active set"
    ),
    Column("q_violation_max", "float64", "rad", "max violation of the robot's angle limits"),
    Column("dq_violation_max", "float64", "rad/s", "max violation of the robot's speed limits"),
    Column("solve_us_median", "float64", "us", "median solve time", timing=True),
    Column("solve_us_p90", "float64", "us", "90th percentile solve time", timing=True),
    Column("solve_us_p99", "float64", "us", "99th percentile solve time", timing=True),
    Column("wall_s", "float64", "s", "wall time of the whole cell", timing=True),
    Column("status", "string", "", "ok, or the first non-ok status"),
    Column("message", "string", "", "the first non-ok message"),
    Column("engine", "string", "", "the engine that ran the cell: reference or compiled"),
    Column("engine_note", "string", "", "why a cell of a compiled-engine run ran on the reference"),
    Column(
        "rollout_us_per_step",
        "float64",
        "us",
        "compiled engine: the whole rollout's wall time per step (posing, noise, solver, "
        "metrics); NaN on the reference engine, which times each solve instead",
        timing=True,
    ),
)

#: Columns added after runs were written (issue 18) -> the value older tables had
#: implicitly: filled in when such a table is read, so that older runs still load.
ADDED_COLUMNS = {"engine": "reference", "engine_note": "", "rollout_us_per_step": np.nan}

KEY_NAMES = tuple(column.name for column in KEY_COLUMNS)
STEP_SORT = ("cell", "step")
SUMMARY_SORT = ("cell",)


def timing_columns(columns: tuple[Column, ...]) -> list[str]:
    """Names of the columns that hold measured times."""
    return [column.name for column in columns if column.timing]


def conform(frame: pd.DataFrame, columns: tuple[Column, ...]) -> pd.DataFrame:
    """The frame with exactly these columns, in order, with their dtypes."""
    names = [column.name for column in columns]
    missing = [name for name in names if name not in frame.columns]
    if missing:
        raise ValueError(f"table lacks columns {missing}")
    data = {}
    for column in columns:
        values = frame[column.name]
        if column.dtype == "list":
            arrays = [np.asarray(v, dtype=float) for v in values]
            data[column.name] = pd.Series(arrays, index=frame.index, dtype=object)
        elif str(values.dtype) == column.dtype:
            data[column.name] = values  # already right: no copy
        else:
            data[column.name] = values.astype(column.dtype)
    # One frame built from the columns: assigning them one by one costs far more.
    return pd.DataFrame(data, index=frame.index)


def check(frame: pd.DataFrame, columns: tuple[Column, ...], source: str) -> pd.DataFrame:
    """Verify a table read back from ``source``: names, order and dtypes.

    Raises
    ------
    ConfigError
        Naming the file and what is wrong with it.
    """
    names = [column.name for column in columns]
    absent = [name for name in ADDED_COLUMNS if name in names and name not in frame.columns]
    if absent and list(frame.columns) == [name for name in names if name not in absent]:
        frame = frame.assign(**{name: ADDED_COLUMNS[name] for name in absent})
        frame = conform(frame, columns)
    if list(frame.columns) != names:
        extra = sorted(set(frame.columns) - set(names))
        missing = [name for name in names if name not in frame.columns]
        raise ConfigError(
            f"{source}: not an ndqp table (missing columns {missing}, unexpected {extra})"
        )
    for column in columns:
        series = frame[column.name]
        if column.dtype == "list":
            if len(series) and not isinstance(series.iloc[0], np.ndarray | list):
                raise ConfigError(f"{source}: column {column.name!r} should hold lists")
        elif str(series.dtype) != column.dtype and not _compatible(series.dtype, column.dtype):
            raise ConfigError(
                f"{source}: column {column.name!r} has dtype {series.dtype}, expected {column.dtype}"
            )
    return frame


def _compatible(actual, expected: str) -> bool:
    if expected == "string":
        return pd.api.types.is_string_dtype(actual)
    return False
