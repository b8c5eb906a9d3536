"""The shape of a matrix file as pydantic models, for a JSON Schema editors complete from.

``ndqp schema`` prints the JSON Schema of these models; the shipped copy,
``bench/matrices/matrix.schema.json``, lets an editor with a TOML language server
(taplo, "Even Better TOML") complete and check a matrix file whose first line is
``#:schema ./matrix.schema.json`` (the path to the copy). The schema knows the keys,
their types, which fields may sweep (a value or a list) and the registered names of
schemes, robots, paths, noises and solvers (plugins' names are allowed as well).

Validation stays with :mod:`bench.matrix_file`: it collects every problem of a file at
once with its key and a "did you mean", and builds every scheme, noise and solver to let
their constructors check their parameters, which a schema cannot do. A test keeps the
two in step (the same keys at every level) and checks every shipped matrix against
these models.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model

import solvers
from bench.matrix import LIMIT_ARRAYS, LIMIT_SCALES, MODES, ROLES
from problems import noise, paths, robots, schemes

Number = float  # JSON Schema "number": integers included
#: A field that may sweep: one value, or a list of values (the cartesian product).
Sweep = Number | list[Number]


def _names(names: list[str], what: str, sweep: bool = True) -> Any:
    """A string that editors complete from ``names`` and that may also be a plugin's
    (and, where the field may sweep, a list of such strings)."""
    one = [{"enum": sorted(names)}, {"type": "string"}]
    many = [{"type": "array", "items": {"anyOf": one}, "minItems": 1}] if sweep else []
    return Field(
        json_schema_extra={"anyOf": one + many},
        description=f"a registered {what} (`ndqp list`) or a plugin's"
        + (", or a list of them (a sweep)" if sweep else ""),
    )


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Settings(_Strict):
    """``[settings]``: the defaults of every scenario."""

    period: Number = Field(1e-3, gt=0, description="control period h [s]")
    duration: Number = Field(8.0, gt=0, description="task duration T [s]")
    record_every: int = Field(10, ge=1, description="keep every k-th step in steps.parquet")
    seed: int = Field(0, ge=0, description="seed of the random noises")
    warmup_steps: int = Field(20, ge=0, description="untimed solves before the timed ones")
    step_timeout: Number = Field(
        0.0, ge=0, le=1e6, description="limit of one prepare + solve [s], 0: none"
    )
    cell_timeout: Number = Field(0.0, ge=0, le=1e6, description="limit of one cell [s], 0: none")
    engine: Literal["reference", "compiled"] = Field(
        "reference",
        description="compiled: closed-loop cells of solvers with compiled steps run whole in "
        "one compiled call (no per-solve timing); reference: the per-step loop",
    )


class Noise(_Strict):
    """One entry of a scenario's ``noises``."""

    kind: Literal[tuple(noise.names())]  # type: ignore[valid-type]
    scale: Sweep | None = Field(None, description="the kind's default when absent")
    channel: Literal[noise.CHANNELS] = "rate"  # type: ignore[valid-type]
    vector: list[Number] | None = Field(None, description="the noise's own direction vector")


Limits = create_model(
    "Limits",
    __base__=_Strict,
    __doc__="A scenario's ``limits``: scales of the robot's own limits, or arrays per joint.",
    **{name: (Sweep | None, Field(None, description="scale of the robot's own limit"))
       for name in LIMIT_SCALES},
    **{name: (list[Number] | None, Field(None, description="one entry per joint"))
       for name in LIMIT_ARRAYS},
    gain=(Sweep | None, Field(None, description="the gain k turning angle limits into rates")),
    relax=(Sweep | None, Field(None, description="slack weight of the relaxed variant")),
)  # fmt: skip


class SeedRange(_Strict):
    start: int = Field(0, ge=0)
    count: int = Field(ge=1)


class Scenario(Settings):
    """One ``[[scenarios]]`` table; every setting may be given here too."""

    period: Sweep | None = None  # type: ignore[assignment]
    duration: Sweep | None = None  # type: ignore[assignment]
    seed: int | list[int] | None = None  # type: ignore[assignment]
    record_every: int | None = None  # type: ignore[assignment]
    warmup_steps: int | None = None  # type: ignore[assignment]
    step_timeout: Number | None = None  # type: ignore[assignment]
    cell_timeout: Number | None = None  # type: ignore[assignment]
    engine: Literal["reference", "compiled"] | None = None  # type: ignore[assignment]
    name: str | None = Field(
        None, description="the scenario's id in the cells (default: scheme/robot/path)"
    )
    role: Literal[tuple(ROLES)] = "main"  # type: ignore[valid-type]
    scheme: str | list[str] = _names(schemes.names(), "scheme")
    robot: str | list[str] = _names(robots.names(), "robot")
    path: str | list[str] = _names(paths.names(), "path")
    path_size: Sweep | None = Field(None, description="path size [m]; the path's own when absent")
    modes: list[Literal[MODES]] = ["closed-loop"]  # type: ignore[valid-type]
    noises: list[Noise] | None = None
    gains: dict[str, Sweep] = Field(default_factory=dict, description="the scheme's gains")
    q0: list[Number] | None = Field(None, description="start configuration [rad]")
    limits: bool | Limits | None = None  # type: ignore[valid-type]
    solvers: list[str] | None = Field(
        None, description="labels of [[solvers]] run here (default: all)"
    )
    seeds: int | SeedRange | list[int] | None = Field(
        None, description="replicates: a count, { start, count } or a list, in place of seed"
    )  # fmt: skip


class Solver(_Strict):
    """One ``[[solvers]]`` table."""

    name: str = _names([*solvers.names(), "*"], "solver", sweep=False)
    label: str | None = Field(None, description="the solver's id in the cells (default: name)")
    params: dict[str, Sweep | str | bool | list[str]] = Field(default_factory=dict)
    y0: Literal["exact"] | None = None
    extra: bool = False


class MatrixFile(_Strict):
    """A benchmark matrix: scenarios crossed with solvers (``ndqp run FILE``)."""

    name: str | None = None
    description: str = ""
    settings: Settings = Settings()
    scenarios: list[Scenario] = Field(min_length=1)
    solvers: list[Solver] = Field(min_length=1)


def json_schema() -> str:
    """The JSON Schema of a matrix file, as the text ``ndqp schema`` prints."""
    schema = MatrixFile.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "ndqp-bench matrix file"
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"
