"""Benchmark matrices: TOML files of scenarios times solvers, validated before anything runs.

A matrix file::

    name = "paper"
    description = "..."

    [settings]                 # defaults for every scenario
    period = 0.001             # control period h [s]
    duration = 8.0             # task duration T [s]
    record_every = 10          # keep every 10th step in steps.parquet
    seed = 0                   # seed of the random noises
    warmup_steps = 20          # unrecorded solves before each cell
    step_timeout = 0.0         # a prepare + solve longer than this [s] is a "timeout" (0: none)
    cell_timeout = 0.0         # a cell longer than this [s] stops as "timeout" (0: no limit)

    [[scenarios]]
    scheme = "repetitive-motion"
    robot = "jaco2"
    path = "starfish"
    modes = ["closed-loop", "lockstep"]
    noises = [{ kind = "harmonic", scale = 1.5, channel = "rate" }, { kind = "none" }]
    gains = { kappa = 6.0 }    # the scheme's parameters
    # name = "rm-strong"       # optional: the scenario's name in the ids (default
    #                          # "scheme/robot/path"); needed when two scenarios coincide
    # role = "main"            # optional: "main" or a validation role (see ROLES)

    [[solvers]]
    name = "ie-rnn"
    params = { nu1 = 500.0, nu2 = 2500.0 }

    [[solvers]]
    name = "*"                 # every other available solver, with its defaults

Every scenario is expanded over its modes and noises; a cell is one expanded scenario
and one solver. All problems are collected and reported at once, with the file and key.

Grids (:mod:`bench.grid`): a scenario's robot, path, scheme, seed, period, duration,
path_size, each gain, each limits scale (and gain, relax) and each noise's scale may be a
list, and ``seeds = 5`` (or ``{ start = 10, count = 5 }``, or a list) stands for a list of
seeds; a solver's every parameter may be a list. The matrix expands to the cartesian
product; each swept value joins the scenario's name (``.../seed=3,kappa=6``) or the
solver's label (``ie-rnn@nu1=100``), and a scenario's ``solvers`` list or ``--solvers``
may name the base label for every point of a grid::

    [[scenarios]]
    scheme = "repetitive-motion"
    robot = ["jaco2", "panda"]
    path = "starfish"
    seeds = 5
    noises = [{ kind = "random-gaussian", scale = 0.1, channel = "rate" }]

    [[solvers]]
    name = "ie-rnn"
    params = { nu1 = [100.0, 500.0, 1000.0] }
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

MODES = ("closed-loop", "lockstep")
#: What a scenario is for (its ``role`` key): the report's main sections take the "main"
#: cells; each validation check of :mod:`bench.validation` takes the cells of its role.
ROLES = {
    "main": "the benchmark itself (default)",
    "gain-sweep": "validation: Hybrid Torque task-error gains against the paper",
    "theory": "validation: steady-state residuals against the theory (lockstep)",
    "discretisation": "validation: the same task at other control periods",
}
MATRIX_DIR = Path(__file__).parent / "matrices"

#: Keys of a scenario's ``limits`` table: scales of the robot's own limits (position:
#: the range about its middle; velocity, acceleration: the maxima), explicit limit arrays
#: (one entry per joint) in their place, and the gain k that turns angle limits into
#: rate bounds (the scheme's default when absent), and ``relax``: the slack weight of the
#: relaxed variant (docs/model.md section 11.6; absent: hard task constraints).
LIMIT_SCALES = ("position", "velocity", "acceleration")
LIMIT_ARRAYS = ("q_min", "q_max", "dq_max", "ddq_max")
LIMIT_KEYS = (*LIMIT_SCALES, *LIMIT_ARRAYS, "gain", "relax")


def identity(scenario: Scenario, solver_label: str | None = None) -> str:
    """The one definition of the ids: a problem (an expanded scenario) is
    "name/noise x scale-channel/mode", a cell is "problem/solver label".

    Ids are opaque keys (shard names, resume, sorting): nothing parses them. What a cell
    is, its scenario, role, noise, gains and solver, is in the tables' key columns.
    """
    vector = ""
    if scenario.noise_vector is not None:  # a custom vector: a short digest keeps ids unique
        # The digest of the tuple of floats: the same whether the vector came from the
        # matrix (a tuple) or back from meta.json (a list).
        canonical = repr(tuple(float(v) for v in scenario.noise_vector))
        vector = "-v" + hashlib.sha1(canonical.encode()).hexdigest()[:6]
    problem = (
        f"{scenario.name}/{scenario.noise}x{scenario.scale:g}-{scenario.channel}{vector}"
        f"/{scenario.mode}"
    )
    return problem if solver_label is None else f"{problem}/{solver_label}"


@dataclass(frozen=True)
class Scenario:
    """One task: a scheme on a robot along a path, one noise, one mode, one timing.

    Attributes
    ----------
    name
        Prefix of the cell ids ("scheme/robot/path" unless the matrix names it).
    scheme, robot, path
        Registry names.
    gains
        The scheme's parameters.
    path_size
        Curve size [m]; None for the paper's.
    q0
        Start configuration [rad]; None for the robot's.
    noise, scale, channel
        Noise kind, its scale (resolved: the kind's default when not given) and channel.
    mode
        "closed-loop" or "lockstep".
    period, duration
        Control period h and task duration T [s].
    record_every, seed, warmup_steps, step_timeout, cell_timeout
        See the module docstring.
    solvers
        Labels of the solvers this scenario runs; None for every solver not marked
        ``extra``.
    noise_vector
        The constant or linear noise's own vector c, when the matrix gives one.
    role
        What the scenario is for: a key of :data:`ROLES` ("main" unless the matrix
        says otherwise).
    limits
        The joint limits posed as bounds (see :data:`LIMIT_KEYS`): scales of the robot's
        own limits, explicit arrays and the conversion gain; None: no bounds.
    engine
        "reference" (default: the per-step Python loop that times every solve) or
        "compiled" (:mod:`bench.engine`: closed-loop cells of solvers with compiled steps
        run whole in one compiled call; the rest on the reference engine).
    """

    name: str
    scheme: str
    robot: str
    path: str
    gains: dict[str, float]
    path_size: float | None
    q0: tuple[float, ...] | None
    noise: str
    scale: float
    channel: str
    mode: str
    period: float
    duration: float
    record_every: int
    seed: int
    warmup_steps: int
    step_timeout: float = 0.0
    cell_timeout: float = 0.0
    solvers: tuple[str, ...] | None = None
    noise_vector: tuple[float, ...] | None = None
    role: str = "main"
    limits: dict[str, Any] | None = None
    engine: str = "reference"

    @property
    def id(self) -> str:
        """The problem id: this expanded scenario (see :func:`identity`)."""
        return identity(self)

    @property
    def steps(self) -> int:
        """Number of control steps, t = 0, h, ..., T (both ends included)."""
        return round(self.duration / self.period) + 1

    def keys(self) -> dict[str, Any]:
        """The scenario's key columns of the result tables (see :data:`bench.schema.KEY_COLUMNS`;
        the gains and the solver's columns come from the built objects)."""
        vector = "" if self.noise_vector is None else json.dumps(list(self.noise_vector))
        start = "" if self.q0 is None else json.dumps(list(self.q0))
        limits = "" if self.limits is None else json.dumps(self.limits, sort_keys=True)
        return {
            "problem": self.id, "scenario": self.name, "role": self.role,
            "scheme": self.scheme, "robot": self.robot, "path": self.path,
            "path_size": math.nan if self.path_size is None else self.path_size,
            "noise": self.noise, "scale": self.scale, "channel": self.channel,
            "noise_vector": vector, "q0": start, "limits": limits, "mode": self.mode,
            "seed": self.seed,
            "period": self.period, "duration": self.duration,
        }  # fmt: skip


@dataclass(frozen=True)
class SolverSpec:
    """A solver as the matrix lists it: label (unique), registry name, parameters, y0;
    an ``extra`` solver runs only in the scenarios that name it."""

    label: str
    name: str
    params: dict[str, Any] = field(default_factory=dict)
    y0: str | None = None
    extra: bool = False


@dataclass(frozen=True)
class Cell:
    """One scenario and one solver: the unit whose results form one shard."""

    scenario: Scenario
    solver: SolverSpec

    @property
    def id(self) -> str:
        """The cell id (see :func:`identity`)."""
        return identity(self.scenario, self.solver.label)


@dataclass(frozen=True)
class Job:
    """A unit of work for an executor: a closed-loop cell, or a lockstep scenario with
    the solvers it still needs (every solver sees the same posed, noisy steps). On the
    compiled engine a closed-loop job may carry a ``batch`` of further scenarios that
    differ from ``scenario`` only in their seed (and name), run with the same solver in
    one compiled call (:mod:`bench.seed_batch`)."""

    scenario: Scenario
    solvers: tuple[SolverSpec, ...]
    batch: tuple[Scenario, ...] = ()

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        """The job's scenarios: ``scenario`` and its batch."""
        return (self.scenario, *self.batch)

    @property
    def cells(self) -> list[Cell]:
        return [Cell(scenario, spec) for scenario in self.scenarios for spec in self.solvers]

    @property
    def steps(self) -> int:
        return sum(scenario.steps for scenario in self.scenarios) * len(self.solvers)


@dataclass(frozen=True)
class Matrix:
    """A validated, expanded matrix."""

    name: str
    description: str
    source: str
    scenarios: tuple[Scenario, ...]
    solvers: tuple[SolverSpec, ...]

    def solvers_of(self, scenario: Scenario) -> list[SolverSpec]:
        """The solvers a scenario runs."""
        if scenario.solvers is None:
            return [s for s in self.solvers if not s.extra]
        # A label names a solver, or every point of its parameter grid ("ie-rnn" for
        # "ie-rnn@nu1=100", ...).
        return [
            s for s in self.solvers
            if s.label in scenario.solvers or s.label.split("@")[0] in scenario.solvers
        ]  # fmt: skip

    @property
    def cells(self) -> list[Cell]:
        return [Cell(s, spec) for s in self.scenarios for spec in self.solvers_of(s)]

    def jobs(self, done: set[str] = frozenset()) -> list[Job]:
        """Units of work for the cells not in ``done``."""
        jobs = []
        for scenario in self.scenarios:
            pending = tuple(
                s for s in self.solvers_of(scenario) if Cell(scenario, s).id not in done
            )
            if not pending:
                continue
            if scenario.mode == "lockstep":
                jobs.append(Job(scenario, pending))
            else:
                jobs.extend(Job(scenario, (spec,)) for spec in pending)
        from bench.seed_batch import batched

        return batched(jobs)

    def to_dict(self) -> dict[str, Any]:
        """The resolved matrix (what meta.json records and the hash covers)."""
        return {
            "name": self.name,
            "description": self.description,
            "scenarios": [_scenario_dict(s) for s in self.scenarios],
            "solvers": [asdict(s) for s in self.solvers],
        }

    @property
    def hash(self) -> str:
        """What identifies the cells' results: the resolved matrix but its description
        (rewording it does not make a run another run)."""
        covered = {k: v for k, v in self.to_dict().items() if k != "description"}
        text = json.dumps(covered, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def select(self, **filters: Any) -> Matrix:
        """A sub-matrix (command-line filters and overrides: solvers, schemes, noises,
        modes, duration, period, engine), validated again (:func:`bench.matrix_select.select`)."""
        from bench.matrix_select import select

        return select(self, **filters)


#: Scenario fields added after runs were committed: left out of meta.json and the hash
#: when unset, so that an existing matrix keeps its hash.
_OPTIONAL = {"limits": None, "engine": "reference"}


def _scenario_dict(scenario: Scenario) -> dict[str, Any]:
    values = asdict(scenario)
    for name, unset in _OPTIONAL.items():
        if values[name] == unset:
            del values[name]
    return values


def parse(document: dict, source: str = "<matrix>") -> Matrix:
    """A validated, expanded Matrix from a parsed TOML document (see
    :func:`bench.matrix_file.parse`)."""
    from bench import matrix_file

    return matrix_file.parse(document, source)


def load(name_or_path: str | Path) -> Matrix:
    """A matrix by shipped name ("paper", "quick", "full") or by file path (see
    :func:`bench.matrix_file.load`)."""
    from bench import matrix_file

    return matrix_file.load(name_or_path)


def shipped_names() -> list[str]:
    """Names of the matrices shipped with the package."""
    return sorted(p.stem for p in MATRIX_DIR.glob("*.toml"))


def hash_difference(old_matrix: dict[str, Any] | None, new_matrix: Matrix) -> list[str]:
    """The fields that differ between the matrix a run recorded (meta.json's "matrix")
    and ``new_matrix``, one phrase each (see :func:`bench.matrix_diff.hash_difference`)."""
    from bench import matrix_diff

    return matrix_diff.hash_difference(old_matrix, new_matrix)
