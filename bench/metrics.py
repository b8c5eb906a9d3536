"""Accuracy of a cell's solutions against its noise-free steps, computed for all steps
at once (batched numpy) after the cell has run, so that no metric sits in the step loop.

For step k with data (Q, p, J, b) and a solution (x, lam):

    primal_res = ||J x - b||,   dual_res = ||Q x + p + J' lam||
    residual   = ||A Y - Z|| = sqrt(primal_res^2 + dual_res^2)   (A Y - Z stacks the two)
    x_err      = ||x - x*||, x* the exact solution (NaN where J is rank deficient)
    cond_j     = sigma_max(J) / sigma_min(J)
"""

from __future__ import annotations

import numpy as np

from problems.errors import SingularStepError
from problems.step import RANK_TOLERANCE, QPStep, kkt_solve_stacked, stacked_parts


def singular_values(jacobians: np.ndarray) -> np.ndarray:
    """Singular values of each J (K, m, n), largest first (K, m), from J J'."""
    eig = np.linalg.eigvalsh(jacobians @ jacobians.transpose(0, 2, 1))[:, ::-1]
    return np.sqrt(np.maximum(eig, 0.0))


def exact_solutions(steps, Q, p, J, b, singular: np.ndarray) -> np.ndarray:
    """x* of every step (K, n) by batched KKT solves; NaN rows at rank-deficient steps."""
    n = Q.shape[1]
    regular = singular[:, -1] > RANK_TOLERANCE * np.maximum(singular[:, 0], 1.0)
    out = np.full((len(steps), n), np.nan)
    if not regular.any():
        return out
    try:
        out[regular] = kkt_solve_stacked(Q[regular], p[regular], J[regular], b[regular])[:, :n]
    except np.linalg.LinAlgError:  # one singular KKT matrix fails the batch: one at a time
        for k in np.flatnonzero(regular):
            try:
                out[k] = steps[k].exact()[0]
            except SingularStepError:
                pass
    return out


def accuracy(
    steps: list[QPStep],
    x: np.ndarray,
    lam: np.ndarray,
    ok: np.ndarray,
    x_star: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-step metrics (each (K,)) of solutions x (K, n), lam (K, m) on the noise-free
    ``steps``; NaN where ``ok`` is False (cond_j is always given). ``x_star`` (K, n):
    exact solutions already known (else computed here)."""
    Q, p, J, b = stacked_parts(steps)
    singular = singular_values(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(singular[:, -1] > 0, singular[:, 0] / singular[:, -1], np.inf)
    if x_star is None:
        x_star = exact_solutions(steps, Q, p, J, b, singular)
    x, lam = np.where(ok[:, None], x, np.nan), np.where(ok[:, None], lam, np.nan)
    primal = np.linalg.norm(np.einsum("kij,kj->ki", J, x) - b, axis=1)
    dual_vector = np.einsum("kij,kj->ki", Q, x) + p + np.einsum("kji,kj->ki", J, lam)
    dual = np.linalg.norm(dual_vector, axis=1)
    return {
        "cond_j": cond,
        "primal_res": primal,
        "dual_res": dual,
        "residual": np.hypot(primal, dual),
        "x_err": np.linalg.norm(x - x_star, axis=1),
    }
