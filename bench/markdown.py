"""Markdown tables: the one renderer every report and the performance script use.

Cells are given as strings (the caller formats numbers, see :func:`number`); a ``|``
inside a cell is escaped so that it cannot split the row.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
from tabulate import tabulate


def number(value) -> str:
    """Three significant digits; a dash for missing values; integers as they are."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "–"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if value == 0:
        return "0"
    return f"{value:.3g}"


def mm(metres) -> str:
    """A length given in metres, shown in millimetres (0.15 rather than 0.000150 [m])."""
    if metres is None or not np.isfinite(metres):
        return number(None)
    return number(float(metres) * 1e3)


def _cell(value) -> str:
    return str(value).replace("|", r"\|").replace("\n", " ")


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table (pipe format) of ``rows`` under ``header``."""
    body = [[_cell(value) for value in row] for row in rows]
    return tabulate(
        body, headers=[_cell(h) for h in header], tablefmt="pipe", disable_numparse=True
    )


#: A column of :func:`records`: its header and the row's key (the value shown through
#: :func:`number` when it is a number) or a function of the row that gives the text.
ColumnSpec = tuple[str, "str | Callable[[dict], str]"]


def records(rows: Iterable[dict], columns: Sequence[ColumnSpec]) -> str:
    """A table of dict rows, one column per (header, key or function) of ``columns``."""

    def shown(row: dict, how) -> str:
        if callable(how):
            return how(row)
        value = row.get(how)
        is_number = isinstance(value, int | float | np.number) and not isinstance(value, bool)
        return number(value) if is_number or value is None else str(value)

    return table(
        [header for header, _ in columns], [[shown(r, how) for _, how in columns] for r in rows]
    )
