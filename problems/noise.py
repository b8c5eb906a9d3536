"""Measurement noise DeltaN(t) and the channel through which it enters a posed step.

Kinds (t in [s], vectors of the KKT size n+m unless the channel says otherwise):

* ``none``: zero.
* ``constant``: scale * [1, 2, ..., 9] (the authors' vector; repeated for other sizes).
* ``linear``: scale * t * [1, ..., 1].
* ``harmonic``: scale * [2 sin w, 4 cos 2w, -5 sin 3w, cos 3w, -sin 3w, 3 cos w, -sin w,
  -sin 2w, cos w], w = pi t / T (the authors' 9-component signal, scale 1.5; the
  pattern repeats for other sizes).
* ``random-uniform``: scale * U[0, 1) per component (the authors' "random", scale 0.1).
* ``random-gaussian``: scale * N(0, 1) per component.

The random kinds draw one sample per control period h (the noise's ``period``): the
sample at time t is row k = round(t / h) of a counter-based stream defined by the seed,
component i being 64-bit word i mod 4 of the Philox4x64-10 block (Salmon et al. 2011,
numpy's ``Philox``) at counter (k, i // 4, 0, 0) under the key numpy's ``Philox(seed)``
takes (:class:`numpy.random.SeedSequence`). A uniform is that word's top 53 bits times
2^-53, as numpy's ``random()`` makes it; a gaussian is ``scipy.special.ndtri`` of the
uniform (top 52 bits + 1/2) 2^-52 in (0, 1), one word per sample. So a sample is a pure
function of (seed, k, i): the same time gives the same sample whichever solver or engine
asks and in whatever order, a whole cell's rows come from one compiled call
(:meth:`Noise.samples`) that :meth:`Noise.sample` reproduces bit for bit row by row,
samples of a smaller size are the first components of the larger (the state channel's n
are the rate channel's first n), and distinct seeds give independent streams.

Channels, i.e. where DeltaN enters:

* ``rate``: added to dZ = [-dp; db], the paper's perturbed neural model (section 4);
  only solvers that use the rates (neural dynamics) see it.
* ``value``: added to Z = [-p; b]: the posed QP itself is wrong, for every solver.
* ``state``: added to the measured joint angles q before posing (first n components).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from problems.errors import ConfigError
from problems.philox import uniform_rows
from problems.registry import Registry, suggestion
from problems.step import QPStep

CHANNELS = ("rate", "value", "state")

_HARMONIC = (
    (2.0, np.sin, 1),
    (4.0, np.cos, 2),
    (-5.0, np.sin, 3),
    (1.0, np.cos, 3),
    (-1.0, np.sin, 3),
    (3.0, np.cos, 1),
    (-1.0, np.sin, 1),
    (-1.0, np.sin, 2),
    (1.0, np.cos, 1),
)

_HARMONIC_COEFFICIENT = np.array([c for c, _, _ in _HARMONIC])
_HARMONIC_IS_SINE = np.array([f is np.sin for _, f, _ in _HARMONIC])
_HARMONIC_K = np.array([float(k) for _, _, k in _HARMONIC])

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _harmonic(t, duration, scale, size, coefficient, is_sine, k):
    """scale * the 9-component pattern at w = pi t / T, repeated to ``size``."""
    w = math.pi * t / duration
    out = np.empty(size)
    for i in range(size):
        j = i % 9
        phase = k[j] * w
        out[i] = scale * (coefficient[j] * (math.sin(phase) if is_sine[j] else math.cos(phase)))
    return out


@_jit
def _harmonic_at(times, duration, scale, size, coefficient, is_sine, k):
    """_harmonic at each of the times: (K, size)."""
    out = np.empty((times.size, size))
    for row in range(times.size):
        out[row] = _harmonic(times[row], duration, scale, size, coefficient, is_sine, k)
    return out


@_jit
def _perturbed(top, bottom, delta, out):
    """out = [top - delta[:n], bottom + delta[n:]]: Z = [-p; b], so DeltaN's first n
    components subtract from p (or dp)."""
    n = top.size
    for i in range(n):
        out[i] = top[i] - delta[i]
    for i in range(bottom.size):
        out[n + i] = bottom[i] + delta[n + i]


#: kind -> (default scale, description)
KINDS = {
    "none": (0.0, "no noise"),
    "constant": (1.0, "scale * [1, 2, ..., 9]"),
    "linear": (1.0, "scale * t * [1, ..., 1]"),
    "harmonic": (1.5, "scale * the authors' 9 sines and cosines of pi t / T"),
    "random-uniform": (0.1, "scale * U[0, 1), one sample per period from the seed's stream"),
    "random-gaussian": (0.1, "scale * N(0, 1), one sample per period from the seed's stream"),
}

#: The random kinds' default sampling period [s]: the paper's 1 kHz control period.
DEFAULT_PERIOD = 1e-3


@functools.lru_cache(maxsize=256)
def _key(seed: int) -> tuple[np.uint64, np.uint64]:
    """The Philox key of a seed: the one numpy's ``Philox(seed)`` takes."""
    k0, k1 = np.random.SeedSequence(seed).generate_state(2, np.uint64)
    return k0, k1


