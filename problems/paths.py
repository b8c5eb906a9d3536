"""Desired end-effector paths R(t) with analytic derivatives.

Every path is a planar curve c(phi) in the world x-y plane, traced once by the
rest-to-rest time map of the paper (REFERENCE.md section 6)

    phi(t) = 2 pi sin^2(pi t / (2 T)),    T the duration [s],

so that velocity and acceleration vanish at t = 0 and t = T. The curve is shifted so
that R(0) = origin: R(t) = origin + c(phi(t)) - c(0).

>>> from problems import paths
>>> path = paths.load("starfish", origin=(0.24, -0.37, 0.0))
>>> r, dr, ddr = path(1.0)   # [m], [m/s], [m/s^2]
>>> dddr = path.jerk(1.0)    # [m/s^3], used by acceleration-level schemes
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from problems.errors import ConfigError
from problems.registry import Registry

#: A curve returns c, c', c'', c''' with respect to phi, each (3,), for a unit size.
CurveFunction = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _planar(x: tuple[float, ...], y: tuple[float, ...]) -> tuple[np.ndarray, ...]:
    return tuple(np.array([xi, yi, 0.0]) for xi, yi in zip(x, y, strict=True))


def starfish(phi: float) -> tuple[np.ndarray, ...]:
    """x = cos phi + cos(4 phi)/4 - 5/4, y = sin phi - sin(4 phi)/4 (unit size)."""
    c1, s1, c4, s4 = np.cos(phi), np.sin(phi), np.cos(4 * phi), np.sin(4 * phi)
    x = (c1 + c4 / 4 - 1.25, -s1 - s4, -c1 - 4 * c4, s1 + 16 * s4)
    y = (s1 - s4 / 4, c1 - c4, -s1 + 4 * s4, -c1 + 16 * c4)
    return _planar(x, y)


def butterfly(phi: float) -> tuple[np.ndarray, ...]:
    """Temple Fay's butterfly: f = e^cos phi - 2 cos 4phi - sin^5(phi/12),
    x = sin(phi) f, y = cos(phi) f (unit size)."""
    s1, c1 = np.sin(phi), np.cos(phi)
    e = np.exp(c1)
    s4, c4 = np.sin(4 * phi), np.cos(4 * phi)
    su, cu = np.sin(phi / 12), np.cos(phi / 12)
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
    return _planar(x, y)


def circle(phi: float) -> tuple[np.ndarray, ...]:
    """x = cos phi - 1, y = sin phi: a circle of unit radius through the origin."""
    c, s = np.cos(phi), np.sin(phi)
    return _planar((c - 1, -s, -c, s), (s, c, -s, -c))


def lissajous(phi: float) -> tuple[np.ndarray, ...]:
    """x = sin(3 phi), y = sin(2 phi): a closed 3:2 Lissajous figure (unit size)."""
    s3, c3, s2, c2 = np.sin(3 * phi), np.cos(3 * phi), np.sin(2 * phi), np.cos(2 * phi)
    return _planar((s3, 3 * c3, -9 * s3, -27 * c3), (s2, 2 * c2, -4 * s2, -8 * c2))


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

    def _time_map(self, t: float) -> tuple[float, float, float, float]:
        """phi and its first three time derivatives [rad, rad/s, rad/s^2, rad/s^3]."""
        w = np.pi / self.duration
        phi = 2 * np.pi * np.sin(w * t / 2) ** 2
        dphi = np.pi * w * np.sin(w * t)
        ddphi = np.pi * w**2 * np.cos(w * t)
        dddphi = -np.pi * w**3 * np.sin(w * t)
        return phi, dphi, ddphi, dddphi

    def _derivatives(self, t: float) -> tuple[np.ndarray, ...]:
        phi, d1, d2, d3 = self._time_map(float(t))
        c0, c1, c2, c3 = self.curve(phi)
        start = self.curve(0.0)[0]
        s = self.size
        r = self.origin + s * (c0 - start)
        dr = s * c1 * d1
        ddr = s * (c2 * d1**2 + c1 * d2)
        dddr = s * (c3 * d1**3 + 3 * c2 * d1 * d2 + c1 * d3)
        return r, dr, ddr, dddr

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R(t), dR/dt, d2R/dt2 at time t [s]: (3,) each [m, m/s, m/s^2]."""
        r, dr, ddr, _ = self._derivatives(t)
        return r, dr, ddr

    def jerk(self, t: float) -> np.ndarray:
        """d3R/dt3 at time t, (3,) [m/s^3]."""
        return self._derivatives(t)[3]


#: name -> (curve, the paper's size [m] or a sensible one, description)
CURVES: dict[str, tuple[CurveFunction, float, str]] = {
    "starfish": (starfish, 0.08, "starfish of the paper's experiment 1 (size 0.08 m)"),
    "butterfly": (butterfly, 0.035, "Temple Fay butterfly of experiment 2 (size 0.035 m)"),
    "circle": (circle, 0.05, "circle through the start point (radius 0.05 m)"),
    "lissajous": (lissajous, 0.05, "3:2 Lissajous figure (amplitude 0.05 m)"),
}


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
