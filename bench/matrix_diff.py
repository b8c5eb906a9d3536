"""What differs between the matrix a run recorded (meta.json's "matrix") and a matrix
now: the fields that change its hash, named, for the error of a resume that does not
match (see :func:`bench.matrix.hash_difference`)."""

from __future__ import annotations

import json
from collections import defaultdict
from types import SimpleNamespace
from typing import Any

#: How many examples an aggregated difference shows.
_EXAMPLES = 1


def _plain(value: Any) -> Any:
    """``value`` as meta.json holds it (tuples as lists, anything else as a string)."""
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def _short(value: Any, width: int = 40) -> str:
    text = json.dumps(value, sort_keys=True, default=str)
    return text if len(text) <= width else text[: width - 3] + "..."


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A table's leaves by dotted path (nested tables flattened; lists are leaves)."""
    out = {}
    for key, value in table.items():
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _scenario_id(entry: dict[str, Any]) -> str:
    """A recorded scenario's problem id (:func:`bench.matrix.identity`)."""
    from bench.matrix import identity

    fields = ("name", "noise", "scale", "channel", "noise_vector", "mode")
    values = {name: entry.get(name) for name in fields}
    if not isinstance(values["scale"], int | float):
        values["scale"] = float("nan")
    try:
        return identity(SimpleNamespace(**values))
    except (TypeError, ValueError):
        return repr(sorted(values.items(), key=str))


def _keyed(entries: Any, key) -> dict[str, dict[str, Any]]:
    if not isinstance(entries, list):
        return {}
    out = {}
    for entry in entries:
        if isinstance(entry, dict):
            out.setdefault(key(entry), entry)
    return out


def _entries(
    what: str, old: dict[str, dict], new: dict[str, dict], label, aggregate: bool
) -> list[str]:
    """The differences of two lists of entries matched by key: entries only in one, and
    each field that differs (aggregated over the entries when ``aggregate``)."""
    lines = []
    gone = [k for k in old if k not in new]
    added = [k for k in new if k not in old]
    if gone:
        lines.append(f"{what}: {len(gone)} of the run's not in the matrix now (e.g. {gone[0]!r})")
    if added:
        lines.append(f"{what}: {len(added)} new (e.g. {added[0]!r})")
    changes: dict[str, list[tuple[str, Any, Any]]] = defaultdict(list)
    for key in old:
        if key not in new:
            continue
        a, b = _flat(old[key]), _flat(new[key])
        for field in sorted(set(a) | set(b)):
            if a.get(field, "<absent>") != b.get(field, "<absent>"):
                changes[field].append((key, a.get(field, "<absent>"), b.get(field, "<absent>")))
    for field, found in changes.items():
        if aggregate:
            key, before, after = found[0]
            count = f"{len(found)} of {len(new)}" if len(found) < len(new) else f"all {len(new)}"
            others = {(repr(a), repr(b)) for _, a, b in found}
            more = ", among other values" if len(others) > 1 else ""
            lines.append(
                f"{what}.{field}: {_short(before)} -> {_short(after)}{more} ({count} {what})"
            )
        else:
            for key, before, after in found:
                lines.append(f"{what}[{label(key)}].{field}: {_short(before)} -> {_short(after)}")
    if not lines and list(old) != list(new):
        lines.append(f"{what}: the same, in another order")
    return lines


def hash_difference(old_matrix: dict[str, Any] | None, new_matrix) -> list[str]:
    """The fields that differ between a run's recorded matrix and ``new_matrix``, one
    phrase each ([] when they are the same, or when the run recorded none).

    Parameters
    ----------
    old_matrix
        What meta.json stores under "matrix" (:meth:`bench.matrix.Matrix.to_dict` as
        JSON).
    new_matrix
        The :class:`bench.matrix.Matrix` now (after filters and overrides).

    Examples of the phrases: ``scenarios.duration: 8.0 -> 0.1 (all 24 scenarios)``,
    ``solvers['ie-rnn'].params.nu1: 500.0 -> 100.0``, ``solvers: 1 new (e.g. 'osqp')``,
    ``description: "Paper" -> "Paper, again"``.
    """
    if not isinstance(old_matrix, dict) or not old_matrix:
        return []
    new = _plain(new_matrix.to_dict())
    old = _plain(old_matrix)
    lines = []
    for key in sorted((set(old) | set(new)) - {"scenarios", "solvers"}):
        before, after = old.get(key, "<absent>"), new.get(key, "<absent>")
        if before != after:
            lines.append(f"{key}: {_short(before)} -> {_short(after)}")
    lines += _entries(
        "scenarios",
        _keyed(old.get("scenarios"), _scenario_id),
        _keyed(new.get("scenarios"), _scenario_id),
        repr,
        aggregate=True,
    )
    lines += _entries(
        "solvers",
        _keyed(old.get("solvers"), lambda entry: str(entry.get("label"))),
        _keyed(new.get("solvers"), lambda entry: str(entry.get("label"))),
        repr,
        aggregate=False,
    )
    return lines
