"""The micro figures: one call of the suite's code against a hand-written baseline.

* posing a step with its rate noise, as the closed loop does / the bare Pinocchio calls
  it needs (both schemes),
* one neural step (Euler, power-sigmoid) / one numpy 9x9 solve (Z-RNN, IE-RNN),
* on bounded steps whose bounds bind: the LVI network's step / a Z-RNN step (both at one
  Euler substep; and, reported, at the limits matrix's 150 substeps), and each NCP
  network's step / one numpy solve of its (3n + m)-square system (21x21),
* each warm adapter (prepare + solve) / the same solver's native update + solve, on
  equality-only steps and on bounded steps whose bounds bind,
* the reference solve of a bounded step whose bounds bind / the exact solve of the same
  step without its bounds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

import solvers
from bench.assembly import Problem, pose
from bench.perf import baselines
from bench.perf.timing import Figure, interleaved
from bench.perf.workload import cycling, fresh_steps, problem
from problems import noise, schemes
from problems.step import QPStep
from solvers.base import Solver

#: figure key -> scheme posed.
POSE = {"pose-repetitive-motion": "repetitive-motion", "pose-hybrid-torque": "hybrid-torque"}
#: figure key -> neural solver stepped.
NEURAL = {"step-z-rnn": "z-rnn", "step-ie-rnn": "ie-rnn"}
#: The limits matrix's lvi-pdnn parameters (bench/matrices/limits.toml; the solver's
#: defaults): gamma h / substeps = 0.67 at h = 1 ms.
LVI_MATRIX = {"gamma": 1e5, "substeps": 150, "hold": "first-order"}
#: lvi-pdnn at one Euler substep, gamma scaled with the substeps so that the product
#: gamma h / substeps (explicit Euler is stable while it is below 2 / lambda_max) is the
#: matrix's 0.67. The compiled step's cost does not depend on gamma, but at gamma = 1e5
#: one substep diverges within three steps, and the figure would time the failure path.
LVI_ONE_SUBSTEP = {
    "gamma": LVI_MATRIX["gamma"] / LVI_MATRIX["substeps"],
    "substeps": 1,
    "hold": "first-order",
}
#: figure key -> lvi-pdnn's parameters, each stepped against z-rnn (default: one Euler
#: substep) on the same bounded steps whose bounds bind.
LVI = {"step-lvi-pdnn": LVI_ONE_SUBSTEP, "step-lvi-pdnn-matrix": LVI_MATRIX}
#: figure key -> NCP solver stepped (default parameters: one Euler substep) against one
#: numpy solve of its (3n + m)-square system (baselines.numpy_ncp_solve).
NCP = {"step-z-rnn-ncp": "z-rnn-ncp", "step-ie-rnn-ncp": "ie-rnn-ncp"}
#: figure key -> warm adapter (its native loop is baselines.NATIVE[name]).
ADAPTER = {"adapter-osqp": "osqp", "adapter-proxqp": "proxqp", "adapter-clarabel": "clarabel"}
#: figure key -> warm adapter timed on bounded steps whose bounds bind (its native loop
#: is baselines.NATIVE_BOUNDED[name]).
ADAPTER_BOUNDED = {
    "adapter-bounded-osqp": "osqp",
    "adapter-bounded-proxqp": "proxqp",
    "adapter-bounded-clarabel": "clarabel",
}
#: The angle-range scale of the JACO2 whose binding steps those adapters, and the
#: bound-respecting neural solvers (LVI, NCP), solve.
ADAPTER_BOUNDED_SCALE = 0.62
#: figure key -> the angle-range scale of the JACO2 whose bounds are posed (they bind on
#: 28 % of the first experiment's steps at 0.62: see bench/matrices/limits.toml).
BOUNDED = {"bounded-reference": 0.62}
#: The keys of the figures this module makes, in order.
FIGURES = (*POSE, *NEURAL, *LVI, *NCP, *ADAPTER, *ADAPTER_BOUNDED, *BOUNDED)


def _solving(solver, steps: list[QPStep]) -> Callable[[], None]:
    """One harness step per call: prepare and solve the next of ``steps``."""
    next_step = cycling(steps)

    def call():
        step = next_step()
        solver.solve(step, 1e-3, solver.prepare(step))

    return call


def posing(scheme_name: str) -> tuple[Callable[[], object], Callable[[], None]]:
    """(pose + noise, bare Pinocchio calls) of one closed-loop step of ``scheme_name``:
    :func:`bench.assembly.pose` as the closed loop calls it, the clean step posed at
    (q, dq, ddq) and the first experiment's rate noise (harmonic x1.5), pre-sampled for
    the cell as the loop's is, added; and the Pinocchio calls that step needs."""
    robot, scheme = problem(scheme_name)
    q, dq, ddq = robot.q0 + 0.1, np.full(robot.n, 0.1), np.full(robot.n, 0.2)
    harmonic = noise.load("harmonic", scale=1.5, channel="rate")
    posed = Problem(robot, scheme, harmonic, robot.q0.copy())
    delta = harmonic.samples(np.arange(2001) * 1e-3, scheme.n + scheme.m)[1000]  # t = 1 s

    def call():
        return pose(posed, 1.0, q, dq, ddq, delta)

    return call, baselines.bare_pinocchio(scheme_name, robot, q, dq, ddq)


