"""Accuracy profiles, translated to each backend's own parameter names in one table.

* ``default``: each backend's own defaults (what a user gets out of the box).
* ``high``: tolerances of 1e-9 (primal, dual, gap) wherever the backend has them.

Settings in :data:`ALWAYS` apply to both profiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from problems.errors import ConfigError
from solvers.base import Solver, package_version

PROFILES = ("default", "high")

_EPS = 1e-9

#: Settings of every profile. OSQP's default picks its rho-update interval from a timing
#: of its setup, which makes results vary from run to run; a fixed interval does not.
ALWAYS: dict[str, dict[str, Any]] = {"osqp": {"adaptive_rho_interval": 25}}

#: backend -> profile -> settings passed to that backend (qpsolvers forwards them as is).
SETTINGS: dict[str, dict[str, dict[str, Any]]] = {
    "osqp": {"high": {"eps_abs": _EPS, "eps_rel": _EPS, "polishing": True, "max_iter": 100_000}},
    "proxqp": {"high": {"eps_abs": _EPS, "eps_rel": 0.0}},
    "clarabel": {"high": {"tol_gap_abs": _EPS, "tol_gap_rel": _EPS, "tol_feas": _EPS}},
    "piqp": {"high": {"eps_abs": _EPS, "eps_rel": _EPS}},
    "qpalm": {"high": {"eps_abs": _EPS, "eps_rel": _EPS, "max_iter": 100_000}},
    "scs": {"high": {"eps_abs": _EPS, "eps_rel": _EPS, "max_iters": 100_000}},
    "ecos": {"high": {"abstol": _EPS, "reltol": _EPS, "feastol": _EPS}},
    "cvxopt": {"high": {"abstol": _EPS, "reltol": _EPS, "feastol": _EPS}},
    "kvxopt": {"high": {"abstol": _EPS, "reltol": _EPS, "feastol": _EPS}},
    "highs": {"high": {"primal_feasibility_tolerance": _EPS, "dual_feasibility_tolerance": _EPS}},
    "daqp": {"high": {"primal_tol": _EPS, "dual_tol": _EPS}},
    "quadprog": {"high": {}},  # a dual active-set method with no tolerance to set
}


def settings(backend: str, profile: str) -> dict[str, Any]:
    """The settings of ``backend`` under ``profile`` (a fresh dict)."""
    if profile not in PROFILES:
        raise ConfigError(
            f"unknown accuracy profile {profile!r}; valid profiles: {', '.join(PROFILES)}"
        )
    return ALWAYS.get(backend, {}) | SETTINGS.get(backend, {}).get(profile, {})


@dataclass
class ProfiledSolver(Solver):
    """A conventional solver configured by an accuracy profile plus its own options.

    Subclasses set ``backend`` (the key of :data:`SETTINGS`) and ``distribution`` (the
    pip package that does the work, for its version).
    """

    backend: ClassVar[str] = ""
    distribution: ClassVar[str] = ""

    profile: str = "default"
    options: dict | None = None

    def __post_init__(self) -> None:
        self._settings = settings(self.backend, self.profile) | dict(self.options or {})

    @property
    def version(self) -> str:
        return package_version(self.distribution)

    def params(self) -> dict[str, Any]:
        return {"profile": self.profile, **self._settings}