def _rows(times: np.ndarray, period: float) -> np.ndarray:
    """The stream's row of each time (K,) [s]: round(t / period) (half to even), int64."""
    rows = np.rint(times / period)
    if not np.all(np.abs(rows) < 2.0**63):
        raise ValueError(f"noise: times / period out of range (period {period} s)")
    return rows.astype(np.int64)


@dataclass(frozen=True)
class Noise:
    """A noise signal and its channel.

    Attributes
    ----------
    kind
        One of :data:`KINDS`.
    scale
        Amplitude multiplier (units of the perturbed quantity).
    channel
        One of :data:`CHANNELS`.
    duration
        T [s] in the harmonic frequency w = pi t / T.
    seed
        Seed of the random kinds: the key of their stream (see the module docstring).
    vector
        For ``constant`` and ``linear``: the vector c (constant c, or c t) in place of
        the authors' pattern; it must have as many entries as the noise is sampled with
        (n + m on the rate and value channels, n on the state channel).
    period
        Sampling period h [s] of the random kinds: the sample at t is the stream's row
        round(t / h), so one sample per control period (``bench.assembly.build`` passes
        the scenario's period; default :data:`DEFAULT_PERIOD`, 1e-3 s). The other kinds
        ignore it.
    """

    kind: str
    scale: float
    channel: str = "rate"
    duration: float = 8.0
    seed: int = 0
    vector: tuple[float, ...] | None = None
    period: float = DEFAULT_PERIOD

    def __post_init__(self) -> None:
        # What every posed step asks, worked out once (not fields: equality and the repr
        # stay those of the fields). See perturbs_data, perturbs_state, label.
        data = self.kind != "none" and self.channel != "state"
        label = f"{self.kind} x{self.scale:g} on {self.channel}"
        rate = self.channel == "rate"
        state = self.kind != "none" and self.channel == "state"
        for name, value in (("_data", data), ("_rate", rate), ("_state", state), ("_label", label)):
            object.__setattr__(self, name, value)

    @property
    def perturbs_data(self) -> bool:
        """Whether the noise is added to posed steps (rate or value channel, not none)."""
        return self._data

    @property
    def perturbs_state(self) -> bool:
        """Whether the noise is added to the measured joint angles (state channel)."""
        return self._state

    def sample(self, t: float, size: int) -> np.ndarray:
        """DeltaN(t) [units of the perturbed quantity], a vector of ``size``
        components (t [s]); for the random kinds, row round(t / period) of the stream,
        bit for bit the row :meth:`samples` gives at that time."""
        t = float(t)
        self._check_size(size)
        if self.kind == "harmonic":
            return _harmonic(
                t, self.duration, self.scale, size,
                _HARMONIC_COEFFICIENT, _HARMONIC_IS_SINE, _HARMONIC_K,
            )  # fmt: skip
        if self.kind.startswith("random"):
            return self._random(np.array([t]), size)[0]
        return self.scale * self._base(size, t)

    def samples(self, times: np.ndarray, size: int) -> np.ndarray:
        """DeltaN at each of the times (K,) [s]: (K, size), row k equal to
        ``sample(times[k], size)`` bit for bit (the harmonic and random kinds in one
        compiled call, the others in a few numpy operations)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        self._check_size(size)
        if self.kind == "harmonic":
            return _harmonic_at(
                times, self.duration, self.scale, size,
                _HARMONIC_COEFFICIENT, _HARMONIC_IS_SINE, _HARMONIC_K,
            )  # fmt: skip
        if self.kind.startswith("random"):
            return self._random(times, size)
        # The arithmetic of sample, for all times: scale * (t * c) for linear.
        base = self._base(size, times[:, None])
        return self.scale * np.broadcast_to(base, (times.size, size))

    def _check_size(self, size: int) -> None:
        """ValueError when a vector of other than ``size`` entries was given."""
        if self.vector is not None and len(self.vector) != size:
            raise ValueError(
                f"noise {self.kind!r}: its vector has {len(self.vector)} entries, the step needs {size}"
            )

    def _base(self, size: int, t):
        """The unscaled none, constant or linear signal at t (a float, or a (K, 1)
        column of times [s])."""
        if self.kind == "none":
            return np.zeros(size)
        vector = np.array(self.vector) if self.vector is not None else None
        if self.kind == "constant":
            return vector if vector is not None else (np.arange(size) % 9 + 1.0)
        return t * (vector if vector is not None else np.ones(size))  # linear

    def _random(self, times: np.ndarray, size: int) -> np.ndarray:
        """scale * the random kind's rows at the times (K,) [s]: (K, size), in one call."""
        gaussian = self.kind == "random-gaussian"
        out = np.empty((times.size, size))
        uniform_rows(_rows(times, self.period), size, *_key(self.seed), gaussian, out)
        if gaussian:
            from scipy.special import ndtri  # its import costs: gaussian noise only

            ndtri(out, out=out)
        out *= self.scale
        return out

    def apply_all(self, steps: list[QPStep]) -> list[QPStep]:
        """``[apply(step) for step in steps]`` (steps of one size), with the noise of all
        steps sampled and added at once."""
        if not (self.perturbs_data and steps):
            return list(steps)
        n, m = steps[0].n, steps[0].m
        delta = self.samples([step.t for step in steps], n + m)
        rate = self.channel == "rate"
        top, bottom = ("dp", "db") if rate else ("p", "b")
        out = np.empty((len(steps), n + m))
        # The same arithmetic as _perturbed, for all steps: Z = [-p; b].
        np.subtract([getattr(step, top) for step in steps], delta[:, :n], out=out[:, :n])
        np.add([getattr(step, bottom) for step in steps], delta[:, n:], out=out[:, n:])
        out.setflags(write=False)  # before the rows are taken: every row is read-only
        label = self.label
        return [step.with_noise(label, rate, row) for step, row in zip(steps, out, strict=True)]

    def apply(
        self, step: QPStep, t: float | None = None, delta: np.ndarray | None = None
    ) -> QPStep:
        """The step with the noise at time t (default ``step.t``) added on the rate or
        value channel; unchanged for the state channel (see :meth:`perturb_state`).
        ``delta``: that noise, already sampled (a row of :meth:`samples`)."""
        if not self._data:
            return step
        size = step.Q.shape[0] + step.J.shape[0]
        if delta is None:
            delta = self.sample(step.t if t is None else t, size)
        elif delta.shape != (size,):
            raise ValueError(f"noise {self.kind!r}: delta must have shape ({size},)")
        out = np.empty(size)
        if self._rate:
            _perturbed(step.dp, step.db, delta, out)
        else:
            _perturbed(step.p, step.b, delta, out)
        out.setflags(write=False)
        return step.with_noise(self._label, self._rate, out)

    @property
    def label(self) -> str:
        """How a noisy step names its noise, e.g. "harmonic x1.5 on rate"."""
        return self._label

    def perturb_state(self, q: np.ndarray, t: float) -> np.ndarray:
        """Measured joint angles: q + DeltaN(t)[:n] on the state channel, else q."""
        if not self._state:
            return q
        return q + self.sample(t, q.shape[0])


