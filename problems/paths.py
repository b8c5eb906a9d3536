"""Desired end-effector paths R(t) with analytic derivatives.

Every path is a planar curve c(phi) in the world x-y plane, traced once by the
rest-to-rest time map of the paper (docs/model.md section 6)

    phi(t) = 2 pi sin^2(pi t / (2 T)),    T the duration [s],

so that the velocity vanishes at t = 0 and t = T (the acceleration does not: phi's second
derivative there is pi^3 / T^2, see docs/model.md section 6). The curve is shifted so
that R(0) = origin: R(t) = origin + c(phi(t)) - c(0).

>>> from problems import paths
>>> path = paths.load("starfish", origin=(0.24, -0.37, 0.0))
>>> r, dr, ddr = path(1.0)   # [m], [m/s], [m/s^2]
>>> dddr = path.jerk(1.0)    # [m/s^3], used by acceleration-level schemes
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

from problems.errors import ConfigError
from problems.registry import Registry

#: A planar curve of unit size returns (x, dx, ddx, dddx) and (y, dy, ddy, dddy): its
#: derivatives with respect to phi, as floats (z = 0).
CurveFunction = Callable[[float], tuple[tuple[float, ...], tuple[float, ...]]]


_jit = numba.njit(cache=True, nogil=True)


@_jit
def starfish(phi: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """x = cos phi + cos(4 phi)/4 - 5/4, y = sin phi - sin(4 phi)/4 (unit size)."""
    c1, s1, c4, s4 = math.cos(phi), math.sin(phi), math.cos(4 * phi), math.sin(4 * phi)
    x = (c1 + c4 / 4 - 1.25, -s1 - s4, -c1 - 4 * c4, s1 + 16 * s4)
    y = (s1 - s4 / 4, c1 - c4, -s1 + 4 * s4, -c1 + 16 * c4)
    return x, y


@_jit
def butterfly(phi: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Temple Fay's butterfly: f = e^cos phi - 2 cos 4phi - sin^5(phi/12),
    x = sin(phi) f, y = cos(phi) f (unit size)."""
    s1, c1 = math.sin(phi), math.cos(phi)
    e = math.exp(c1)
    s4, c4 = math.sin(4 * phi), math.cos(4 * phi)
    su, cu = math.sin(phi / 12), math.cos(phi / 12)
    f = (
        e - 2 * c4 - su**5,
        -s1 * e + 8 * s4 - (5 / 12) * su**4 * cu,
        (s1**2 - c1) * e + 32 * c4 - (5 / 144) * (4 * su**3 * cu**2 - su**5),
        s1 * (3 * c1 + 1 - s1**2) * e
        - 128 * s4
        - (5 / 1728) * (12 * su**2 * cu**3 - 13 * su**4 * cu),
    )
    # Leibniz rule for sin(phi) f and cos(phi) f.
    x = (
        s1 * f[0],
        c1 * f[0] + s1 * f[1],
        -s1 * f[0] + 2 * c1 * f[1] + s1 * f[2],
        -c1 * f[0] - 3 * s1 * f[1] + 3 * c1 * f[2] + s1 * f[3],
    )
    y = (
        c1 * f[0],
        -s1 * f[0] + c1 * f[1],
        -c1 * f[0] - 2 * s1 * f[1] + c1 * f[2],
        s1 * f[0] - 3 * c1 * f[1] - 3 * s1 * f[2] + c1 * f[3],
    )
    return x, y


