"""Collecting configuration problems: every problem of a file reported at once, as
``file: key: message`` lines, with a "did you mean" where a name is close to a valid one,
and the checks of single values that record such problems."""

from __future__ import annotations

import math
from typing import Any

from problems.errors import ConfigError
from problems.registry import suggestion

#: The most control steps one task may have: beyond 2^53 a float no longer tells one
#: step count from the next (and no run gets there: see :mod:`bench.workload_guard`).
MAX_STEPS = 2**53
#: The longest ``step_timeout`` or ``cell_timeout`` [s] (11.6 days; 0: no limit): the
#: step limit is an interval timer, which takes at most about 9.2e9 s on 64-bit Linux
#: (``signal.setitimer`` raises OverflowError above), and no cell is meant to run longer.
MAX_TIMEOUT = 1e6


class Errors:
    """Collects problems as 'file: key: message' lines."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, key: str, message: str) -> None:
        self.lines.append(f"{self.source}: {key}: {message}")

    def raise_if_any(self) -> None:
        if self.lines:
            raise ConfigError("\n".join(self.lines))


def suggest(word: str, valid) -> str:
    """ " (did you mean 'x'?)" when ``word`` is close to one of ``valid``, else ""."""
    return suggestion(word, valid)


def timing_problem(period: float, duration: float) -> str:
    """Why a control period h and a task duration T [s] cannot make a task ("" when they
    can): h and T finite and > 0, h <= T, and at most :data:`MAX_STEPS` steps."""
    if not (math.isfinite(period) and period > 0):
        return f"the period must be a finite number of seconds > 0, got {period}"
    if not (math.isfinite(duration) and duration > 0):
        return f"the duration must be a finite number of seconds > 0, got {duration}"
    if period > duration:
        return f"period {period} s is longer than the duration {duration} s"
    count = duration / period
    if count > MAX_STEPS:
        shown = f"{count:.3g}" if math.isfinite(count) else "over 1e308"
        return (
            f"duration {duration:g} s at period {period:g} s makes {shown} steps, beyond the "
            f"2^53 = {MAX_STEPS:.3g} a run can count"
        )
    return ""


def check_keys(errors: Errors, where: str, table: dict, valid: set[str]) -> None:
    """Record every key of ``table`` (at ``where``) that is not in ``valid``."""
    for key in table:
        if key not in valid:
            errors.add(
                f"{where}.{key}" if where else key,
                f"unknown key{suggest(key, valid)}; valid keys: {', '.join(sorted(valid))}",
            )


def number(errors: Errors, key: str, value: Any, kind: type) -> Any:
    """value as kind (int or float), or None after recording why not."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        errors.add(key, f"must be a number, got {type(value).__name__} {value!r}")
        return None
    if kind is int:
        if not float(value).is_integer():
            errors.add(key, f"must be a whole number, got {value!r}")
            return None
        return int(value)
    if not math.isfinite(value):
        errors.add(key, f"must be finite, got {value!r}")
        return None
    return float(value)


def finite_params(errors: Errors, key: str, table: Any) -> dict[str, Any]:
    """A table of parameters whose floats are finite (a copy), else {} or the table after
    recording why not."""
    if not isinstance(table, dict):
        errors.add(key, f"must be a table of parameters, got {type(table).__name__}")
        return {}
    for name, value in table.items():
        if isinstance(value, float) and not math.isfinite(value):
            errors.add(f"{key}.{name}", f"must be finite, got {value}")
    return dict(table)
