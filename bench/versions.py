"""Resuming a run with other code or other solvers: said, and refused unless asked.

A run's meta.json records what produced its numbers (:func:`bench.meta.collect`): the
package version and source commit, Python, the numerical libraries and each solver's
version. A ``--resume`` whose code or solvers differ would mix two versions' results in
one table, so it is refused, naming what changed; ``--mixed-versions`` resumes anyway
and meta.json then records each session's versions under ``resumed_with``.
"""

from __future__ import annotations

from typing import Any

from problems.errors import ConfigError

#: The recorded keys that identify what produced the numbers.
_KEYS = ("version", "git_commit", "python")


def produced_by(meta: dict[str, Any]) -> dict[str, str]:
    """What produced a run's numbers, flat: {"git_commit": ..., "osqp": "1.1.3", ...}."""
    out = {key: str(meta.get(key)) for key in _KEYS}
    out |= {name: str(version) for name, version in (meta.get("distributions") or {}).items()}
    for name, entry in (meta.get("solvers") or {}).items():
        out[f"solver {name}"] = str((entry or {}).get("version"))
    return out


def differences(recorded: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """ "name X (now Y)" for everything that produced the recorded run and differs now
    (a solver the run did not use is not compared)."""
    before, after = produced_by(recorded), produced_by(now)
    return [f"{key} {before[key]} (now {after[key]})" for key in before
            if key in after and before[key] != after[key]]  # fmt: skip


def check_resume(directory, recorded: dict[str, Any], now: dict[str, Any], allow: bool) -> None:
    """Refuse to resume ``recorded`` with the versions of ``now`` unless ``allow``; when
    allowed, record this session's versions in ``recorded`` (its ``resumed_with``).

    Raises
    ------
    ConfigError
        Naming what changed and the two ways on.
    """
    changed = differences(recorded, now)
    if not changed:
        return
    if not allow:
        shown = "; ".join(changed[:4]) + (
            f"; and {len(changed) - 4} more" if len(changed) > 4 else ""
        )
        raise ConfigError(
            f"--resume {directory}: the run was made by other code or solvers ({shown}); "
            "resuming would mix their results: pass --mixed-versions to resume anyway (meta.json "
            "records both), or --overwrite to run it anew"
        )
    recorded.setdefault("resumed_with", []).append(produced_by(now))
