"""The compiled solver steps (solvers.compiled) against the reference solvers, side by
side over smoothly varying random tasks and JACO2 rollouts: the same Y to roundoff, the
same statuses and the same messages."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

import solvers
from bench.interrupts import reset_failure
from problems.step import QPStep
from solvers import compiled
from solvers.base import Solver
from tests.builders import rollout_steps, scheme_for

H = 1e-3
STATUS = {compiled.OK: "ok", compiled.DIVERGED: "diverged", compiled.FAILED: "failed"}
ARRAYS = ("Q", "p", "J", "b", "dQ", "dp", "dJ", "db")


def smooth_steps(seed: int, count: int = 200, h: float = H, n: int = 6, m: int = 3, **fixed):
    """``count`` steps t = k h of a random task whose data vary as a0 + sin(w t) a1, with
    their analytic rates; ``fixed``: arrays (e.g. J) held constant instead."""
    rng = np.random.default_rng(seed)
    root, shake = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    u, _, vt = np.linalg.svd(rng.standard_normal((m, n)), full_matrices=False)
    base = {
        "Q": root @ root.T / n + np.eye(n), "p": rng.standard_normal(n),
        "J": (u * rng.uniform(0.5, 2.0, m)) @ vt, "b": rng.standard_normal(m),
    }  # fmt: skip
    wobble = {"Q": 0.15 * (shake + shake.T), "p": rng.standard_normal(n)}
    wobble |= {"J": 0.2 * rng.standard_normal((m, n)), "b": rng.standard_normal(m)}
    omega = 2 * np.pi * rng.uniform(0.5, 2.0)
    steps = []
    for k in range(count):
        t = k * h
        values = {key: base[key] + np.sin(omega * t) * wobble[key] for key in base}
        rates = {"d" + key: omega * np.cos(omega * t) * wobble[key] for key in base}
        for key, value in fixed.items():
            values[key], rates["d" + key] = np.array(value, float), np.zeros_like(value, float)
        steps.append(QPStep(t=t, **values, **rates))
    return steps


def arrays(step: QPStep) -> list[np.ndarray]:
    """The step's arrays as writable copies (the engine's buffers are writable: one
    compiled specialisation for both)."""
    return [np.array(getattr(step, name)) for name in ARRAYS]


class Kernel:
    """A solver's compiled step with its buffers, driven like the reference solver."""

    def __init__(self, solver: Solver, n: int, m: int, info_length: int | None = None):
        self.name, step = solver.name, solver.compiled_step()
        assert step is not None
        self.code, self.params = step
        self.state = np.zeros(compiled.state_size(self.code, n, m))
        self.work = np.zeros(compiled.work_size(self.code, n, m))
        size = compiled.info_size(self.code, n, m) if info_length is None else info_length
        self.info = np.zeros(size)
        self.x, self.lam = np.zeros(n), np.zeros(m)

    def message(self, status: int, t: float) -> str:
        reason = int(self.info[0])
        return compiled.message(self.code, status, reason, t, self.info, self.params, self.name)

    def reset(self, step: QPStep, y0_mode: int = 0, y0=None) -> tuple[int, str]:
        y0 = np.zeros(step.n + step.m) if y0 is None else np.asarray(y0, float)
        status = compiled.reset(
            self.code, self.params, *arrays(step)[:4], y0_mode, y0, self.state, self.work,
            self.info,
        )  # fmt: skip
        return status, (self.message(status, step.t) if status else "")

    def solve(self, step: QPStep, h: float) -> tuple[str, np.ndarray, str]:
        status = compiled.step(
            self.code, self.params, *arrays(step), step.t, h, self.state, self.work, self.x,
            self.lam, self.info,
        )  # fmt: skip
        text = self.message(status, step.t) if status else ""
        return STATUS[status], np.concatenate([self.x, self.lam]), text


