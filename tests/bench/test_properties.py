"""Property-based checks (hypothesis): random matrix documents and random command lines
give a clean result or a one-line error, never a traceback."""

from __future__ import annotations

import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench import matrix
from bench.cli import main
from problems.errors import ConfigError

KEYS = ["name", "settings", "scenarios", "solvers", "period", "duration", "record_every", "seed", "scheme",
        "robot", "path", "noises", "modes", "gains", "q0", "kind", "scale", "channel", "params", "label", "y0",
        "extra", "step_timeout", "cell_timeout", "kappa", "mu", "nu1", "perod", "wat"]  # fmt: skip
WORDS = ["repetitive-motion", "hybrid-torque", "jaco2", "jaco2-exp2", "starfish", "butterfly", "harmonic",
         "none", "rate", "value", "lockstep", "closed-loop", "exact", "ie-rnn", "osqp", "nope", ""]  # fmt: skip
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 10), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(WORDS),
)  # fmt: skip
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=5)
    ),
    max_leaves=12,
)
documents = st.dictionaries(st.sampled_from(KEYS), values, max_size=6)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_random_matrix_documents_parse_or_fail_cleanly(document):
    try:
        parsed = matrix.parse(document, "random.toml")
    except ConfigError as exc:
        assert str(exc).strip()
        assert all(line.startswith("random.toml: ") for line in str(exc).splitlines())
    else:
        assert parsed.cells


TOKENS = ["run", "show", "report", "list", "validate", "quick", "paper", "missing.toml", "--solvers", "exact",
          "bogus", "--modes", "lockstep", "open-loop", "--schemes", "hybrid-torque", "--noises", "harmonic",
          "--jobs", "0", "1", "--period", "-1", "0.001", "--duration", "0.003", "abc", "--resume",
          "--overwrite", "--executor", "serial", "threads", "--scheduler", "tcp://x", "robots", "--version",
          "--out"]  # fmt: skip


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])  # fmt: skip
@given(st.sampled_from(["run", "run", "run", "show", "report", "list", "validate"]),
       st.sampled_from(["quick", "paper", "missing.toml", "robots", "--version"]),
       st.lists(st.sampled_from(TOKENS), max_size=6))  # fmt: skip
def test_random_command_lines_never_give_a_traceback(capsys, command, first, tokens):
    with tempfile.TemporaryDirectory() as scratch:
        argv = [command, first, *tokens]
        if argv and argv[0] == "run":  # keep runs tiny, in process and away from results/
            argv += ["--out", f"{scratch}/out", "--executor", "serial", "--duration", "0.003", "--no-report",
                     "--quiet", "--solvers", "exact"]  # fmt: skip
        if argv and argv[0] in ("show", "report", "validate"):
            argv.append(f"{scratch}/none")
        try:
            main(argv)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 0
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    assert code in (0, 1, 2, 130), (argv, code, out.err)
    if code == 2:
        assert out.err.strip(), argv


@pytest.mark.parametrize(
    "args", [["run", "quick", "--jobs", "x"], ["frobnicate"], ["run", "--bogus"]]
)
def test_usage_errors_are_one_line(capsys, args):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("ndqp: error:") and "Traceback" not in err
