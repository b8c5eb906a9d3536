"""The bound-respecting neural solvers (docs/model.md section 12) on a static bounded QP
and their contract: the equilibria (exact for lvi-pdnn, the eps-perturbed solution for
z-rnn-ncp / ie-rnn-ncp), the LVI network's dynamics against its formula, parameters,
statuses and starts. Along time (a moving box, the JACO2 in closed loop):
test_bounded_neural_loop.py."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from problems.bounded import bounded_solution
from problems.errors import ConfigError
from problems.kkt import exact_solution
from problems.step import QPStep
from tests.builders import bounded_step, random_step, with_bounds

H = 1e-3  # control period [s]
NCP = ["z-rnn-ncp", "ie-rnn-ncp"]
BOUNDED_NEURAL = ["lvi-pdnn", *NCP]


def static_step() -> QPStep:
    """A seeded static bounded QP (n = 6, m = 3, zero rates): two bounds that cut the
    unbounded solution off, two variables with bounds on both sides 1 away from it, two
    unbounded (tests.builders.bounded_step)."""
    return bounded_step(np.random.default_rng(0), 6, 3, active=2, inactive=2)


def margin(step: QPStep, reference) -> float:
    """delta: the smallest active multiplier and inactive finite gap of the reference."""
    x, lower, upper = reference.x, reference.active_lower, reference.active_upper
    mus = np.concatenate([reference.mu_lower[lower], reference.mu_upper[upper]])
    gaps = np.concatenate(
        [(x - step.lb)[np.isfinite(step.lb) & ~lower], (step.ub - x)[np.isfinite(step.ub) & ~upper]]
    )
    return float(np.concatenate([mus, gaps]).min())


def sensitivity(step: QPStep, reference) -> float:
    """||K^-1||_inf of the KKT matrix on the reference's active set A, unknowns
    (x, lam, mu_A): K = [[Q, J', I_A], [J, 0, 0], [I_A', 0, 0]] (the signs of the
    columns of I_A do not change the norm)."""
    active = np.flatnonzero(reference.active_lower | reference.active_upper)
    n, m, a = step.n, step.m, active.size
    cols = np.eye(n)[:, active]
    k_mat = np.block(
        [
            [step.Q, step.J.T, cols],
            [step.J, np.zeros((m, m)), np.zeros((m, a))],
            [cols.T, np.zeros((a, m)), np.zeros((a, a))],
        ]
    )
    return float(np.abs(np.linalg.inv(k_mat)).sum(axis=1).max())


def first_order_shift(step: QPStep, reference, eps: float) -> np.ndarray:
    """The NCP equilibrium's (x, lam, mu) minus the reference's, to first order in eps:
    K^-1 [-r; 0; -s] on the active set (see :func:`sensitivity`), r the inactive bounds'
    multipliers mu_upper - mu_lower = eps / 2 (1 / (ub - x) - 1 / (x - lb)) (finite
    bounds only), s the signed gaps of the active ones (x = ub - eps / (2 mu_upper) or
    lb + eps / (2 mu_lower)); the inactive entries of mu move by r."""
    lower, upper = reference.active_lower, reference.active_upper
    active = np.flatnonzero(lower | upper)
    n, m, a = step.n, step.m, active.size
    x = reference.x
    with np.errstate(divide="ignore"):  # 1 / inf = 0; the divisions by 0 are not used
        r = eps / 2 * (1 / (step.ub - x) - 1 / (x - step.lb))
        s = np.where(upper, eps / (2 * reference.mu_upper), 0.0)
        s -= np.where(lower, eps / (2 * reference.mu_lower), 0.0)
    r[lower | upper] = 0.0  # an active variable's other bound moves its own multiplier
    cols = np.eye(n)[:, active]
    k_mat = np.block(
        [
            [step.Q, step.J.T, cols],
            [step.J, np.zeros((m, m)), np.zeros((m, a))],
            [cols.T, np.zeros((a, m)), np.zeros((a, a))],
        ]
    )
    shift = np.linalg.solve(k_mat, np.concatenate([-r, np.zeros(m), -s[active]]))
    mu = r.copy()
    mu[active] = shift[n + m :]
    return np.concatenate([shift[: n + m], mu])


def run_static(solver, step: QPStep, count: int):
    """``count`` periods from Y(0) = 0 on the static step; the last result."""
    solver.reset(step)
    for _ in range(count):
        result = solver.solve(step, H).checked(step)
        assert result.ok, result.message
    return result


def test_the_static_problem_has_active_bounds_with_a_margin():
    """What the equilibrium tests rely on: the unbounded solution violates some bounds,
    the reference has active bounds, and none is weakly active (delta >= 0.5; measured
    0.72, the smaller active multiplier)."""
    step = static_step()
    x_free = exact_solution(step.t, step.Q, step.p, step.J, step.b)[0]  # bounds ignored
    assert np.any((x_free < step.lb) | (x_free > step.ub))
    reference = bounded_solution(step)
    assert np.count_nonzero(reference.active_lower | reference.active_upper) >= 1
    assert margin(step, reference) >= 0.5
    assert not np.any(step.dlb) and not np.any(step.dub) and not np.any(step.dp)


@pytest.mark.parametrize("name", NCP)
def test_ncp_equilibrium_is_the_eps_perturbed_solution(name):
    """From Y(0) = 0 with zero rates, E -> 0 (linear activation: E_k ~ (1 - h nu1)^k E_0,
    h nu1 = 0.2, 400 periods; ie-rnn-ncp critically damped, nu2 = nu1^2 / 4) at the
    point where every finite bound's gap g and multiplier mu satisfy g mu = eps / 2,
    g > 0, mu > 0 (phi_eps = 0), an interior point.

    Its distance to the reference: relative to the reference's KKT system on the active
    set A (matrix K), the equilibrium solves the same system with the active rows moved
    by the gaps eps / (2 mu_A) and the stationarity rows by the inactive multipliers
    eps / (2 g_I), each at most eps / (2 delta) (to first order), so
    |(x, lam, mu) - (x*, lam*, mu*)|_inf <= ||K^-1||_inf eps / (2 delta) (1 + O(eps /
    delta^2)). Tolerance: ||K^-1||_inf eps / delta (a factor 2 for the higher-order
    terms, O(eps / delta^2) = 2e-6 relative here; ||K^-1||_inf = 9.1, delta = 0.72), at
    eps = 1e-6 and 1e-8: bounds 1.3e-5 and 1.3e-7, measured 1.7e-6 and 1.7e-8 (the
    largest of the x, lam and mu errors; the norm bound is a worst case over the
    directions). The error is proportional to eps: the ratio of the two is 100 to first
    order, required within a factor 2 (measured 100.0). Sharper, the error is the
    first-order shift K^-1 [-r; 0; -s] itself (r the inactive multipliers eps / (2 g), s
    the signed gaps eps / (2 mu*)), within 1e-4 of its size at eps = 1e-6 (measured
    2e-6, the second-order terms)."""
    step = static_step()
    reference = bounded_solution(step)
    delta, norm = margin(step, reference), max(sensitivity(step, reference), 1.0)
    errors = {}
    for eps in (1e-6, 1e-8):
        params = {"activation": "linear", "nu1": 200.0, "eps": eps}
        solver = solvers.load(name, **params, **({"nu2": 1e4} if name == "ie-rnn-ncp" else {}))
        result = run_static(solver, step, 400)
        assert np.linalg.norm(solver.residual(step)) < 1e-12
        n, m = step.n, step.m
        state = solver.state
        mu_lower, mu_upper = state[n + m : 2 * n + m], state[2 * n + m :]
        for bound, gap, mu in (
            (step.lb, state[:n] - step.lb, mu_lower),
            (step.ub, step.ub - state[:n], mu_upper),
        ):
            finite = np.isfinite(bound)
            assert np.all(gap[finite] > 0) and np.all(mu[finite] > 0)
            np.testing.assert_allclose(gap[finite] * mu[finite], eps / 2, rtol=1e-6)
            np.testing.assert_array_equal(mu[~finite], 0.0)  # an infinite bound's row is mu
        error = np.concatenate(
            [result.x - reference.x, result.lam - reference.lam, result.mu - reference.mu]
        )
        errors[eps] = np.abs(error).max()
        predicted = first_order_shift(step, reference, eps)
        np.testing.assert_allclose(error, predicted, rtol=0, atol=1e-4 * np.abs(predicted).max())
        assert errors[eps] <= norm * eps / delta, (eps, errors[eps], norm * eps / delta)
    assert 50 <= errors[1e-6] / errors[1e-8] <= 200


def test_lvi_equilibrium_is_the_bounded_solution():
    """The LVI network's equilibrium P_Omega(y - (M y + c)) = y is the bounded KKT point
    itself (dual_bound 1e8 far above |lam|): from y(0) = 0 with zero rates it is reached
    to rounding. gamma = 1e3 with 20 substeps, (h / substeps) gamma lambda_max((I + M') M)
    = 0.52 (lambda_max = 10.4 on this step) < 2; the slowest mode, gamma lambda_min = 360
    /s, leaves e^-100 after 0.3 s. Tolerance 1e-9 (the reference's own KKT tolerance;
    measured 1e-15 on x, lam and mu = -(Q x + p + J' lam)); x inside the bounds to 1e-12."""
    step = static_step()
    reference = bounded_solution(step)
    result = run_static(solvers.load("lvi-pdnn", gamma=1e3, substeps=20), step, 300)
    assert result.mu is None  # the network has no bound multipliers of its own
    mu = -(step.Q @ result.x + step.p + step.J.T @ result.lam)  # stationarity
    np.testing.assert_allclose(result.x, reference.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.lam, reference.lam, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mu, reference.mu, rtol=0, atol=1e-9)
    assert np.all(result.x >= step.lb - 1e-12) and np.all(result.x <= step.ub + 1e-12)


# -- the LVI network against its formula ----------------------------------------------


def test_lvi_rate_is_the_projection_network():
    """rate() is gamma (I + M') (P_Omega(y - (M y + c)) - y) written out in numpy, with
    ||e|| the projection residual's norm, and it vanishes at the reference solution."""
    rng = np.random.default_rng(12)
    step = static_step()
    n, m = step.n, step.m
    gamma, bound = 3.0, 1.5  # a small dual_bound so that the u-clip acts
    solver = solvers.load("lvi-pdnn", gamma=gamma, dual_bound=bound)
    big_m = np.block([[step.Q, -step.J.T], [step.J, np.zeros((m, m))]])
    c = np.concatenate([step.p, -step.b])
    low = np.concatenate([step.lb, np.full(m, -bound)])
    high = np.concatenate([step.ub, np.full(m, bound)])
    for _ in range(3):
        y = rng.uniform(-2.0, 2.0, n + m)
        e = np.clip(y - (big_m @ y + c), low, high) - y
        dy, norm = solver.rate(step, y)
        np.testing.assert_allclose(dy, gamma * (np.eye(n + m) + big_m.T) @ e, atol=1e-13)
        assert norm == pytest.approx(np.linalg.norm(e), rel=1e-13)
    reference = bounded_solution(step)
    dy, norm = solver.rate(step, np.concatenate([reference.x, -reference.lam]))
    assert norm < 1e-13 and np.abs(dy).max() < 1e-12


# -- the contract ------------------------------------------------------------------------

NEURAL = {"activation": "power-sigmoid", "xi": 1.0, "p": 1, "integrator": "euler"}
NEURAL |= {"substeps": 1, "hold": "first-order"}
DEFAULTS = {
    "lvi-pdnn": {"gamma": 1e5, "dual_bound": 1e8, "integrator": "euler", "substeps": 150}
    | {"hold": "first-order"},
    "z-rnn-ncp": {"nu1": 500.0, **NEURAL, "eps": 1e-8},
    "ie-rnn-ncp": {"nu1": 500.0, "nu2": 2500.0, **NEURAL, "integral": "running", "eps": 1e-8},
}
#: Parameters other than the defaults, each valid.
CUSTOM = {
    "lvi-pdnn": {"gamma": 2e3, "dual_bound": 50.0, "integrator": "rk4", "substeps": 7}
    | {"hold": "zero-order"},
    "z-rnn-ncp": {"nu1": 30.0, "activation": "sinh", "xi": 2.0, "substeps": 3, "eps": 1e-4},
    "ie-rnn-ncp": {"nu1": 30.0, "nu2": 90.0, "integral": "e-times-t", "eps": 0.5},
}


@pytest.mark.parametrize("name", BOUNDED_NEURAL)
def test_params_report_every_parameter(name):
    row = solvers.info(name)[0]
    assert (row.kind, row.bounds, row.available) == ("neural", True, True)
    assert solvers.load(name).params() == DEFAULTS[name]
    custom = solvers.load(name, **CUSTOM[name]).params()
    assert custom == DEFAULTS[name] | CUSTOM[name]
    assert solvers.load(name, **custom).params() == custom


BAD = [
    ("lvi-pdnn", {"gamma": 0.0}, "gamma must be a number > 0, got 0.0"),
    ("lvi-pdnn", {"gamma": -1e3}, "gamma must be a number > 0, got -1000.0"),
    ("lvi-pdnn", {"gamma": float("inf")}, "gamma must be a number > 0, got inf"),
    ("lvi-pdnn", {"gamma": True}, "gamma must be a number, got bool True"),  # its declared type
    ("lvi-pdnn", {"dual_bound": 0.0}, "dual_bound must be a number > 0, got 0.0"),
    ("lvi-pdnn", {"substeps": 0}, "substeps must be an integer >= 1, got 0"),
    ("z-rnn-ncp", {"nu1": -1.0}, "nu1 must be a number > 0, got -1.0"),
    ("ie-rnn-ncp", {"nu2": 0.0}, "nu2 must be a number > 0, got 0.0"),
    ("ie-rnn-ncp", {"integral": "trapezoid"}, "unknown integral 'trapezoid'"),
    *[
        (name, {"eps": eps}, f"eps must be a number in (0, 1), got {eps!r}")
        for name in NCP
        for eps in (0.0, 1.0, -1e-8, 2.0)
    ],
    *[(name, {"eps": "1e-8"}, "eps must be a number, got str '1e-8'") for name in NCP],
    *[
        (name, {"integrator": "ode45"}, "unknown integrator 'ode45'; valid integrators: euler, rk4")
        for name in BOUNDED_NEURAL
    ],
    *[
        (name, {"hold": "cubic"}, "unknown hold 'cubic'; valid holds: first-order, zero-order")
        for name in BOUNDED_NEURAL
    ],
]


@pytest.mark.parametrize(("name", "params", "message"), BAD)
def test_bad_parameters_name_what_is_wrong(name, params, message):
    with pytest.raises(ConfigError) as caught:
        solvers.load(name, **params)
    assert str(caught.value).startswith(f"solver {name!r}: {message}")


@pytest.mark.parametrize(("name", "other"), [("lvi-pdnn", "eps"), ("z-rnn-ncp", "gamma")])
def test_another_solvers_parameter_is_refused(name, other):
    with pytest.raises(ConfigError, match=f"unknown parameter {other!r}.*valid parameters: "):
        solvers.load(name, **{other: 1e-3})


def test_an_unstable_lvi_integration_is_refused_at_the_first_step():
    """gamma = 1e4 with one Euler substep: |1 - (h / substeps) gamma lambda| reaches about
    103 over the eigenvalues of (I + M') M, so the first step is "diverged" with the
    amplification in its message, before any state is handed out, and so is every later
    one; never an exception."""
    step = static_step()
    solver = solvers.load("lvi-pdnn", gamma=1e4, substeps=1)
    solver.reset(step)
    results = [solver.solve(step, H).checked(step) for _ in range(3)]
    assert [result.status for result in results] == ["diverged"] * 3
    assert {result.message for result in results} == {results[0].message}
    message = results[0].message
    assert message.startswith("lvi-pdnn diverged at t=0.5 s: explicit Euler unstable: max |R(")
    assert message.endswith("use more substeps or a smaller gamma")
    worst = float(message.split("= ")[1].split(" ")[0])
    assert worst > 50
    assert np.all(np.isnan(results[0].x))


def test_a_stable_lvi_integration_is_not_refused():
    step = static_step()
    solver = solvers.load("lvi-pdnn", gamma=1e4, substeps=200)
    solver.reset(step)
    assert solver.solve(step, H).ok


@pytest.mark.parametrize("name", NCP)
def test_an_unstable_ncp_integration_is_refused_at_the_first_step(name):
    """As the Z-RNN: h nu1 phi'(0) = 5 >= 2 is refused before any state is handed out."""
    step = static_step()
    solver = solvers.load(name, activation="linear", nu1=5000.0)
    solver.reset(step)
    results = [solver.solve(step, H).checked(step) for _ in range(3)]
    assert [result.status for result in results] == ["diverged"] * 3
    assert results[0].message == (
        f"{name} diverged at t=0.5 s: explicit Euler unstable, h nu1 phi'(0) = 5 >= 2 "
        "(use a shorter period, more substeps or rk4)"
    )


@pytest.mark.parametrize("name", NCP)
def test_a_singular_de_dy_is_a_failure_with_its_time(name):
    """J with a zero row makes G = dE/dY singular: status "failed", not an exception."""
    step = random_step(np.random.default_rng(1), 6, 3, rank=2, rates=False)
    step = with_bounds(step, np.full(6, -1.0), np.full(6, 1.0))
    solver = solvers.load(name)
    solver.reset(step)
    result = solver.solve(step, H).checked(step)
    assert result.status == "failed"
    assert result.message.startswith(f"{name} at t=0.5 s: dE/dY singular (")


#: Parameters under which each solver is stable on the static step (lvi-pdnn's defaults,
#: tuned for Q = I, are not: (h / substeps) gamma lambda_max = 6.9 there).
STABLE = {"lvi-pdnn": {"gamma": 1e3, "substeps": 20}, "z-rnn-ncp": {}, "ie-rnn-ncp": {}}


@pytest.mark.parametrize("name", BOUNDED_NEURAL)
def test_y0_exact_starts_at_the_reference(name):
    """y0="exact": the first output is the bounded reference (x, lam and, for the NCP
    solvers, mu, bit for bit); the next stays within the eps shift of it (1e-6, the
    equilibrium test's bound at eps = 1e-8 being 1.3e-7) for the NCP solvers, at it
    for lvi-pdnn (1e-12: the reference is its equilibrium)."""
    step = static_step()
    reference = bounded_solution(step)
    solver = solvers.load(name, **STABLE[name])
    solver.reset(step, y0="exact")
    first, second = (solver.solve(step, H).checked(step) for _ in range(2))
    np.testing.assert_array_equal(first.x, reference.x)
    np.testing.assert_array_equal(first.lam, reference.lam)
    if name == "lvi-pdnn":
        assert first.mu is None
        np.testing.assert_allclose(second.x, reference.x, rtol=0, atol=1e-12)
    else:
        np.testing.assert_array_equal(first.mu, reference.mu)
        np.testing.assert_allclose(second.x, reference.x, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", BOUNDED_NEURAL)
def test_y0_as_a_vector_and_bad_starts(name):
    step = static_step()
    n, m = step.n, step.m
    size = n + m if name == "lvi-pdnn" else 3 * n + m
    solver = solvers.load(name, **STABLE[name])
    assert solver.state is None
    y0 = np.linspace(-0.5, 0.5, size)
    solver.reset(step, y0=y0)
    state = solver.state
    state[:] = 0.0  # a copy: the solver's state is not changed through it
    np.testing.assert_array_equal(solver.solve(step, H).x, y0[:n])
    for bad in ("zeros", np.zeros(size + 1), np.full(size, np.nan)):
        with pytest.raises(ConfigError, match=f"solver '{name}': y0 must be"):
            solver.reset(step, y0=bad)


@pytest.mark.parametrize("name", BOUNDED_NEURAL)
def test_solve_before_reset_is_a_failure_not_a_crash(name):
    result = solvers.load(name).solve(static_step(), H)
    assert (result.status, result.message) == (
        "failed",
        f"{name}: reset() was not called before solve()",
    )