def pose_figures() -> list[Figure]:
    out = []
    for key, scheme_name in POSE.items():
        call, bare = posing(scheme_name)
        times = interleaved({"pose": call, "bare": bare})
        out.append(Figure(key, times["pose"], times["bare"]))
    return out


def neural_figures() -> list[Figure]:
    """The solve of a noisy step alone: the compiled step reads the step's arrays, not
    its KKT cache, so a step seen before costs what a new one does."""
    harmonic = noise.load("harmonic", channel="rate")
    noisy = [harmonic.apply(s) for s in fresh_steps()]
    out = []
    for key, name in NEURAL.items():
        solver = solvers.load(name)
        solver.reset(noisy[0])
        times = interleaved(
            {"neural": _solving(solver, noisy), "solve": baselines.numpy_solve(noisy[0])}
        )
        out.append(Figure(key, times["neural"], times["solve"]))
    return out


def _noisy_binding_steps() -> list[QPStep]:
    """The binding steps of the bounded adapters' figures with the neural figures' noise
    (harmonic, on the rate channel), as :func:`neural_figures` times."""
    harmonic = noise.load("harmonic", channel="rate")
    return [harmonic.apply(s) for s in _binding_steps(ADAPTER_BOUNDED_SCALE)[0]]


def _stepped(name: str, steps: list[QPStep], **params) -> tuple[Solver, Callable[[], None]]:
    """A neural solver ``name`` reset on the first of ``steps``, and its timed call."""
    solver = solvers.load(name, **params)
    solver.reset(steps[0])
    return solver, _solving(solver, steps)


def _still_ok(timed: dict[str, Solver], steps: list[QPStep]) -> None:
    """RuntimeError if a solver stopped stepping while timed (a diverged network returns
    failures at once: its figure would time the failure path, not the step)."""
    step = steps[0]
    for key, solver in timed.items():
        result = solver.solve(step, 1e-3, solver.prepare(step))
        if not result.ok:
            raise RuntimeError(f"perf {key}: {solver.name} failed while timed: {result.message}")


def lvi_figures(rounds: int = 15, repeat: int = 200) -> list[Figure]:
    """lvi-pdnn against z-rnn on the same noisy bounded steps whose bounds bind, each
    prepared and solved through the Solver interface as :func:`neural_figures` times
    them, all interleaved in one run (one z-rnn time for both figures)."""
    steps = _noisy_binding_steps()
    stepped = {key: _stepped("lvi-pdnn", steps, **params) for key, params in LVI.items()}
    stepped["z-rnn"] = _stepped("z-rnn", steps)
    times = interleaved({key: call for key, (_, call) in stepped.items()}, rounds, repeat)
    _still_ok({key: solver for key, (solver, _) in stepped.items()}, steps)
    return [Figure(key, times[key], times["z-rnn"]) for key in LVI]


