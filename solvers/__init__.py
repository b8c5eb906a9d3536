"""solvers: one interface for neural-dynamics and conventional QP solvers.

>>> import solvers
>>> solvers.available()          # what can run on this machine
>>> solver = solvers.load("ie-rnn", nu1=500.0, nu2=2500.0)
>>> solver.reset(step0)
>>> result = solver.solve(step, h=1e-3)

Every solver implements :class:`solvers.base.Solver`; the registry below is filled by
trying each backend's import, so a missing package only removes its entries.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from problems.errors import ConfigError
from problems.registry import parameter_problems as registry_problems
from problems.registry import suggestion, type_problems, unknown_keyword, with_suggestion
from solvers.base import KINDS, STATUSES, Result, Solver, package_version
from solvers.bounded_neural import IERNNNCP, LVIPDNN, ZRNNNCP
from solvers.exact import ExactKKT
from solvers.lvi94 import LVI94
from solvers.neural import IERNN, ZRNN, VaryingParameterIERNN

__all__ = [
    "KINDS",
    "STATUSES",
    "Result",
    "Solver",
    "SolverInfo",
    "available",
    "info",
    "load",
    "names",
    "parameter_problems",
    "register",
]


@dataclass(frozen=True)
class SolverInfo:
    """A registry row.

    Attributes
    ----------
    name
        Registry name.
    kind
        "neural", "conventional-cold" or "conventional-warm".
    distribution
        The pip distribution that does the work.
    extra
        The ndqp-bench extra that installs it ("" for the core install).
    description
        One line.
    missing
        Why the solver cannot run here ("" when it can).
    bounds
        Whether the solver respects the bounds lb <= x <= ub of a bounded step (every
        conventional solver and the bound-respecting neural ones); the equality-only
        neural solvers ignore them by design.
    fixed_budget
        Whether the solver stops after a fixed iteration budget per step (at its default
        profile) rather than at a tolerance: its accuracy is whatever the budget reaches.
    """

    name: str
    kind: str
    distribution: str
    extra: str
    description: str
    missing: str = ""
    bounds: bool = True
    fixed_budget: bool = False

    @property
    def available(self) -> bool:
        return not self.missing

    @property
    def version(self) -> str:
        return package_version(self.distribution) if self.available else ""


_FACTORIES: dict[str, Callable[..., Solver]] = {}
_INFO: dict[str, SolverInfo] = {}


def _register(info: SolverInfo, factory: Callable[..., Solver] | None) -> None:
    _INFO[info.name] = info
    if factory is not None:
        _FACTORIES[info.name] = factory


for _cls, _text in (
    (ZRNN, "zeroing RNN: dE/dt = -nu1 Phi(E)"),
    (IERNN, "integration-enhanced RNN: dE/dt = -nu1 Phi(E) - nu2 int E (the paper's)"),
    (VaryingParameterIERNN, "IE-RNN with power-type varying gain nu1 (t^q + q) (beyond the paper)"),
):
    _register(SolverInfo(_cls.name, "neural", "ndqp-bench", "", _text, bounds=False), _cls)
for _cls, _text in (
    (LVIPDNN, "LVI primal-dual network: dy/dt = gamma (I + M')(P(y - (My + c)) - y), bounds"),
    (ZRNNNCP, "Z-RNN on the bounded KKT system, smoothed Fischer-Burmeister complementarity"),
    (IERNNNCP, "IE-RNN on the bounded KKT system, smoothed Fischer-Burmeister complementarity"),
):
    _register(SolverInfo(_cls.name, "neural", "ndqp-bench", "", _text), _cls)
_register(
    SolverInfo(
        "exact",
        "conventional-cold",
        "numpy",
        "",
        "dense KKT solve (numpy.linalg.solve); bounded steps: verified active-set reference",
    ),
    ExactKKT,
)

_register(
    SolverInfo(
        "lvi94",
        "conventional-warm",
        "ndqp-bench",
        "",
        "He's 1994 projection-contraction method on the LVI, fixed budget, warm started",
        fixed_budget=True,
    ),
    LVI94,
)

_WARM = (
    ("osqp", "solvers.osqp_warm", "OSQPWarm", "osqp", "OSQP, set up once, updated, warm started"),
    (
        "proxqp",
        "solvers.proxqp_warm",
        "ProxQPWarm",
        "proxsuite",
        "ProxQP dense, updated, warm started",
    ),
    (
        "clarabel",
        "solvers.clarabel_warm",
        "ClarabelWarm",
        "clarabel",
        "Clarabel, built once, data updated",
    ),
)
for _name, _module, _class, _dist, _text in _WARM:
    try:
        _factory = getattr(__import__(_module, fromlist=[_class]), _class)
        _missing = ""
    except ImportError as _exc:
        _factory, _missing = None, f"import failed: {_exc}"
    _register(SolverInfo(_name, "conventional-warm", _dist, "", _text, _missing), _factory)

try:
    import qpsolvers as _qpsolvers

    from solvers.qpsolvers_cold import BACKENDS as _BACKENDS
    from solvers.qpsolvers_cold import QpsolversCold as _QpsolversCold
except ImportError as _exc:  # qpsolvers is a core dependency; say so if it is broken
    _qpsolvers, _BACKENDS, _qp_missing = None, {}, f"qpsolvers import failed: {_exc}"

_CORE_BACKENDS = ("osqp", "proxqp", "clarabel")
for _backend, _dist in _BACKENDS.items():
    _ok = _backend in _qpsolvers.available_solvers
    _register(
        SolverInfo(
            f"qpsolvers:{_backend}",
            "conventional-cold",
            _dist,
            "" if _backend in _CORE_BACKENDS else "qp",
            f"{_backend} through qpsolvers.solve_problem, cold each step",
            "" if _ok else f"qpsolvers finds no {_backend} backend",
        ),
        (lambda backend=_backend, **params: _QpsolversCold(backend=backend, **params))
        if _ok
        else None,
    )


def register(
    name: str,
    factory: Callable[..., Solver],
    kind: str,
    description: str = "",
    distribution: str = "ndqp-bench",
    bounds: bool | None = None,
) -> None:
    """Register a solver from outside the package (a plugin): ``factory(**params)``
    returns a Solver; ``bounds``: whether it respects bounds (default: every kind but
    "neural"). Modules named in the environment variable NDQP_PLUGINS
    (comma-separated) are imported when solvers is, in every worker process too."""
    if kind not in KINDS:
        raise ConfigError(
            f"solver {name!r}: unknown kind {kind!r}; valid kinds: {', '.join(KINDS)}"
        )
    if name in _INFO:
        raise ConfigError(f"solver {name!r} is registered already")
    respects = kind != "neural" if bounds is None else bool(bounds)
    _register(SolverInfo(name, kind, distribution, "", description, bounds=respects), factory)


def names() -> list[str]:
    """Every registered solver name, installed or not."""
    return sorted(_INFO)


def available() -> list[str]:
    """Names of the solvers that can run on this machine."""
    return sorted(name for name, row in _INFO.items() if row.available)


def info(name: str | None = None) -> list[SolverInfo]:
    """Registry rows (all, or the one for ``name``)."""
    if name is None:
        return [_INFO[key] for key in names()]
    return [_row(name)]


def _row(name: str) -> SolverInfo:
    if name not in _INFO:
        valid = names()
        raise ConfigError(
            f"unknown solver {name!r}{suggestion(str(name), valid)}; valid names: {', '.join(valid)}"
        )
    return _INFO[name]


def _declaring(name: str) -> Callable[..., Solver]:
    """What declares a solver's parameters: its factory, or for the qpsolvers entries
    (a closure that fixes the backend) the class they build."""
    return _QpsolversCold if name.startswith("qpsolvers:") else _FACTORIES[name]


def parameter_problems(name: str, params: dict[str, Any]) -> list[tuple[str, str]]:
    """(parameter, message) for each of ``params`` the solver would refuse before it
    could check the value itself: a name it does not take (with a "did you mean"), or a
    value whose type is not the one it declares (a string or a boolean where a number is
    meant, ...; see :func:`problems.registry.parameter_problems`); [] for a solver that
    is unknown or not installed here (:func:`load` says why)."""
    if name not in _FACTORIES:
        return []
    taken = ("backend",) if name.startswith("qpsolvers:") else ()
    return registry_problems(f"solver {name!r}", _declaring(name), params, taken)


def load(name: str, **params: Any) -> Solver:
    """A new solver by name with its parameters.

    Raises
    ------
    ConfigError
        For an unknown name (the error lists the valid ones), a solver that is not
        installed (the error names the pip extra), or a bad parameter.
    """
    row = _row(name)
    if not row.available:
        extra = (
            f"pip install 'ndqp-bench[{row.extra}]'"
            if row.extra
            else f"pip install {row.distribution}"
        )
        raise ConfigError(
            f"solver {name!r} is not installed here ({row.missing}); install it with: {extra}"
        )
    wrong = type_problems(_declaring(name), params)
    if wrong:
        raise ConfigError("; ".join(f"solver {name!r}: {key} {message}" for key, message in wrong))
    try:
        return _FACTORIES[name](**params)
    except TypeError as exc:
        message = unknown_keyword(f"solver {name!r}", _declaring(name), {"backend": 0}, exc)
        raise ConfigError(message or f"solver {name!r}: {exc}") from None
    except ConfigError as exc:  # the constructors' own checks: suggest the close name
        raise ConfigError(with_suggestion(str(exc))) from None


#: The modules named in NDQP_PLUGINS that could not be imported: (module, reason).
PLUGIN_ERRORS: list[tuple[str, str]] = []


def _load_plugins() -> None:
    import importlib
    import os

    for module in filter(None, (m.strip() for m in os.environ.get("NDQP_PLUGINS", "").split(","))):
        try:
            importlib.import_module(module)
        except Exception as exc:  # recorded, not raised: a broken plugin must not break --help
            PLUGIN_ERRORS.append((module, f"{type(exc).__name__}: {exc}"))


def check_plugins() -> None:
    """Raise if a module named in NDQP_PLUGINS could not be imported.

    Raises
    ------
    ConfigError
        One line per such module, with the reason.
    """
    if PLUGIN_ERRORS:
        raise ConfigError("\n".join(
            f"NDQP_PLUGINS names {module!r}, which cannot be imported ({reason}); fix the "
            "module or leave it out of NDQP_PLUGINS" for module, reason in PLUGIN_ERRORS
        ))  # fmt: skip


_load_plugins()