@_jit
def circle(phi: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """x = cos phi - 1, y = sin phi: a circle of unit radius through the origin."""
    c, s = math.cos(phi), math.sin(phi)
    return (c - 1, -s, -c, s), (s, c, -s, -c)


@_jit
def lissajous(phi: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """x = sin(3 phi), y = sin(2 phi): a closed 3:2 Lissajous figure (unit size)."""
    s3, c3, s2, c2 = math.sin(3 * phi), math.cos(3 * phi), math.sin(2 * phi), math.cos(2 * phi)
    return (s3, 3 * c3, -9 * s3, -27 * c3), (s2, 2 * c2, -4 * s2, -8 * c2)


@_jit
def _time_map(t: float, duration: float) -> tuple[float, float, float, float]:
    """phi and its first three time derivatives [rad, rad/s, rad/s^2, rad/s^3]."""
    w = math.pi / duration
    s_half = math.sin(w * t / 2)
    s, c = math.sin(w * t), math.cos(w * t)
    phi = 2 * math.pi * s_half * s_half
    return phi, math.pi * w * s, math.pi * w * w * c, -math.pi * w**3 * s


@_jit
def _combine(x, y, timing, size, start, origin) -> np.ndarray:
    """Faa di Bruno: the curve's derivatives in phi and phi's in t -> rows R, dR, ddR,
    dddR (4, 3)."""
    out = np.zeros((4, 3))
    combine_into(x, y, timing, size, start, origin, out)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def combine_into(x, y, timing, size, start, origin, out) -> None:
    """:func:`_combine` into a given (4, 3) array (the compiled engine's, allocation-free);
    the row z of dR, ddR, dddR is 0, R's the origin's."""
    _, d1, d2, d3 = timing
    for axis in range(3):
        out[1, axis] = out[2, axis] = out[3, axis] = 0.0
    for axis in range(2):
        c = x if axis == 0 else y
        out[0, axis] = size * (c[0] - start[axis]) + origin[axis]
        out[1, axis] = size * c[1] * d1
        out[2, axis] = size * (c[2] * d1 * d1 + c[1] * d2)
        out[3, axis] = size * (c[3] * d1**3 + 3 * c[2] * d1 * d2 + c[1] * d3)
    out[0, 2] = origin[2]


#: name -> (curve, the paper's size [m] or a sensible one, description): the one table
#: of the curves defined here (compiled functions, as above). A curve's position in it
#: is its code in the compiled dispatch (_known_curve); a curve not in it (a user's Path) takes
#: the general, uncompiled route.
CURVES: dict[str, tuple[CurveFunction, float, str]] = {
    "starfish": (starfish, 0.08, "starfish of the paper's experiment 1 (size 0.08 m)"),
    "butterfly": (butterfly, 0.035, "Temple Fay butterfly of experiment 2 (size 0.035 m)"),
    "circle": (circle, 0.05, "circle through the start point (radius 0.05 m)"),
    "lissajous": (lissajous, 0.05, "3:2 Lissajous figure (amplitude 0.05 m)"),
}

_CODES = {curve: code for code, (curve, _, _) in enumerate(CURVES.values())}


@_jit
def _known_curve(code, phi):
    """``CURVES``' curve number ``code`` at phi (a code past the end: the last curve).

    Written out, not built from the table by closures: closures made by one factory share
    a name, and numba's cached code of two processes could then call each other's (found:
    in the workers of a fresh checkout, Path.positions of the butterfly evaluated the
    circle, a position error of 25 mm at t = 0). The assertion below keeps it the table's.
    """
    if code == 0:
        return starfish(phi)
    if code == 1:
        return butterfly(phi)
    if code == 2:
        return circle(phi)
    return lissajous(phi)


assert [curve for curve, _, _ in CURVES.values()] == [starfish, butterfly, circle, lissajous], (
    "problems.paths: _known_curve must list CURVES in its order"
)


@_jit
def _known_derivatives(code, t, duration, size, start, origin) -> np.ndarray:
    timing = _time_map(t, duration)
    x, y = _known_curve(code, timing[0])
    return _combine(x, y, timing, size, start, origin)


@numba.njit(cache=True, nogil=True, inline="always")
def known_derivatives_into(code, t, duration, size, start, origin, out) -> None:
    """:func:`_known_derivatives` into a given (4, 3) array (the compiled engine's)."""
    timing = _time_map(t, duration)
    x, y = _known_curve(code, timing[0])
    combine_into(x, y, timing, size, start, origin, out)


@_jit
def _known_positions(code, times, duration, size, start, origin) -> np.ndarray:
    out = np.empty((times.size, 3))
    for k in range(times.size):
        out[k] = _known_derivatives(code, times[k], duration, size, start, origin)[0]
    return out


@dataclass(frozen=True)
class Path:
    """A desired path R(t) = origin + size * (c(phi(t)) - c(0)).

    Attributes
    ----------
    name
        Registry name.
    curve
        Unit-size curve with derivatives up to third order in phi.
    duration
        T [s]: the curve is traced once, at rest at t = 0 and t = T.
    size
        Scale factor of the curve [m].
    origin
        R(0) in the world frame, (3,) [m].
    """

    name: str
    curve: CurveFunction
    duration: float
    size: float
    origin: np.ndarray
    _start: np.ndarray = field(init=False, repr=False, compare=False)
    _code: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # R(0) = origin: the curve's value at phi = 0 is subtracted (computed once).
        x, y = self.curve(0.0)
        object.__setattr__(self, "_start", np.array([x[0], y[0]]))
        object.__setattr__(self, "_code", _CODES.get(self.curve, -1))

    def derivatives(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """R, dR/dt, d2R/dt2 and d3R/dt3 at time t [s], each (3,) [m, m/s, m/s^2, m/s^3]."""
        return tuple(self.table(t))

    def table(self, t: float) -> np.ndarray:
        """R, dR/dt, d2R/dt2 and d3R/dt3 at time t [s] as the rows of one (4, 3) array."""
        if self._code >= 0:  # one compiled call for the curves defined here
            return _known_derivatives(
                self._code, float(t), self.duration, self.size, self._start, self.origin
            )
        timing = _time_map(float(t), self.duration)
        x, y = self.curve(timing[0])
        return _combine(x, y, timing, self.size, self._start, self.origin)

    def positions(self, times: np.ndarray) -> np.ndarray:
        """R at each of the times (K,) [s]: (K, 3) [m] (one compiled call for the curves
        defined here)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if self._code >= 0:
            args = (self.duration, self.size, self._start, self.origin)
            return _known_positions(self._code, times, *args)
        return np.array([self.table(t)[0] for t in times]).reshape(-1, 3)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R(t), dR/dt, d2R/dt2 at time t [s]: (3,) each [m, m/s, m/s^2]."""
        r, dr, ddr, _ = self.derivatives(t)
        return r, dr, ddr

    def jerk(self, t: float) -> np.ndarray:
        """d3R/dt3 at time t, (3,) [m/s^3]."""
        return self.derivatives(t)[3]


def _factory(name: str) -> Callable[..., Path]:
    curve, default_size, _ = CURVES[name]

    def make(
        duration: float = 8.0,
        size: float | None = None,
        origin: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
    ) -> Path:
        duration = float(duration)
        if not np.isfinite(duration) or duration <= 0:
            raise ConfigError(
                f"path {name!r}: duration must be a positive number of seconds, got {duration}"
            )
        size = default_size if size is None else float(size)
        if not np.isfinite(size) or size <= 0:
            raise ConfigError(
                f"path {name!r}: size must be a positive length in metres, got {size}"
            )
        origin = np.asarray(origin, dtype=float).reshape(-1)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ConfigError(f"path {name!r}: origin must be 3 finite numbers [m], got {origin}")
        origin.setflags(write=False)
        return Path(name, curve, duration, size, origin)

    return make


REGISTRY: Registry[Path] = Registry("path")
for _name, (_curve, _size, _help) in CURVES.items():
    REGISTRY.register(_name, _factory(_name), _help)


def load(
    name: str,
    duration: float = 8.0,
    size: float | None = None,
    origin: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
) -> Path:
    """A path by name, traced in ``duration`` [s], scaled to ``size`` [m] (None: the
    paper's), starting at ``origin`` [m]."""
    return REGISTRY.load(name, duration=duration, size=size, origin=origin)


def names() -> list[str]:
    """All path names."""
    return REGISTRY.names()