def side_by_side(name: str, steps: list[QPStep], h: float = H, y0=None, **params) -> list:
    """Run the reference solver and its compiled step over ``steps``; assert the same
    statuses and messages and Y within 1e-12 relative to max(1, |Y|); return the
    statuses."""
    reference = solvers.load(name, **params)
    kernel = Kernel(reference, steps[0].n, steps[0].m)
    reference.reset(steps[0], y0=y0)
    mode = 2 if isinstance(y0, np.ndarray) else {None: 0, "exact": 1}[y0]
    assert kernel.reset(steps[0], mode, None if mode < 2 else y0) == (compiled.OK, "")
    statuses = []
    for step in steps:
        result = reference.solve(step, h)
        status, y, text = kernel.solve(step, h)
        assert (status, text) == (result.status, result.message), f"t = {step.t}"
        if result.ok:
            expected = np.concatenate([result.x, result.lam])
            scale = max(1.0, np.abs(expected).max())
            assert np.abs(y - expected).max() <= 1e-12 * scale, f"t = {step.t}"
            assert result.iterations == getattr(reference, "substeps", None)
        else:
            assert np.isnan(y).all()
        statuses.append(status)
    return statuses


NEURAL = [
    ("z-rnn", {}),
    ("ie-rnn", {"integral": "running"}),
    ("ie-rnn", {"integral": "e-times-t"}),
    ("vp-ie-rnn", {}),
]
INTEGRATION = [
    {"integrator": integrator, "substeps": substeps, "hold": hold}
    for integrator, substeps, hold in itertools.product(
        ("euler", "rk4"), (1, 3), ("first-order", "zero-order")
    )
]


@pytest.mark.parametrize(("name", "params"), NEURAL)
@pytest.mark.parametrize("integration", INTEGRATION, ids=lambda p: "-".join(map(str, p.values())))
def test_neural_steps_agree_with_the_reference(name, params, integration):
    statuses = side_by_side(name, smooth_steps(1), **params, **integration)
    assert set(statuses) == {"ok"}


ACTIVATIONS = {
    "linear": {},
    "power-sigmoid": {"xi": 3.0, "p": 3, "nu1": 50.0},
    "sinh": {"xi": 1.0, "nu1": 50.0},
    "power": {"p": 3, "nu1": 50.0},
}


@pytest.mark.parametrize("activation", ACTIVATIONS)
@pytest.mark.parametrize("name", ["z-rnn", "ie-rnn"])
def test_every_activation_agrees(name, activation):
    # Y = 0 at the start: |E| > 1 at first, so power-sigmoid's outer branch runs too
    statuses = side_by_side(name, smooth_steps(2), activation=activation, **ACTIVATIONS[activation])
    assert set(statuses) == {"ok"}


@pytest.mark.parametrize(("n", "m"), [(6, 3), (4, 2), (7, 3)])
def test_other_sizes_and_starts_agree(n, m):
    """The unrolled 6-joint size and the general code; Y(0) exact and a given vector."""
    steps = smooth_steps(3, 60, n=n, m=m)
    side_by_side("ie-rnn", steps, y0="exact")
    side_by_side("z-rnn", steps, y0=np.linspace(-1.0, 1.0, n + m), integrator="rk4")
    side_by_side("exact", steps)


@pytest.mark.parametrize(
    ("scheme", "robot", "path"),
    [("repetitive-motion", "jaco2", "starfish"), ("hybrid-torque", "jaco2-exp2", "butterfly")],
)
def test_jaco2_tasks_agree(scheme, robot, path):
    steps = rollout_steps(scheme_for(scheme, robot, path), 200, t0=0.0)
    side_by_side("ie-rnn", steps)
    side_by_side("vp-ie-rnn", steps, integrator="rk4")
    side_by_side("exact", steps)


def test_exact_agrees_on_smooth_data():
    assert set(side_by_side("exact", smooth_steps(4))) == {"ok"}


@pytest.mark.parametrize(
    ("name", "params", "h"),
    [
        ("z-rnn", {"activation": "linear", "nu1": 5000.0}, H),  # Euler: 5 >= 2
        ("ie-rnn", {"nu1": 2700.0, "integrator": "rk4"}, H),  # RK4: 2.92 >= 2.785
        ("vp-ie-rnn", {"nu1": 100.0}, 0.01),  # the growing gain: unstable from t = 0.86 s
    ],
)
def test_an_unstable_period_is_the_same_divergence(name, params, h):
    statuses = side_by_side(name, smooth_steps(5, h=h), h=h, **params)
    stable = statuses.count("ok")
    assert statuses == ["ok"] * stable + ["diverged"] * (200 - stable)
    assert stable == (84 if h == 0.01 else 0)  # 1e-2 * 100 (t + 1e-2 + 1) * 1.082 >= 2


def test_the_divergence_bound_and_the_halted_state():
    statuses = side_by_side("ie-rnn", smooth_steps(6, 20), divergence_bound=1e-3)
    assert statuses == ["diverged"] * 20  # ||E|| of Y = 0 at t = 0, then repeated


