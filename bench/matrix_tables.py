"""A scenario's ``noises`` and ``limits`` tables in a matrix file, validated (every
problem recorded with its key, as :mod:`bench.matrix_file` does for the rest)."""

from __future__ import annotations

from typing import Any

from bench.config_errors import Errors, check_keys, number, suggest
from bench.matrix import LIMIT_ARRAYS, LIMIT_KEYS, LIMIT_SCALES
from problems import noise as noise_registry
from problems.errors import ConfigError

_NOISE_KEYS = {"kind", "scale", "channel", "vector"}


def parse_noises(
    errors: Errors, key: str, raw: Any, sizes: dict[str, int] | None = None
) -> list[tuple]:
    """(kind, scale, channel, vector) of each noise; ``sizes`` gives the vector length
    each channel needs (n + m, or n for the state channel)."""
    if raw is None:
        return [("none", 0.0, "rate", None)]
    if not isinstance(raw, list) or not all(isinstance(n, dict) for n in raw) or not raw:
        errors.add(
            key, 'must be a non-empty array of tables like { kind = "harmonic", scale = 1.5 }'
        )
        return []
    out = []
    for j, table in enumerate(raw):
        where = f"{key}[{j}]"
        check_keys(errors, where, table, _NOISE_KEYS)
        kind, kinds = table.get("kind"), noise_registry.names()
        if not isinstance(kind, str):
            errors.add(f"{where}.kind", f"is required; valid kinds: {', '.join(kinds)}")
            continue
        if kind not in kinds:
            errors.add(
                f"{where}.kind",
                f"unknown noise {kind!r}{suggest(kind, kinds)}; valid kinds: {', '.join(kinds)}",
            )
            continue
        scale = table.get("scale")
        if scale is not None:
            scale = number(errors, f"{where}.scale", scale, float)
            if scale is None:
                continue
        channel, channels = table.get("channel", "rate"), noise_registry.CHANNELS
        if channel not in channels:
            errors.add(
                f"{where}.channel",
                f"unknown channel {channel!r}{suggest(str(channel), channels)}; "
                f"valid channels: {', '.join(channels)}",
            )
            continue
        try:
            made = noise_registry.load(
                kind, scale=scale, channel=channel, vector=table.get("vector")
            )
        except ConfigError as exc:
            errors.add(where, str(exc))
            continue
        if made.vector is not None and sizes and len(made.vector) != sizes[made.channel]:
            need, got = sizes[made.channel], len(made.vector)
            errors.add(
                f"{where}.vector",
                f"must have {need} entries on the {made.channel} channel "
                f"(the unknowns [x; lam]: {sizes['rate']} for this scenario; n on the state channel), got {got}",
            )
            continue
        out.append((made.kind, made.scale, made.channel, made.vector))
    return out


def parse_limits(errors: Errors, key: str, raw: Any) -> dict[str, Any] | None:
    """A scenario's ``limits``: absent (no bounds), true (the robot's own limits) or a
    table of :data:`bench.matrix.LIMIT_KEYS`; the arrays' lengths are checked against the
    robot when the scheme is built."""
    if raw is None or raw is False:
        return None
    if raw is True:
        return {}
    if not isinstance(raw, dict):
        errors.add(key, f"must be true or a table of: {', '.join(LIMIT_KEYS)}")
        return None
    check_keys(errors, key, raw, set(LIMIT_KEYS))
    out: dict[str, Any] = {}
    for name in (*LIMIT_SCALES, "gain", "relax"):
        if name in raw:
            value = number(errors, f"{key}.{name}", raw[name], float)
            if value is not None and value <= 0:
                errors.add(f"{key}.{name}", f"must be > 0, got {value}")
            elif value is not None:
                out[name] = value
    for name in LIMIT_ARRAYS:
        if name in raw:
            values = raw[name]
            numeric = (
                isinstance(values, list)
                and values
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
            )
            if not numeric:
                errors.add(f"{key}.{name}", "must be an array of numbers, one per joint")
            else:
                out[name] = [float(v) for v in values]
    return out
