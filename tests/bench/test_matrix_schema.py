"""The matrix file's JSON Schema: shipped up to date, in step with the validator, and
what an editor checks (every shipped matrix passes, a misspelt key does not)."""

from __future__ import annotations

import json
import tomllib

import jsonschema
import pytest
from click.testing import CliRunner

from bench import matrix_file, matrix_schema
from bench.cli import cli
from bench.matrix import MATRIX_DIR, shipped_names

SHIPPED = MATRIX_DIR / "matrix.schema.json"


@pytest.fixture(scope="module")
def schema() -> dict:
    return json.loads(SHIPPED.read_text())


def test_the_shipped_schema_is_what_ndqp_schema_prints(schema):
    printed = CliRunner().invoke(cli, ["schema"])
    assert printed.exit_code == 0
    assert printed.output == SHIPPED.read_text(), (
        "regenerate it: ndqp schema > bench/matrices/matrix.schema.json"
    )


def _properties(schema: dict, name: str) -> set[str]:
    return set(schema["$defs"][name]["properties"])


def test_the_schema_has_the_validators_keys_at_every_level(schema):
    """The validator (bench.matrix_file) is the authority; the schema may not drift."""
    assert set(schema["properties"]) == matrix_file._TOP_KEYS
    assert _properties(schema, "Settings") == set(matrix_file.SETTINGS)
    assert _properties(schema, "Scenario") == matrix_file._SCENARIO_KEYS
    assert _properties(schema, "Solver") == matrix_file._SOLVER_KEYS
    assert _properties(schema, "Noise") == {"kind", "scale", "channel", "vector"}


@pytest.mark.parametrize("name", shipped_names())
def test_every_shipped_matrix_passes_the_schema(name, schema):
    path = MATRIX_DIR / f"{name}.toml"
    assert path.read_text().startswith("#:schema ./matrix.schema.json\n")
    document = tomllib.loads(path.read_text())
    jsonschema.validate(document, schema)
    matrix_schema.MatrixFile.model_validate(document)


def _quick() -> dict:
    return tomllib.loads((MATRIX_DIR / "quick.toml").read_text())


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda d: d["settings"].update(durration=1.0), "durration"),
        (lambda d: d["scenarios"][0].update(mode=["lockstep"]), "mode"),
        (lambda d: d["scenarios"][0].update(modes=["both-ways"]), "both-ways"),
        (lambda d: d["scenarios"][0].update(noises=[{"kind": "harmonik"}]), "harmonik"),
        (lambda d: d["solvers"][0].update(parms={}), "parms"),
        (lambda d: d["settings"].update(period=-1.0), "-1.0"),
    ],
    ids=["setting", "scenario-key", "mode", "noise-kind", "solver-key", "negative-period"],
)
def test_a_wrong_file_fails_the_schema(change, where, schema):
    document = _quick()
    change(document)
    with pytest.raises(jsonschema.ValidationError, match=where):
        jsonschema.validate(document, schema)


def test_sweeps_and_plugin_names_pass_the_schema(schema):
    """A list where a field may sweep, and a name no registry knows (a plugin's): the
    schema completes registered names but leaves the others to the validator."""
    document = _quick()
    document["scenarios"][0].update(robot=["jaco2", "panda"], seeds={"start": 2, "count": 3})
    document["scenarios"][0]["gains"] = {"kappa": [1.0, 6.0]}
    document["solvers"].append({"name": "my-plugin-solver", "params": {"nu1": [10, 100]}})
    jsonschema.validate(document, schema)
