"""Matrix files: the TOML validator that turns a document into a :class:`bench.matrix.Matrix`.

Every problem is collected and reported at once, naming the file and the key; the
scheme, robot, path, noise and solver constructors check their own parameters, so a
matrix that parses builds every problem it names.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

import solvers as solver_registry
from bench.assembly import limit_options
from bench.config_errors import (
    Errors,
    check_keys,
    finite_params,
    number,
    suggest,
)
from bench.grid import expand_scenario, expand_solver
from bench.matrix import (
    MATRIX_DIR,
    MODES,
    ROLES,
    Matrix,
    Scenario,
    SolverSpec,
)
from bench.matrix_settings import ENGINES, SETTINGS, check_timing, parse_settings  # noqa: F401
from bench.matrix_tables import parse_limits, parse_noises
from problems import paths, robots, schemes
from problems.errors import ConfigError

_TOP_KEYS = {"name", "description", "settings", "scenarios", "solvers"}
_SCENARIO_KEYS = {
    "limits",
    "name",
    "role",
    "scheme",
    "robot",
    "path",
    "path_size",
    "modes",
    "noises",
    "gains",
    "q0",
    "solvers",
}
_SCENARIO_KEYS |= set(SETTINGS) | {"seeds"}
_SOLVER_KEYS = {"name", "label", "params", "y0", "extra"}
#: The scheme options a scenario sets by other keys than ``gains``.
_ELSEWHERE = {"robot": "robot", "path": "path", "limits": "limits", "limit_gain": "limits.gain",
              "relax": "limits.relax"}  # fmt: skip
#: The joint count of each robot a matrix named (loading an arm takes a while; the
#: workload estimate, :mod:`bench.workload_guard`, needs only this).
JOINTS: dict[str, int] = {}


def _parse_solvers(errors: Errors, document: dict) -> list[SolverSpec]:
    raw = document.get("solvers", [])
    if not isinstance(raw, list) or not all(isinstance(s, dict) for s in raw):
        errors.add("solvers", "must be an array of tables ([[solvers]])")
        return []
    specs = []
    listed = {t.get("name") for t in raw if isinstance(t.get("name"), str)}
    expanded = [(i, t, suffix) for i, t0 in enumerate(raw)
                for t, suffix in expand_solver(errors, f"solvers[{i}]", t0)]  # fmt: skip
    for i, table, suffix in expanded:
        key = f"solvers[{i}]"
        check_keys(errors, key, table, _SOLVER_KEYS)
        name = table.get("name")
        if name == "*":  # every available solver not listed, with its defaults
            if set(table) != {"name"}:
                errors.add(key, 'name = "*" takes no other key')
            specs.extend(SolverSpec(n, n) for n in solver_registry.available() if n not in listed)
            continue
        if not isinstance(name, str):
            errors.add(f"{key}.name", "is required: a solver name (see `ndqp list solvers`)")
            continue
        params = finite_params(errors, f"{key}.params", table.get("params", {}))
        y0 = table.get("y0")
        if y0 not in (None, "exact"):
            errors.add(f"{key}.y0", f"must be 'exact' or absent, got {y0!r}")
        extra = table.get("extra", False)
        if not isinstance(extra, bool):
            errors.add(f"{key}.extra", f"must be true or false, got {extra!r}")
            extra = False
        wrong = solver_registry.parameter_problems(name, params)
        for param, message in wrong:
            errors.add(f"{key}.params.{param}", message)
        try:
            if not wrong:
                solver_registry.load(name, **params)
        except ConfigError as exc:
            errors.add(f"{key}.name" if name not in solver_registry.names() else key, str(exc))
        label = table.get("label", name)
        if not isinstance(label, str) or not label or "/" in label or "@" in label:
            errors.add(
                f"{key}.label", f"must be a non-empty name without '/' or '@', got {label!r}"
            )
            continue
        if suffix:  # a swept parameter: its value is part of the label
            label = f"{label}@{suffix}"
        specs.append(SolverSpec(label, name, params, y0, extra))
    labels = [s.label for s in specs]
    for label in sorted({x for x in labels if labels.count(x) > 1}):
        errors.add("solvers", f"label {label!r} is used twice; give one of them a distinct label")
    return specs


def _parse_scenario(
    errors: Errors, i: int, table: dict, defaults: dict[str, Any], suffix: str = ""
) -> list[Scenario]:
    """The scenarios of one table with single values; ``suffix``: the swept values that
    made it (:func:`bench.grid.expand_scenario`), appended to its name."""
    key = f"scenarios[{i}]"
    check_keys(errors, key, table, _SCENARIO_KEYS)
    names = {}
    for field_name, registry in (("scheme", schemes), ("robot", robots), ("path", paths)):
        value = table.get(field_name)
        if not isinstance(value, str):
            errors.add(
                f"{key}.{field_name}", f"is required; valid names: {', '.join(registry.names())}"
            )
            return []
        if value not in registry.names():
            valid = registry.names()
            errors.add(
                f"{key}.{field_name}",
                f"unknown {field_name} {value!r}{suggest(value, valid)}; valid names: {', '.join(valid)}",
            )
            return []
        names[field_name] = value
    settings = parse_settings(errors, key, table, defaults)
    if "period" in table or "duration" in table:  # else settings' check covers it
        check_timing(errors, key, settings["period"], settings["duration"])
    gains = finite_params(errors, f"{key}.gains", table.get("gains", {}))
    limits = parse_limits(errors, f"{key}.limits", table.get("limits"))
    size = table.get("path_size")
    if size is not None:
        size = number(errors, f"{key}.path_size", size, float)
    modes = table.get("modes", ["closed-loop"])
    if not isinstance(modes, list) or not modes:
        errors.add(f"{key}.modes", f"must be a non-empty array of: {', '.join(MODES)}")
        modes = []
    for mode in modes:
        if mode not in MODES:
            errors.add(
                f"{key}.modes",
                f"unknown mode {mode!r}{suggest(str(mode), MODES)}; valid modes: {', '.join(MODES)}",
            )
    # Build the problem once: the constructors check gains, sizes and q0 themselves.
    q0 = table.get("q0")
    try:
        robot = robots.load(names["robot"])
        JOINTS[names["robot"]] = robot.n
        # n + m entries of Y = [x; lam], m more with the relaxed variant's slacks
        data = robot.n + 3 + (3 if limits and "relax" in limits else 0)
        sizes = {"rate": data, "value": data, "state": robot.n}
        noises = parse_noises(errors, f"{key}.noises", table.get("noises"), sizes)
        if q0 is not None:
            q0 = np.asarray(q0, dtype=float)
            if q0.shape != (robot.n,) or not np.all(np.isfinite(q0)):
                errors.add(
                    f"{key}.q0", f"must be {robot.n} finite joint angles [rad] for {robot.name}"
                )
                return []
            q0 = tuple(float(v) for v in q0)
        path = paths.load(names["path"], duration=max(settings["duration"], 1e-9), size=size,
                          origin=robot.position(np.array(q0) if q0 else robot.q0))  # fmt: skip
        options = limit_options(robot, limits)
        taken = {"robot", "path", "limits", *options}  # the validator passes these itself
        wrong = [(p, f"is not a gain: the scenario's `{_ELSEWHERE[p]}` sets it")
                 for p in gains if p in taken]  # fmt: skip
        given = {p: v for p, v in gains.items() if p not in taken}
        wrong += schemes.REGISTRY.parameter_problems(names["scheme"], given, taken)
        for param, message in wrong:
            errors.add(f"{key}.gains.{param}", message)
        if wrong:
            return []
        schemes.load(names["scheme"], robot, path, **gains, **options)
    except (ConfigError, TypeError, ValueError) as exc:
        errors.add(key, str(exc))
        return []

    only = table.get("solvers")
    if only is not None:
        if not isinstance(only, list) or not only or not all(isinstance(x, str) for x in only):
            errors.add(f"{key}.solvers", "must be a non-empty array of solver labels")
            only = None
        else:
            only = tuple(only)
    role = table.get("role", "main")
    if not isinstance(role, str) or role not in ROLES:
        errors.add(
            f"{key}.role",
            f"unknown role {role!r}{suggest(str(role), ROLES)}; valid roles: {', '.join(ROLES)}",
        )
        role = "main"  # go on: every other problem of the scenario is reported too
    prefix = table.get("name", f"{names['scheme']}/{names['robot']}/{names['path']}")
    if not isinstance(prefix, str) or not prefix:
        errors.add(f"{key}.name", "must be a non-empty string")
        return []
    if suffix:
        prefix = f"{prefix}/{suffix}"
    return [
        Scenario(
            name=prefix,
            scheme=names["scheme"],
            robot=names["robot"],
            path=names["path"],
            gains=gains,
            path_size=size,
            q0=q0,
            noise=kind,
            scale=scale,
            channel=channel,
            noise_vector=vector,
            mode=mode,
            solvers=only,
            role=role,
            limits=limits,
            **settings,
        )
        for mode in modes
        if mode in MODES
        for kind, scale, channel, vector in noises
    ]


def parse(document: dict, source: str = "<matrix>") -> Matrix:
    """Validate a parsed TOML document and expand it into a Matrix.

    Raises
    ------
    ConfigError
        With one line per problem found, each naming the file and key.
    """
    errors = Errors(source)
    check_keys(errors, "", document, _TOP_KEYS)
    settings_table = document.get("settings", {})
    if not isinstance(settings_table, dict):
        errors.add("settings", "must be a table")
        settings_table = {}
    check_keys(errors, "settings", settings_table, set(SETTINGS))
    defaults = parse_settings(
        errors, "settings", settings_table, {k: d for k, (_, d) in SETTINGS.items()}
    )
    check_timing(errors, "settings", defaults["period"], defaults["duration"])
    raw = document.get("scenarios", [])
    if not isinstance(raw, list) or not all(isinstance(s, dict) for s in raw):
        errors.add("scenarios", "must be an array of tables ([[scenarios]])")
        raw = []
    scenarios, origin = [], {}  # origin: scenario id -> index of its table
    for i, table in enumerate(raw):
        for single, suffix in expand_scenario(errors, f"scenarios[{i}]", table):
            for scenario in _parse_scenario(errors, i, single, defaults, suffix):
                scenarios.append(scenario)
                origin.setdefault(scenario.id, i)
    specs = _parse_solvers(errors, document)
    labels = {s.label for s in specs} | {s.label.split("@")[0] for s in specs}
    for i, table in enumerate(raw):
        for label in table.get("solvers", []) if isinstance(table.get("solvers"), list) else []:
            if label not in labels:
                errors.add(
                    f"scenarios[{i}].solvers",
                    f"{label!r} is not a solver label of this matrix{suggest(str(label), labels)}",
                )
    if not raw:
        errors.add("scenarios", "the matrix has no scenario")
    if not document.get("solvers"):
        errors.add("solvers", "the matrix has no solver")
    ids = [s.id for s in scenarios]
    for dup in sorted({x for x in ids if ids.count(x) > 1}):
        errors.add(
            "scenarios",
            f"two scenarios expand to {dup!r}; give one of them a `name`, or write the "
            "values that differ as one list (seed = [0, 1], a gain = [..]): a sweep",
        )
    name = document.get("name", Path(source).stem)
    if not isinstance(name, str):
        errors.add("name", "must be a string")
    errors.raise_if_any()
    matrix = Matrix(
        name, str(document.get("description", "")), source, tuple(scenarios), tuple(specs)
    )
    _check_file_names(errors, matrix, origin)
    errors.raise_if_any()
    return matrix


#: The longest file name a file system takes [bytes] (ext4, XFS, Btrfs, APFS, tmpfs).
NAME_MAX = 255
#: What the run directory adds to a shard's stem in its longest file name: the summary
#: shard's suffix, and the temporary file it is written through (".NAME.XXXXXXXX.tmp",
#: bench.store.atomic_write_bytes).
_SHARD_SUFFIX = len(".summary.parquet") + len("..XXXXXXXX.tmp")


def _check_file_names(errors: Errors, matrix: Matrix, origin: dict[str, int]) -> None:
    """Record each scenario whose cells' shard files would have names longer than
    :data:`NAME_MAX` bytes (a long name in a script of several bytes per character):
    the run would fail at its first finished cell."""
    worst: dict[int, tuple[int, str]] = {}
    for cell in matrix.cells:
        if len(cell.id[:80].encode()) + 11 + _SHARD_SUFFIX <= NAME_MAX:
            continue  # the stem is at most 80 characters of the id and a digest: no need to look
        from bench.store import shard_name

        size = len(shard_name(cell.id).encode()) + _SHARD_SUFFIX
        i = origin[cell.scenario.id]
        if size > NAME_MAX and size > worst.get(i, (0, ""))[0]:
            worst[i] = (size, cell.id)
    for i, (size, cell_id) in sorted(worst.items()):
        errors.add(
            f"scenarios[{i}].name",
            f"makes shard file names of {size} bytes (cell {cell_id[:24]!r}...), longer than "
            f"the {NAME_MAX} bytes a file system takes: use a shorter name, or fewer "
            "characters outside ASCII",
        )


def load(name_or_path: str | Path) -> Matrix:
    """A matrix by shipped name ("paper", "quick", "full") or by file path."""
    candidate = Path(name_or_path)
    shipped = MATRIX_DIR / f"{name_or_path}.toml"
    if shipped.is_file() and not candidate.suffix:
        candidate = shipped
    if not candidate.is_file():
        from bench.matrix import shipped_names

        valid = ", ".join(shipped_names())
        raise ConfigError(
            f"matrix {str(name_or_path)!r} not found: give a TOML file or one of: {valid}"
        )
    try:
        document = tomllib.loads(candidate.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{candidate}: not a text file; a matrix is a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{candidate}: cannot be read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{candidate}: not valid TOML ({exc})") from None
    return parse(document, str(candidate))
