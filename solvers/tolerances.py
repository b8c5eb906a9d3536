"""How closely each conventional solver reproduces the exact KKT solution.

One table for the equality tests and the reports. The error is the larger of
||x - x*||_inf / max(1, ||x*||_inf) and the same for lam, on noise-free steps (both
schemes on the JACO2, the zhang-li problem, random well-conditioned QPs), at the
``high`` accuracy profile. The default tolerance is 1e-8; looser entries give the
measured error (2026-12, the versions in constraints.txt) and the reason.
"""

from __future__ import annotations

from typing import NamedTuple


class KKTTolerance(NamedTuple):
    """Agreement with the exact solution that a solver is held to.

    Attributes
    ----------
    tolerance
        Largest relative error accepted on a solved step.
    may_fail
        Whether the solver may report a failure on some steps (a known limit).
    measured
        The largest error measured when the entry was written.
    reason
        Why the entry is looser than the default.
    """

    tolerance: float
    may_fail: bool = False
    measured: float | None = None
    reason: str = ""


DEFAULT = KKTTolerance(1e-8)

#: name -> tolerance; names not listed are held to DEFAULT.
KNOWN_LIMITS: dict[str, KKTTolerance] = {
    "proxqp": KKTTolerance(
        1e-7, measured=3.8e-9,
        reason="proximal augmented Lagrangian: stops on residuals of 1e-9, x error up to "
        "cond(A) times that",
    ),
    "qpsolvers:proxqp": KKTTolerance(1e-7, measured=1.9e-9, reason="as proxqp"),
    "qpsolvers:qpalm": KKTTolerance(
        1e-7, measured=2.8e-9,
        reason="proximal augmented Lagrangian: stops on residuals of 1e-9",
    ),
    "qpsolvers:highs": KKTTolerance(
        2e-6, measured=2.9e-7,
        reason="HiGHS's QP solver stops near 1e-7 even with feasibility tolerances of 1e-9",
    ),
    "qpsolvers:ecos": KKTTolerance(
        5e-4, may_fail=True, measured=6e-5,
        reason="qpsolvers poses the QP to ECOS as an SOCP (epigraph of a Cholesky factor); "
        "the error stays near 1e-5 and at the high profile ECOS stops with 'inaccurate "
        "results' (exit flag 10) on some Hybrid Torque steps",
    ),
}  # fmt: skip


def kkt_tolerance(name: str) -> KKTTolerance:
    """The entry for solver ``name``."""
    return KNOWN_LIMITS.get(name, DEFAULT)
