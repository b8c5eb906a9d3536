"""Paths: analytic derivatives against finite differences, start, rest and closure."""

from __future__ import annotations

import numpy as np
import pytest

from problems import paths
from problems.errors import ConfigError
from tests.conftest import central_difference

ORIGIN = (0.24, -0.37, -0.008)


@pytest.mark.parametrize("name", paths.names())
def test_derivatives_against_finite_differences(name):
    path = paths.load(name, origin=ORIGIN)
    for t in np.linspace(0.3, 7.7, 9):
        _, dr, ddr = path(t)
        np.testing.assert_allclose(dr, central_difference(lambda s: path(s)[0], t), atol=1e-8)
        np.testing.assert_allclose(ddr, central_difference(lambda s: path(s)[1], t), atol=1e-8)
        np.testing.assert_allclose(
            path.jerk(t), central_difference(lambda s: path(s)[2], t), atol=1e-7
        )


@pytest.mark.parametrize("name", paths.names())
def test_starts_at_origin_at_rest_in_the_xy_plane(name):
    path = paths.load(name, duration=5.0, origin=ORIGIN)
    for t in (0.0, 5.0):
        _, dr, _ = path(t)
        np.testing.assert_allclose(dr, 0, atol=1e-15)
    np.testing.assert_allclose(path(0.0)[0], ORIGIN, atol=1e-15)
    heights = [path(t)[0][2] for t in np.linspace(0, 5, 50)]
    np.testing.assert_allclose(heights, ORIGIN[2], atol=1e-15)


@pytest.mark.parametrize("name", ["starfish", "circle", "lissajous"])
def test_closed_paths_close(name):
    path = paths.load(name, origin=ORIGIN)
    np.testing.assert_allclose(path(8.0)[0], ORIGIN, atol=1e-14)
    span = np.ptp([path(t)[0] for t in np.linspace(0, 8, 200)], axis=0)
    assert span[:2].min() > 0.02  # not a degenerate curve


def test_butterfly_ends_size_over_32_from_its_start():
    path = paths.load("butterfly", origin=ORIGIN)
    gap = path(8.0)[0] - np.array(ORIGIN)
    np.testing.assert_allclose(gap, [0.0, -0.035 / 32, 0.0], atol=1e-14)


def test_paper_shapes_and_sizes():
    # Starfish at phi = pi: x = aa (-1 + 1/4 - 5/4) = -2 aa, y = 0; reached at t = T/2.
    star = paths.load("starfish")
    np.testing.assert_allclose(star(4.0)[0], [-2 * 0.08, 0.0, 0.0], atol=1e-14)
    # Butterfly at phi = pi: f = e^-1 - 2 - sin^5(pi/12), x = 0, y = -(f - (e - 2)) aa.
    fly = paths.load("butterfly")
    f_pi = np.exp(-1) - 2 - np.sin(np.pi / 12) ** 5
    np.testing.assert_allclose(fly(4.0)[0], [0.0, 0.035 * (-f_pi - (np.e - 2)), 0.0], atol=1e-14)
    assert paths.load("starfish", size=0.1)(4.0)[0][0] == pytest.approx(-0.2)


def test_time_map_traces_the_curve_once():
    # phi(T/2) = pi, phi(T) = 2 pi: check through the circle (radius 0.05).
    circle = paths.load("circle", duration=2.0)
    np.testing.assert_allclose(circle(1.0)[0], [-0.1, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"size": -1.0}, "size"),
        ({"origin": (0.0, 1.0)}, "origin"),
    ],
)
def test_bad_parameters_are_reported(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        paths.load("starfish", **kwargs)


def test_unknown_path_lists_names():
    with pytest.raises(ConfigError, match="valid names: butterfly, circle, lissajous, starfish"):
        paths.load("heart")


@pytest.mark.parametrize("name", paths.names())
def test_positions_at_many_times_match_one_at_a_time(name):
    path = paths.load(name, origin=ORIGIN)
    times = np.linspace(0.0, 8.0, 17)
    expected = np.array([path(t)[0] for t in times])
    np.testing.assert_array_equal(path.positions(times), expected)
    # A curve defined outside the module takes the general (uncompiled) route.
    custom = paths.Path("custom", lambda phi: path.curve(phi), 8.0, path.size, path.origin)
    np.testing.assert_allclose(custom.positions(times), expected, atol=1e-15)


def test_every_curve_of_the_table_has_its_compiled_code():
    """The table is the one place a curve is added: its position is the code the
    compiled dispatch picks it by, and a registered name loads it."""
    phis = np.linspace(-1.0, 7.0, 5)
    for code, (name, (curve, size, _)) in enumerate(paths.CURVES.items()):
        path = paths.load(name)
        assert path.curve is curve and path.size == size and path._code == code
        for phi in phis:
            assert paths._known_curve(code, phi) == curve(phi)
    assert set(paths.names()) == set(paths.CURVES)


def test_the_compiled_dispatch_picks_each_curve_of_the_table():
    for code, (curve, _, _) in enumerate(paths.CURVES.values()):
        assert paths._known_curve(code, 0.3) == curve(0.3)