def test_a_non_finite_state_fails_the_next_step():
    """Y(0) = 1e304: ||E|| overflows to inf (not past an infinite bound), and so does the
    solve of A dY = -nu1 E - dA Y (A^-1 ~ 1e6 with Q = 1e-6 I), not its right-hand side;
    the output Y(0) is still valid, the next step reports the divergence."""
    steps = smooth_steps(7, 5, Q=1e-6 * np.eye(6))
    params = {"activation": "linear", "divergence_bound": np.inf}
    statuses = side_by_side("z-rnn", steps, y0=np.full(9, 1e304), **params)
    assert statuses == ["ok"] + ["diverged"] * 4


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_a_non_finite_rate_fails_like_linalg(integrator):
    """sinh(1000 E) overflows: np.linalg.solve refuses the right-hand side (LinAlgError),
    the state is kept, and every step fails again."""
    params = {"activation": "sinh", "xi": 1000.0, "nu1": 1e-3, "integrator": integrator}
    assert side_by_side("ie-rnn", smooth_steps(7, 5), **params) == ["failed"] * 5


def test_a_singular_kkt_matrix_fails_like_linalg():
    """Variable 0 in neither the cost nor the constraints: A has a zero row, for the
    neural solvers (LinAlgError) and the exact solve (SingularStepError)."""
    q_mat, j_mat = np.diag([0.0, 1, 2, 3, 4, 5]), np.eye(3, 6, 1)
    steps = smooth_steps(8, 5, Q=q_mat, J=j_mat)
    assert side_by_side("ie-rnn", steps) == ["failed"] * 5
    assert side_by_side("exact", steps) == ["failed"] * 5
    solver = solvers.load("ie-rnn")  # started at the exact solution: reset raises
    expected = reset_failure(solver, steps[0], "exact").message
    assert Kernel(solver, 6, 3).reset(steps[0], 1) == (compiled.SINGULAR, expected)


@pytest.mark.parametrize("case", ["indefinite", "asymmetric"])
def test_a_q_the_schur_complement_cannot_take(case):
    """Q indefinite (positive definite on the null space of J only) or not exactly
    symmetric (the reference reads all of it): LAPACK's solve, as the reference calls it."""
    if case == "indefinite":
        q_mat, j_mat = np.diag([-1.0, 1, 2, 3, 4, 5]), np.eye(3, 6) + 0.1
    else:
        q_mat, j_mat = np.eye(6) + 1e-12 * np.tri(6, 6, -1), smooth_steps(17, 1)[0].J
    steps = smooth_steps(17, 50, Q=q_mat, J=j_mat)
    assert set(side_by_side("ie-rnn", steps, integrator="rk4")) == {"ok"}
    assert set(side_by_side("exact", steps)) == {"ok"}


@pytest.mark.parametrize("defect", ["zero row", "repeated row", "near"])
def test_rank_deficient_j(defect):
    """The reference's rank verdict and message (singular values included) in every
    case, decided by the reference where the certificate cannot."""
    j_mat = smooth_steps(9, 1)[0].J.copy()
    if defect == "zero row":
        j_mat[2] = 0.0
    elif defect == "repeated row":
        j_mat[2] = j_mat[0]
    else:  # sigma_min ~ 1e-9: full rank for the reference, not certified here
        j_mat[2] = j_mat[0] + 1e-9 * j_mat[1]
    steps = smooth_steps(9, 3, J=j_mat)
    reference, kernel = solvers.load("exact"), Kernel(solvers.load("exact"), 6, 3)
    for step in steps:
        result, (status, _, text) = reference.solve(step, H), kernel.solve(step, H)
        assert (status, text) == (result.status, result.message)
        # where the reference solves (J J''s eigenvalue ~ roundoff, not <= 1e-20), cond(A)
        # ~ 1e16: its Y and the compiled one are both roundoff, not compared
    if defect == "zero row":
        assert result.message.startswith("SingularStepError: t=0.002 s: J is rank deficient")
    # a neural solver started at the exact solution of such a step: the harness's message
    solver = solvers.load("ie-rnn")
    expected = reset_failure(solver, steps[0], "exact")
    status, text = Kernel(solver, 6, 3).reset(steps[0], 1)
    assert (expected is None) == (status == compiled.OK)
    if expected is not None:
        assert (status, text) == (compiled.SINGULAR, expected.message)


