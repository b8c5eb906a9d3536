"""Activation functions Phi of neural-dynamics solvers, applied elementwise.

Each has phi(0) = 0, is odd and increasing; ``slope0`` is phi'(0), which sets the
small-error convergence rate nu1 phi'(0) and the explicit-Euler stability bound
h nu1 phi'(0) < 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from problems.errors import ConfigError
from solvers import kernels


@dataclass(frozen=True)
class Activation:
    """An activation function with its parameters.

    Attributes
    ----------
    name
        One of :data:`ACTIVATIONS`.
    xi
        Shape parameter of power-sigmoid and sinh (> 0).
    p
        Odd integer exponent of power-sigmoid (outer branch) and power.
    """

    name: str = "power-sigmoid"
    xi: float = 1.0
    p: int = 1

    def __post_init__(self) -> None:
        if self.name not in ACTIVATIONS:
            raise ConfigError(
                f"unknown activation {self.name!r}; valid activations: {', '.join(ACTIVATIONS)}"
            )
        if not (np.isfinite(self.xi) and self.xi > 0):
            raise ConfigError(f"activation {self.name!r}: xi must be > 0, got {self.xi}")
        if int(self.p) != self.p or self.p < 1 or self.p % 2 == 0:
            raise ConfigError(
                f"activation {self.name!r}: p must be an odd integer >= 1, got {self.p}"
            )

    @property
    def code(self) -> int:
        """The activation's code in :mod:`solvers.kernels`."""
        return _CODES[self.name]

    @property
    def c(self) -> float:
        """Power-sigmoid's constant (1 + e^-xi) / (1 - e^-xi) (1 for the others)."""
        if self.name != "power-sigmoid":
            return 1.0
        return (1 + math.exp(-self.xi)) / (1 - math.exp(-self.xi))

    def __call__(self, u: np.ndarray) -> np.ndarray:
        # (1 + e^-xi)/(1 - e^-xi) * (1 - e^(-xi u))/(1 + e^(-xi u)) = c tanh(xi u / 2)
        u = np.asarray(u, dtype=float)
        flat = np.ascontiguousarray(u).reshape(-1)
        return kernels.activation(flat, self.code, float(self.xi), int(self.p), self.c).reshape(
            u.shape
        )

    @property
    def slope0(self) -> float:
        """phi'(0)."""
        if self.name == "power-sigmoid":
            return float((1 + np.exp(-self.xi)) / (1 - np.exp(-self.xi)) * self.xi / 2)
        if self.name == "sinh":
            return float(self.xi)
        if self.name == "power":
            return 1.0 if self.p == 1 else 0.0
        return 1.0


#: name -> description
ACTIVATIONS = {
    "linear": "phi(u) = u",
    "power-sigmoid": "c tanh(xi u / 2) for |u| < 1, u^p otherwise (xi, p)",
    "sinh": "phi(u) = sinh(xi u)",
    "power": "phi(u) = u^p, p odd",
}
_CODES = {
    "linear": kernels.LINEAR,
    "power-sigmoid": kernels.POWER_SIGMOID,
    "sinh": kernels.SINH,
    "power": kernels.POWER,
}