def _factory(kind: str):
    default_scale = KINDS[kind][0]

    def make(
        scale: float | None = None,
        channel: str = "rate",
        duration: float = 8.0,
        seed: int = 0,
        vector: list[float] | tuple[float, ...] | None = None,
        period: float = DEFAULT_PERIOD,
    ) -> Noise:
        scale = default_scale if scale is None else float(scale)
        if vector is not None:
            if kind not in ("constant", "linear"):
                raise ConfigError(f"noise {kind!r}: takes no vector (only constant and linear do)")
            values = np.asarray(vector, dtype=float).reshape(-1) if _numbers(vector) else None
            if values is None or not values.size or not np.all(np.isfinite(values)):
                raise ConfigError(
                    f"noise {kind!r}: vector must be a list of finite numbers, got {vector!r}"
                )
            vector = tuple(float(v) for v in values)
        if not np.isfinite(scale) or scale < 0:
            raise ConfigError(f"noise {kind!r}: scale must be finite and >= 0, got {scale}")
        if channel not in CHANNELS:
            valid = ", ".join(CHANNELS)
            raise ConfigError(
                f"noise {kind!r}: unknown channel {channel!r}{suggestion(str(channel), CHANNELS)}; "
                f"valid channels: {valid}"
            )
        duration = float(duration)
        if not np.isfinite(duration) or duration <= 0:
            raise ConfigError(f"noise {kind!r}: duration must be > 0 s, got {duration}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"noise {kind!r}: seed must be a non-negative integer, got {seed!r}")
        period = float(period)
        if not np.isfinite(period) or period <= 0:
            raise ConfigError(f"noise {kind!r}: period must be > 0 s, got {period}")
        return Noise(kind, scale, channel, duration, int(seed), vector, period)

    return make


REGISTRY: Registry[Noise] = Registry("noise")
for _kind, (_scale, _help) in KINDS.items():
    REGISTRY.register(_kind, _factory(_kind), _help)


def _numbers(values) -> bool:
    return isinstance(values, list | tuple) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    )


def load(
    kind: str,
    scale: float | None = None,
    channel: str = "rate",
    duration: float = 8.0,
    seed: int = 0,
    vector: list[float] | tuple[float, ...] | None = None,
    period: float = DEFAULT_PERIOD,
) -> Noise:
    """A noise by kind; ``scale`` None takes the authors' scale for that kind; ``period``
    [s]: the random kinds' sampling period (the control period)."""
    return REGISTRY.load(
        kind, scale=scale, channel=channel, duration=duration, seed=seed, vector=vector,
        period=period,
    )  # fmt: skip


def names() -> list[str]:
    """All noise kinds."""
    return REGISTRY.names()
