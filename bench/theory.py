"""The linearised error dynamics' steady states that the validation checks measure
against (docs/model.md section 4.6), shared by the equality-only and the bounded checks.
"""

from __future__ import annotations

TOLERANCE = 0.05  # theory checks: predicted against measured within 5 percent


def predicted_residual(
    design: str, noise: str, norm_c: float, nu1: float, nu2: float, slope0: float, t: float
) -> float:
    """Steady-state ||E|| of the linearised error dynamics (docs/model.md section 4).

    Z-RNN, constant c: ||c|| / (nu1 phi'(0)); Z-RNN, c t: ||c|| (t / k - 1 / k^2) with
    k = nu1 phi'(0) (growing like t); IE-RNN, constant: 0; IE-RNN, c t: ||c|| / nu2.
    """
    k = nu1 * slope0
    if design == "z-rnn":
        return norm_c / k if noise == "constant" else norm_c * (t / k - 1 / k**2)
    return 0.0 if noise == "constant" else norm_c / nu2


def growth_ratio(nu1: float, slope0: float, t: float) -> float:
    """||E(t)|| / ||E(t/2)|| of the Z-RNN under linear noise, (t/k - 1/k^2) / (t/(2k) - 1/k^2):
    about 2, the check that the residual grows like t (whatever its scale)."""
    k = nu1 * slope0
    return (t / k - 1 / k**2) / (t / (2 * k) - 1 / k**2)


def check_prediction(predicted: float, measured: float, reference: float) -> tuple[float, bool]:
    """Relative error (against the reference scale when the prediction is 0) and pass;
    with no scale at all (both 0) only an exact match passes."""
    scale = predicted if predicted > 0 else reference
    if not scale > 0:  # a relative error needs a scale: 0 or inf, no division by 0
        error = 0.0 if measured == predicted else float("inf")
    else:
        error = abs(measured - predicted) / scale
    return float(error), bool(error <= TOLERANCE)
