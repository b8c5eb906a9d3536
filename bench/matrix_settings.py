"""A matrix's settings (``[settings]``, and the same keys in a scenario): their types,
defaults and checks (:mod:`bench.matrix_file` parses the rest)."""

from __future__ import annotations

from typing import Any

from bench.config_errors import MAX_TIMEOUT, Errors, number, suggest, timing_problem

#: The engines a matrix may ask for (:mod:`bench.engine`).
ENGINES = ("reference", "compiled")
SETTINGS = {
    "period": (float, 1e-3),
    "duration": (float, 8.0),
    "record_every": (int, 10),
    "seed": (int, 0),
    "warmup_steps": (int, 20),
    "step_timeout": (float, 0.0),
    "cell_timeout": (float, 0.0),
    "engine": (str, "reference"),
}


def check_timing(errors: Errors, key: str, period: float, duration: float) -> None:
    if period <= 0:
        errors.add(f"{key}.period", f"must be > 0 s, got {period}")
    if duration <= 0:
        errors.add(f"{key}.duration", f"must be > 0 s, got {duration}")
    if period > 0 and duration > 0:
        problem = timing_problem(period, duration)
        if problem:
            errors.add(f"{key}.period" if period > duration else f"{key}.duration", problem)


def _engine(errors: Errors, key: str, value: Any) -> str | None:
    """The ``engine`` setting: a key of :data:`bench.engine.ENGINES` (the name kept here,
    so that reading a matrix does not load the compiled kernels)."""
    if value in ENGINES:
        return value
    errors.add(
        key,
        f"unknown engine {value!r}{suggest(str(value), ENGINES)}; valid engines: {', '.join(ENGINES)}",
    )
    return None


def parse_settings(
    errors: Errors, where: str, table: dict, defaults: dict[str, Any]
) -> dict[str, Any]:
    out = dict(defaults)
    for key, (kind, _) in SETTINGS.items():
        if key in table and kind is str:
            value = _engine(errors, f"{where}.{key}" if where else key, table[key])
            if value is not None:
                out[key] = value
        elif key in table:
            value = number(errors, f"{where}.{key}" if where else key, table[key], kind)
            if value is not None:
                out[key] = value
    # Only the keys of this table: the defaults were checked where they were given.
    given = {key for key in SETTINGS if key in table}
    for key in given & {"record_every"}:
        if out[key] < 1:
            errors.add(f"{where}.{key}", f"must be >= 1, got {out[key]}")
    for key in given & {"seed", "warmup_steps", "step_timeout", "cell_timeout"}:
        if out[key] < 0:
            errors.add(f"{where}.{key}", f"must be >= 0, got {out[key]}")
    for key in given & {"step_timeout", "cell_timeout"}:
        if out[key] > MAX_TIMEOUT:
            errors.add(
                f"{where}.{key}",
                f"must be at most {MAX_TIMEOUT:g} s (11.6 days; 0: no limit), got {out[key]:g}",
            )
    return out
