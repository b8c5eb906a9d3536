"""Neural-dynamics solvers: Z-RNN, IE-RNN and a varying-parameter IE-RNN.

With the KKT system A Y = Z of a step and its error E = A Y - Z (docs/model.md section 4):

    Z-RNN:   dE/dt = -nu1 Phi(E)
    IE-RNN:  dE/dt = -nu1 Phi(E) - nu2 integral_0^t E

so that A dY = -nu1 Phi(A Y - Z) + dZ - dA Y [- nu2 integral E], the integral being a
state of the solver that starts at 0. The step's rates dA, dZ enter directly, which is
how rate-channel noise reaches these solvers exactly as in the paper's perturbed model.

Discrete time. At control step k the solver returns its current state Y_k (the
network's output at t_k, which the robot applies during the period) and then advances
its state over the period h with step k's data only: explicit Euler by default
(``substeps`` splits h), or classical RK4. Within the period the data are held in one
of two ways (``hold``):

* ``"first-order"`` (default): A(t_k + s) = A_k + s dA_k, Z(t_k + s) = Z_k + s dZ_k,
  the extrapolation a digital implementation can make from one sample and its rates.
  It keeps substeps and RK4 consistent with the continuous model (their error shrinks
  with the step); noise in dZ then also enters Z(t_k + s), by s DeltaN.
* ``"zero-order"``: A, Z, dA, dZ constant over the period. The error term then pulls
  Y back towards the solution at t_k while the rates move it on, a lag of about
  h ||dY/dt|| / 2 whatever the integrator.

With one Euler substep the two are identical (only s = 0 is used) and reproduce the
paper's perturbed model exactly. Explicit Euler is stable only while
(h / substeps) nu1 phi'(0) < 2 (RK4: < 2.785); past that bound the solver returns status
"diverged" with the product in its message instead of an oscillating state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from problems.errors import ConfigError
from problems.step import QPStep
from solvers import kernels
from solvers.activations import Activation
from solvers.base import Result, Solver, package_version

INTEGRATORS = ("euler", "rk4")
HOLDS = ("first-order", "zero-order")
INTEGRALS = ("running", "e-times-t")


def check_integration(name: str, integrator: str, substeps: int, hold: str) -> None:
    """ConfigError for an unknown integrator or hold, or substeps that are not an
    integer >= 1 (the integration parameters every neural solver takes)."""
    if integrator not in INTEGRATORS:
        raise ConfigError(
            f"solver {name!r}: unknown integrator {integrator!r}; "
            f"valid integrators: {', '.join(INTEGRATORS)}"
        )
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ConfigError(f"solver {name!r}: substeps must be an integer >= 1, got {substeps!r}")
    if hold not in HOLDS:
        raise ConfigError(
            f"solver {name!r}: unknown hold {hold!r}; valid holds: {', '.join(HOLDS)}"
        )


@dataclass
class ZRNN(Solver):
    """Zeroing recurrent neural network (Z-RNN).

    Parameters
    ----------
    nu1
        Convergence gain [1/s] (paper: 500).
    activation, xi, p
        Activation function Phi and its parameters (authors' code: power-sigmoid with
        xi = p = 1; the literature's default is xi = 4, p = 3).
    integrator
        "euler" (default) or "rk4".
    substeps
        Integration steps per control period.
    hold
        How the step's data are extended over the period: "first-order" or "zero-order".
    divergence_bound
        ||E|| above which the state is declared diverged.
    """

    name = "z-rnn"
    kind = "neural"
    #: Whether nu1 varies with t as nu1 (t^q + q) (:func:`solvers.kernels.gain`).
    varying_gain: ClassVar[bool] = False

    nu1: float = 500.0
    activation: str = "power-sigmoid"
    xi: float = 1.0
    p: int = 1
    integrator: str = "euler"
    substeps: int = 1
    hold: str = "first-order"
    divergence_bound: float = 1e6
    _phi: Activation = field(init=False, repr=False)
    _slope0: float = field(default=1.0, init=False, repr=False)
    _y: np.ndarray | None = field(default=None, init=False, repr=False)
    _integral: np.ndarray | None = field(default=None, init=False, repr=False)
    _halted: str = field(default="", init=False, repr=False)
    _kernel_params: np.ndarray = field(default=None, init=False, repr=False)
    _stable_period: float = field(default=math.nan, init=False, repr=False)

    def __post_init__(self) -> None:
        self._phi = Activation(self.activation, float(self.xi), self.p)
        self._slope0 = self._phi.slope0
        for gain in self._gain_names():
            value = getattr(self, gain)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ConfigError(
                    f"solver {self.name!r}: {gain} must be a number > 0, got {value!r}"
                )
        check_integration(self.name, self.integrator, self.substeps, self.hold)
        if not self.divergence_bound > 0:
            raise ConfigError(f"solver {self.name!r}: divergence_bound must be > 0")
        self._kernel_params = self._params()

    def _gain_names(self) -> tuple[str, ...]:
        return ("nu1",)

    @property
    def version(self) -> str:
        return package_version("ndqp-bench")

    def params(self) -> dict[str, Any]:
        names = (*self._gain_names(), "activation", "xi", "p", "integrator", "substeps", "hold")
        return {name: getattr(self, name) for name in names}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "gain" in cls.__dict__:
            raise TypeError(
                f"{cls.__name__}: nu1(t) is defined once, by solvers.kernels.gain (which the "
                "integration uses); do not override gain, set varying_gain (and q) instead"
            )

    def gain(self, t: float) -> float:
        """nu1 at time t [1/s]: what the integration uses (:func:`solvers.kernels.gain`
        with this solver's parameters)."""
        return kernels.gain(self._kernel_params, float(t))

    def reset(self, step0: QPStep, y0: Any = None) -> None:
        """Start a task: Y(0) = 0 (the authors' choice), the exact solution of step0
        (``y0="exact"``) or a given vector; the integral of E starts at 0."""
        super().reset(step0)
        size = step0.n + step0.m
        if y0 is None:
            y = np.zeros(size)
        elif isinstance(y0, str):
            if y0 != "exact":
                raise ConfigError(f"solver {self.name!r}: y0 must be None, 'exact' or a vector")
            y = np.concatenate(step0.exact())
        else:
            y = np.array(y0, dtype=float).reshape(-1)
            if y.shape != (size,) or not np.all(np.isfinite(y)):
                raise ConfigError(f"solver {self.name!r}: y0 must be {size} finite numbers")
        self._y = y
        self._integral = np.zeros(size)
        self._halted = ""
        self._kernel_params = self._params()
        self._stable_period = math.nan

    def _params(self) -> np.ndarray:
        """The parameters in the layout of :data:`solvers.kernels.PARAMS`."""
        integral = getattr(self, "integral", None)
        values = {
            "nu1": self.nu1, "gain_q": getattr(self, "q", 0.0),
            "varying_gain": float(self.varying_gain),
            "nu2": getattr(self, "nu2", 0.0),
            "integral": {None: kernels.NO_INTEGRAL, "running": kernels.RUNNING,
                         "e-times-t": kernels.E_TIMES_T}[integral],
            "activation": self._phi.code, "xi": self._phi.xi, "p": self._phi.p, "c": self._phi.c,
            "rk4": float(self.integrator == "rk4"), "first_order": float(self.hold == "first-order"),
            "substeps": self.substeps,
        }  # fmt: skip
        return np.array([values[name] for name in kernels.PARAMS], dtype=float)

    def rate(self, step: QPStep, y: np.ndarray, t: float, integral: np.ndarray | None = None):
        """Continuous-time dynamics at the step's data: (dY/dt, E) for a state Y (and
        the integral of E, for integrating the network with an ODE solver)."""
        (a, z), (da, dz) = step.kkt(), step.kkt_rate()
        y = np.asarray(y, dtype=float)
        integral = np.zeros(y.shape) if integral is None else np.asarray(integral, dtype=float)
        return kernels.rhs(a, z, da, dz, y, integral, float(t), self._kernel_params)

    def _solve(self, step: QPStep, h: float, prepared: Any) -> Result:
        if self._y is None:
            return Result.failure(step, f"{self.name}: reset() was not called before solve()")
        if not self._halted and h != self._stable_period:
            self._halted = self._stability_violation(step.t, h)
            if not self._halted and not self.varying_gain:
                self._stable_period = h  # a constant gain: stable at every t for this h
        if self._halted:
            return Result.failure(step, self._halted, status="diverged")
        output = self._y
        y, integral, error_norm = kernels.step(
            step.Q, step.p, step.J, step.b, step.dQ, step.dp, step.dJ, step.db,
            output, self._integral, step.t, h, self._kernel_params,
        )  # fmt: skip
        if not (error_norm <= self.divergence_bound):  # also catches NaN
            bound = self.divergence_bound
            self._halted = (
                f"{self.name} diverged at t={step.t:.6g} s: ||E|| = {error_norm:.3g} > {bound:g}"
            )
            return Result.failure(step, self._halted, status="diverged")
        self._y, self._integral = y, integral
        if not (kernels.all_finite(y) and kernels.all_finite(integral)):
            # The output is still valid; the next step reports the divergence.
            self._halted = f"{self.name} diverged at t={step.t + h:.6g} s: non-finite state"
        n = step.n
        return Result(output[:n], output[n:], "ok", iterations=self.substeps)

    def compiled_step(self) -> tuple[int, np.ndarray] | None:
        """The compiled step (:class:`solvers.compiled.CompiledStep`): code NEURAL, params
        ``_params()`` then divergence_bound and phi'(0) (:data:`solvers.compiled.NEURAL_PARAMS`),
        the arithmetic of :meth:`_solve`; None for a subclass with dynamics of its own (its
        own ``_solve``, ``reset`` or ``_params``, e.g. the NCP solvers)."""
        from solvers import compiled

        cls = type(self)
        own = ("_solve", "reset", "_params", "_stability_violation")
        if any(getattr(cls, name) is not getattr(ZRNN, name) for name in own):
            return None
        extra = [float(self.divergence_bound), float(self._slope0)]
        return compiled.CompiledStep(compiled.NEURAL, np.append(self._params(), extra))

    def _stability_violation(self, t: float, h: float) -> str:
        """Why the integration is unstable over [t, t + h], or "" when it is not.

        The error dynamics dE/dt = -nu1 phi'(0) E, integrated with steps dt, are stable
        only while dt nu1 phi'(0) < 2 (explicit Euler) or < 2.785 (RK4, real axis).
        Past that the state oscillates or grows: it is reported as diverged, not used.
        """
        bound = 2.0 if self.integrator == "euler" else 2.785
        dt = h / self.substeps
        product = dt * max(self.gain(t), self.gain(t + h)) * self._slope0
        if product < bound:
            return ""
        name = "explicit Euler" if self.integrator == "euler" else "RK4"
        return (
            f"{self.name} diverged at t={t:.6g} s: {name} unstable, h nu1 phi'(0) = {product:.3g} >= {bound:g} "
            "(use a shorter period, more substeps or rk4)"
        )


@dataclass
class IERNN(ZRNN):
    """Integration-enhanced recurrent neural network (IE-RNN), the paper's proposal.

    Parameters
    ----------
    nu2
        Gain of the integral of E [1/s^2] (paper: 2500); other parameters as ZRNN.
    integral
        "running" (the paper's integral of E, kept as a state) or "e-times-t" (E(t) t,
        what the authors' MATLAB code computes instead).
    """

    def __post_init__(self) -> None:
        if self.integral not in INTEGRALS:
            raise ConfigError(
                f"solver {self.name!r}: unknown integral {self.integral!r}; valid: {', '.join(INTEGRALS)}"
            )
        super().__post_init__()

    def params(self) -> dict[str, Any]:
        return {**super().params(), "integral": self.integral}

    name = "ie-rnn"
    nu2: float = 2500.0
    integral: str = "running"

    def _gain_names(self) -> tuple[str, ...]:
        return ("nu1", "nu2")


@dataclass
class VaryingParameterIERNN(IERNN):
    """IE-RNN with a power-type varying gain nu1(t) = nu1 (t^q + q), going past the paper.

    The paper names varying-parameter networks as future work. The gain has the
    power-type form t^q + q of the varying-parameter convergent-differential neural
    network of Z. Zhang et al., "A new varying-parameter convergent-differential
    neural-network for solving time-varying convex QP problem constrained by
    linear-equality", IEEE Trans. Automatic Control 63(12), 2018; the constant factor
    nu1 is ours. The gain grows with t, so the error's decay accelerates as the task goes
    on; nu2 stays constant. Defaults nu1 = 100, q = 1, nu2 = 2500 make the error
    dynamics critically damped at t = 0 (nu1(0)^2 = 4 nu2) and keep explicit Euler at
    1 ms stable over an 8 s task (h nu1(8) phi'(0) = 0.97).
    """

    name = "vp-ie-rnn"
    varying_gain = True
    nu1: float = 100.0
    q: float = 1.0

    def _gain_names(self) -> tuple[str, ...]:
        return ("nu1", "nu2", "q")