def ncp_figures(rounds: int = 15, repeat: int = 200) -> list[Figure]:
    """Each NCP solver's step (default parameters) on noisy bounded steps whose bounds
    bind / one numpy solve of its (3n + m)-square system on the first of them."""
    steps = _noisy_binding_steps()
    out = []
    for key, name in NCP.items():
        solver, call = _stepped(name, steps)
        solve = baselines.numpy_ncp_solve(steps[0], solver.eps)
        times = interleaved({"neural": call, "solve": solve}, rounds, repeat)
        _still_ok({key: solver}, steps)
        out.append(Figure(key, times["neural"], times["solve"]))
    return out


def _adapters(figures: dict[str, str], natives: dict, steps: list[QPStep]) -> list[Figure]:
    """Each figure's adapter (reset on the first step) against its native loop, both
    going round ``steps``."""
    out = []
    for key, name in figures.items():
        adapter = solvers.load(name)
        adapter.reset(steps[0])
        native = natives[name](steps)
        times = interleaved({"adapter": _solving(adapter, steps), "native": native}, repeat=100)
        out.append(Figure(key, times["adapter"], times["native"]))
    return out


def adapter_figures() -> list[Figure]:
    return _adapters(ADAPTER, baselines.NATIVE, fresh_steps(200))


def bounded_adapter_figures() -> list[Figure]:
    """The adapters on consecutive steps of a bounded rollout, each with a bound active
    (every variable bounded on both sides: the bound pattern never changes, so neither
    side sets its solver up again)."""
    binding = _binding_steps(ADAPTER_BOUNDED_SCALE)[0]
    return _adapters(ADAPTER_BOUNDED, baselines.NATIVE_BOUNDED, binding)


def _binding_steps(scale: float, count: int = 200) -> tuple[list[QPStep], list[QPStep]]:
    """Up to ``count`` steps of the first experiment's bounded rollout (8 s) whose
    reference solution lies on a bound, and the same steps posed without bounds."""
    robot, free = problem("repetitive-motion")
    limits = robot.limits.scaled(position=scale)
    bounded = schemes.load("repetitive-motion", robot, free.path, limits=limits)
    q, dq = robot.q0.copy(), np.zeros(robot.n)
    binding, unbounded = [], []
    for k in range(8001):
        if len(binding) == count:
            break
        step = bounded.pose(k * 1e-3, q, dq)
        x = step.exact()[0]
        if (np.isclose(x, step.lb) | np.isclose(x, step.ub)).any():
            binding.append(bounded.pose(k * 1e-3, q, dq))  # a new step: nothing cached
            unbounded.append(free.pose(k * 1e-3, q, dq))
        q, dq = bounded.advance(q, dq, x, 1e-3)
    return binding, unbounded


def bounded_figures() -> list[Figure]:
    out = []
    for key, scale in BOUNDED.items():
        binding, unbounded = _binding_steps(scale)
        next_bounded, next_free = cycling(binding), cycling(unbounded)
        # solve_exact: computed anew at every call, as the exact solver does
        times = interleaved(
            {"bounded": lambda n=next_bounded: n().solve_exact(),
             "free": lambda n=next_free: n().solve_exact()},
            repeat=50,
        )  # fmt: skip
        out.append(Figure(key, times["bounded"], times["free"]))
    return out


def micro_figures() -> list[Figure]:
    return (
        pose_figures()
        + neural_figures()
        + lvi_figures()
        + ncp_figures()
        + adapter_figures()
        + bounded_adapter_figures()
        + bounded_figures()
    )