def test_the_rank_certificate_agrees_with_the_reference():
    """J with sigma_min / sigma_max from 1 down to 1e-13 (the reference's threshold is
    1e-10): the same verdict, certified or referred to the reference."""
    rng = np.random.default_rng(15)
    kernel, reference = Kernel(solvers.load("exact"), 6, 3), solvers.load("exact")
    verdicts = set()
    for exponent in np.linspace(0.0, 13.0, 27):
        u, _, vt = np.linalg.svd(rng.standard_normal((3, 6)), full_matrices=False)
        j_mat = (u * [2.0, 1.0, 10.0**-exponent]) @ vt
        step = smooth_steps(16, 1, J=j_mat)[0]
        result, (status, y, text) = reference.solve(step, H), kernel.solve(step, H)
        assert (status, text) == (result.status, result.message), exponent
        if result.ok and exponent <= 1.5:  # cond(A) ~ 1 / sigma_min^2: roundoff grows
            expected = np.concatenate([result.x, result.lam])
            np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        verdicts.add(result.status)
    assert verdicts == {"ok", "failed"}


def test_bad_y0_and_a_missing_reset():
    step = smooth_steps(10, 1)[0]
    solver = solvers.load("z-rnn")
    expected = reset_failure(solver, step, np.full(9, np.nan)).message
    assert Kernel(solver, 6, 3).reset(step, 2, np.full(9, np.nan)) == (compiled.FAILED, expected)
    fresh = solvers.load("z-rnn")
    status, _, text = Kernel(fresh, 6, 3).solve(step, H)
    assert (status, text) == ("failed", fresh.solve(step, H).message)


def test_a_short_info_still_names_the_failure():
    """info of length 2 (reason, value): the message takes the step's t."""
    solver = solvers.load("z-rnn", activation="linear", nu1=5000.0)
    kernel = Kernel(solver, 6, 3, info_length=2)
    step = smooth_steps(11, 1)[0]
    kernel.reset(step)
    solver.reset(step)
    assert kernel.solve(step, H)[2] == solver.solve(step, H).message


def test_condition_number_and_exact_solve():
    rng = np.random.default_rng(12)
    cases = [step.J for step in smooth_steps(13, 20)]
    cases += [np.eye(3, 6), np.diag([1.0, 1.0, 1e-3]) @ np.eye(3, 6), np.zeros((3, 6))]
    cases += [rng.standard_normal((3, 7)), rng.standard_normal((2, 5))]
    for j_mat in cases:
        singular = QPStep(
            t=0.0, Q=np.eye(j_mat.shape[1]), p=np.ones(j_mat.shape[1]), J=j_mat,
            b=np.ones(j_mat.shape[0]), dQ=np.zeros((j_mat.shape[1],) * 2),
            dp=np.zeros(j_mat.shape[1]), dJ=np.zeros(j_mat.shape), db=np.zeros(j_mat.shape[0]),
        )  # fmt: skip
        expected = singular.condition_j()
        got = compiled.condition_number(np.array(j_mat))
        assert got == pytest.approx(expected, rel=1e-9) or (np.isinf(got) and np.isinf(expected))
    step = smooth_steps(14, 1)[0]
    x, lam = np.zeros(6), np.zeros(3)
    work = np.zeros(compiled.work_size(compiled.EXACT, 6, 3))
    params = solvers.load("exact").compiled_step().params
    assert compiled.exact_solve(params, *arrays(step)[:4], work, x, lam) == compiled.OK
    np.testing.assert_allclose(np.concatenate([x, lam]), np.concatenate(step.exact()), atol=1e-13)


def test_which_solvers_have_a_compiled_step():
    assert solvers.load("ie-rnn").compiled_step().params.size == len(compiled.NEURAL_PARAMS)
    np.testing.assert_array_equal(solvers.load("exact").compiled_step().params, [1e-10])
    for name in ("z-rnn-ncp", "ie-rnn-ncp", "lvi-pdnn", "lvi94", "osqp"):
        if name in solvers.available():
            assert solvers.load(name).compiled_step() is None, name

    class Own(type(solvers.load("exact"))):
        def _solve(self, step, h, prepared):
            return None

    assert Own().compiled_step() is None
    tuned = dataclasses.replace(solvers.load("z-rnn"), divergence_bound=5.0)
    assert tuned.compiled_step().params[-2] == 5.0
