"""A report never crashes, nor warns, on a valid run directory (issue 17).

Hypothesis draws small valid matrices: one or both schemes on their robot and path,
modes, noises on every channel, one to three solvers, optional names, seeds and joint
limits (whose first steps may be infeasible: cells that stop at step 1 have no median
x_err or solve time). Each is run serially for a few hundredths of a second of task and
reported; write_report must succeed with no RuntimeWarning (numpy's empty or all-NaN
reductions, divisions by zero) and no UserWarning (matplotlib's log axes with nothing
positive), and report.md must hold its headline and, for the main cells, the figures and
the appendix with one row per cell (of the first seed, with replicates). Derandomized
and with no example database, so that every launch (CI or not) draws the same examples.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench import matrix, report, run_matrix
from bench.report.document import first_seed_cells
from bench.validation import VALIDATION

#: scheme -> (robot, path, path size [m]): the shipped tasks, small enough to stay fast
TASKS = {
    "repetitive-motion": ("jaco2", "starfish", 0.01),
    "hybrid-torque": ("jaco2-exp2", "butterfly", 0.005),
}
SOLVERS = ("exact", "z-rnn", "ie-rnn", "osqp", "proxqp", "lvi94", "z-rnn-ncp")
NOISES = st.one_of(
    st.just({"kind": "none"}),
    st.builds(
        lambda kind, channel: {"kind": kind, "channel": channel},
        st.sampled_from(["harmonic", "constant", "random-gaussian"]),
        st.sampled_from(["rate", "value", "state"]),
    ),
)


@st.composite
def documents(draw) -> dict:
    """A matrix document (the dict ``bench.matrix.parse`` takes) of at most 48 cells."""
    scenarios = []
    for scheme in draw(
        st.lists(st.sampled_from(sorted(TASKS)), min_size=1, max_size=2, unique=True)
    ):
        robot, path, size = TASKS[scheme]
        scenario = {
            "scheme": scheme, "robot": robot, "path": path, "path_size": size,
            "modes": draw(st.lists(st.sampled_from(["closed-loop", "lockstep"]), min_size=1,
                                   max_size=2, unique=True)),
            "noises": draw(st.lists(NOISES, min_size=1, max_size=2,
                                    unique_by=lambda n: (n["kind"], n.get("channel")))),
        }  # fmt: skip
        name = draw(st.sampled_from([None, scheme[:2], f"{scheme[:2]}/named"]))
        if name is not None:
            scenario["name"] = name
        if draw(st.booleans()):
            scenario["seeds"] = 2
        if draw(st.booleans()):
            scenario["limits"] = {"position": 0.62}
        scenarios.append(scenario)
    solvers = draw(st.lists(st.sampled_from(SOLVERS), min_size=1, max_size=3, unique=True))
    duration = draw(st.sampled_from([0.02, 0.03, 0.05]))
    return {
        "name": "drawn",
        "settings": {"duration": duration, "record_every": 5, "warmup_steps": 0},
        "scenarios": scenarios,
        "solvers": [{"name": name} for name in solvers],
    }


@settings(max_examples=20, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
@given(document=documents(), validated=st.booleans())
def test_a_report_never_crashes_nor_warns(document, validated):
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = Path(tmp) / "run"
        run = run_matrix.run(matrix.parse(document), out, executor="serial", progress=None)
        if validated:  # a validation.json with no rows: the section's other branch
            (out / VALIDATION).write_text(json.dumps(
                {"synthetic_theory": [], "bounded_theory": [], "authors_code": [], "tolerance": 0.05}
            ))  # fmt: skip
        text = (out / report.write_report(out).name).read_text()
        assert (out / "report.html").stat().st_size > 0
    shown = [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught
             if issubclass(w.category, RuntimeWarning | UserWarning)]  # fmt: skip
    assert shown == []
    assert "## Headline" in text and "## Known limitations" in text
    assert set(run.summary["role"]) == {"main"}
    assert "## Figures" in text and "## Ranking across scenarios" in text
    appendix = text.split("\n## Appendix: results per scheme, mode and noise\n")[1]
    labels = tuple(f"| {label} " for label in run.summary["solver"].unique())
    # one row per cell; with replicates, per cell of the first seed (the statistics pool all)
    first = first_seed_cells(run.summary)
    cells = len(run.summary) if first is None else len(first)
    assert sum(line.startswith(labels) for line in appendix.splitlines()) == cells
