"""Tests of the spec file: loading, validation, the frozen description and the JSON Schema.

Bad specs are built by mutating the parsed bench spec (``specs/bench_sea.yaml``) at a field path,
or, where the YAML layer itself is under test, by editing its text. Every refusal is one
parametrised case that checks the field path and the key phrase of the problem reported.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest
import yaml
from jsonschema import Draft202012Validator

from seadesign.errors import EXIT_BAD_INPUT, SpecError
from seadesign.spec.loading import parse_yaml
from seadesign.spec.rates import MAX_POLE_SAMPLE_PRODUCT
from seadesign.spec.spec import (
    Mode,
    Spec,
    canonical_json,
    load_spec,
    validate_spec,
)
from seadesign.spec.spec_format import json_schema

BENCH = Path(__file__).resolve().parents[1] / "specs" / "bench_sea.yaml"
J0: tuple[str | int, ...] = ("joints", 0)

#: Marker for a change that removes the key at its path.
DELETE: Any = object()

FieldPath = Sequence[str | int]
Change = tuple[FieldPath, Any]


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def bench_text() -> str:
    return BENCH.read_text(encoding="utf-8")


def bench_dict() -> dict[str, Any]:
    """The bench spec parsed by plain PyYAML (independent of the loader under test)."""
    data: dict[str, Any] = yaml.safe_load(bench_text())
    return data


def mutated(base: dict[str, Any], *changes: Change) -> dict[str, Any]:
    """A deep copy of ``base`` with each change applied at its path.

    A change's value is set at the path (deep-copied), ``DELETE`` removes the key, and a
    callable is applied to the current value and its result set.
    """
    out = copy.deepcopy(base)
    for path, value in changes:
        *parents, last = path
        node: Any = out
        for key in parents:
            node = node[key]
        if value is DELETE:
            del node[last]
        elif callable(value):
            node[last] = value(copy.deepcopy(node[last]))
        else:
            node[last] = copy.deepcopy(value)
    return out


def bench_text_with(old: str, new: str) -> str:
    """The bench spec text with the single occurrence of ``old`` replaced by ``new``."""
    text = bench_text()
    assert text.count(old) == 1, f"{old!r} must occur exactly once in the bench spec"
    return text.replace(old, new)


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def refusal(raw: Any) -> SpecError:
    with pytest.raises(SpecError) as info:
        validate_spec(raw, "test.yaml")
    return info.value


def assert_single_problem(err: SpecError, path: str, phrase: str) -> None:
    """Exactly one problem, at ``path``, whose message contains ``phrase``; it is in str(err)."""
    found = [(p.path, p.message) for p in err.problems]
    assert len(err.problems) == 1, found
    problem = err.problems[0]
    assert problem.path == path, found
    assert phrase in problem.message, found
    assert str(problem) in str(err)
    if path:
        assert str(problem).startswith(f"{path}: ")


def with_joints(n: int) -> Callable[[list[dict[str, Any]]], list[dict[str, Any]]]:
    """A change for ``("joints",)``: ``n`` copies of the first joint, named j0, j1, ..."""

    def change(joints: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [{**copy.deepcopy(joints[0]), "name": f"j{i}"} for i in range(n)]

    return change


def append_copy_of_first(joints: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [*joints, copy.deepcopy(joints[0])]


# --------------------------------------------------------------------------------------------
# 1. The bench spec
# --------------------------------------------------------------------------------------------


def test_bench_spec_loads_with_the_values_of_the_file() -> None:
    spec = load_spec(BENCH)
    assert isinstance(spec, Spec)
    assert spec.name == "bench_sea"
    assert spec.sample_time == 0.0005
    assert spec.description == ""
    assert spec.source == str(BENCH)
    assert len(spec.joints) == 1
    joint = spec.joints[0]
    assert joint.name == "joint1"
    assert joint.mode is Mode.POSITION
    assert joint.nominal.as_tuple() == (2.78, 15.0, 5000.0, 0.07, 0.005)
    assert joint.nominal.motor_inertia == 2.78
    assert joint.nominal.motor_damping == 15.0
    assert joint.nominal.stiffness == 5000.0
    assert joint.nominal.link_inertia == 0.07
    assert joint.nominal.link_damping == 0.005
    assert joint.observer.bandwidth == 150.0
    assert joint.observer.poles == (complex(-150.0), complex(-150.0), complex(-150.0))
    assert joint.design.decay_rate == 30.0
    assert joint.design.min_damping == 0.7
    assert joint.design.max_natural_frequency == 200.0
    assert joint.disturbance_bounds.matched == 1000.0
    assert joint.disturbance_bounds.mismatched == 1000.0


def test_bench_spec_accepts_str_path_and_is_frozen() -> None:
    spec = load_spec(str(BENCH))
    assert spec.name == "bench_sea"
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.name = "other"  # type: ignore[misc]


def test_loader_parses_bench_like_plain_pyyaml() -> None:
    assert parse_yaml(bench_text()) == bench_dict()


def test_sha256_is_stable_across_loads() -> None:
    first, second = load_spec(BENCH), load_spec(BENCH)
    assert first.sha256 == second.sha256
    assert first.canonical == second.canonical
    assert re.fullmatch(r"[0-9a-f]{64}", first.sha256)
    assert first.sha256 == hashlib.sha256(first.canonical.encode()).hexdigest()


def test_sha256_ignores_formatting_but_not_values(tmp_path: Path) -> None:
    bench = load_spec(BENCH)
    reformatted = (
        "\n".join(line.split("#")[0].rstrip() for line in bench_text().splitlines())
        + "\n\n# a trailing comment\n"
    )
    assert load_spec(write(tmp_path, reformatted, "a.yaml")).sha256 == bench.sha256
    # Integers are normalised to floats, and 5e3 is the same number as 5000.0.
    as_int = bench_text_with("stiffness: 5000.0", "stiffness: 5000")
    assert load_spec(write(tmp_path, as_int, "b.yaml")).sha256 == bench.sha256
    as_exp = bench_text_with("stiffness: 5000.0", "stiffness: 5e3")
    assert load_spec(write(tmp_path, as_exp, "c.yaml")).sha256 == bench.sha256
    changed = bench_text_with("stiffness: 5000.0", "stiffness: 5001.0")
    assert load_spec(write(tmp_path, changed, "d.yaml")).sha256 != bench.sha256


def test_canonical_json_round_trips() -> None:
    spec = load_spec(BENCH)
    data = json.loads(spec.canonical)
    assert data == spec.data
    assert canonical_json(data) == spec.canonical
    assert spec.canonical == json.dumps(data, sort_keys=True, separators=(",", ":"))
    # The canonical data is the parsed file plus the defaults.
    assert data == {**bench_dict(), "description": ""}
    # Validating the canonical data again gives the same spec (a fixed point).
    again = validate_spec(data)
    assert again.canonical == spec.canonical
    assert again.sha256 == spec.sha256
    assert dataclasses.replace(again, source=spec.source) == spec


def test_canonical_json_refuses_nan() -> None:
    with pytest.raises(ValueError):
        canonical_json({"x": math.nan})


# --------------------------------------------------------------------------------------------
# 2. The catalogue of refusals
# --------------------------------------------------------------------------------------------


def case(case_id: str, changes: Sequence[Change], path: str, phrase: str, *marks: Any) -> Any:
    return pytest.param(list(changes), path, phrase, id=case_id, marks=marks)


NOMINAL = (*J0, "nominal")
OBSERVER = (*J0, "observer")
DESIGN = (*J0, "design")
BOUNDS = (*J0, "disturbance_bounds")
RATE = "cannot support"

BAD_DICTS = [
    # unknown keys
    case(
        "unknown-key-top",
        [(("colour",), "red")],
        "colour",
        "unknown key (expected one of: seadesign, name, description, sample_time, joints, "
        "robot, actual, implementation, scenarios)",
    ),
    case(
        "unknown-key-joint", [((*J0, "gear_ratio"), 100.0)], "joints[0].gear_ratio", "unknown key"
    ),
    case(
        "unknown-key-nominal",
        [((*NOMINAL, "inertia"), 1.0)],
        "joints[0].nominal.inertia",
        "unknown key (expected one of: motor_inertia, motor_damping, stiffness",
    ),
    case("unknown-key-non-string", [((1,), 2)], "1", "unknown key"),
    # wrong types
    case(
        "string-for-number",
        [((*NOMINAL, "stiffness"), "5000")],
        "joints[0].nominal.stiffness",
        "expected a number (in N m/rad), got '5000'",
    ),
    case(
        "string-for-sample-time",
        [(("sample_time",), "0.5 ms")],
        "sample_time",
        "expected a number (in s), got '0.5 ms'",
    ),
    case(
        "bool-for-number",
        [((*NOMINAL, "stiffness"), True)],
        "joints[0].nominal.stiffness",
        "expected a number (in N m/rad), got true",
    ),
    case(
        "null-for-number",
        [((*DESIGN, "decay_rate"), None)],
        "joints[0].design.decay_rate",
        "expected a number (in rad/s), got null",
    ),
    case(
        "list-for-mapping",
        [(NOMINAL, [2.78, 15.0])],
        "joints[0].nominal",
        "expected a mapping, got a list of 2",
    ),
    case(
        "mapping-for-list",
        [(("joints",), {"name": "joint1"})],
        "joints",
        "expected a list, got a mapping",
    ),
    case("joint-not-a-mapping", [(J0, "joint1")], "joints[0]", "expected a mapping, got 'joint1'"),
    case(
        "number-for-name",
        [((*J0, "name"), 7)],
        "joints[0].name",
        "expected a string (C identifier), got 7",
    ),
    case(
        "number-for-description", [(("description",), 5)], "description", "expected a string, got 5"
    ),
    case(
        "unknown-mode",
        [((*J0, "mode"), "torque")],
        "joints[0].mode",
        "expected one of position | force, got 'torque'",
    ),
    # missing required fields
    case(
        "missing-top-sample-time",
        [(("sample_time",), DELETE)],
        "sample_time",
        "missing required field",
    ),
    case("missing-top-joints", [(("joints",), DELETE)], "joints", "missing required field"),
    case("missing-top-version", [(("seadesign",), DELETE)], "seadesign", "missing required field"),
    case("missing-joint-design", [(DESIGN, DELETE)], "joints[0].design", "missing required field"),
    case(
        "missing-nested-stiffness",
        [((*NOMINAL, "stiffness"), DELETE)],
        "joints[0].nominal.stiffness",
        "missing required field",
    ),
    case(
        "missing-nested-bound",
        [((*BOUNDS, "mismatched"), DELETE)],
        "joints[0].disturbance_bounds.mismatched",
        "missing required field",
    ),
    # non-finite numbers
    case(
        "nan",
        [((*NOMINAL, "stiffness"), math.nan)],
        "joints[0].nominal.stiffness",
        "must be finite (N m/rad), got nan",
    ),
    case(
        "plus-inf",
        [((*NOMINAL, "stiffness"), math.inf)],
        "joints[0].nominal.stiffness",
        "must be finite (N m/rad), got inf",
    ),
    case(
        "minus-inf-sample-time",
        [(("sample_time",), -math.inf)],
        "sample_time",
        "must be finite (s), got -inf",
    ),
    # bounds of the model parameters
    case(
        "zero-stiffness",
        [((*NOMINAL, "stiffness"), 0.0)],
        "joints[0].nominal.stiffness",
        "must be > 0 N m/rad, got 0.0",
    ),
    case(
        "negative-stiffness",
        [((*NOMINAL, "stiffness"), -5.0)],
        "joints[0].nominal.stiffness",
        "must be > 0 N m/rad, got -5.0",
    ),
    case(
        "zero-motor-inertia",
        [((*NOMINAL, "motor_inertia"), 0.0)],
        "joints[0].nominal.motor_inertia",
        "must be > 0 kg m^2, got 0.0",
    ),
    case(
        "negative-motor-inertia",
        [((*NOMINAL, "motor_inertia"), -2.78)],
        "joints[0].nominal.motor_inertia",
        "must be > 0 kg m^2, got -2.78",
    ),
    case(
        "zero-link-inertia",
        [((*NOMINAL, "link_inertia"), 0.0)],
        "joints[0].nominal.link_inertia",
        "must be > 0 kg m^2, got 0.0",
    ),
    case(
        "negative-link-inertia",
        [((*NOMINAL, "link_inertia"), -0.07)],
        "joints[0].nominal.link_inertia",
        "must be > 0 kg m^2, got -0.07",
    ),
    case(
        "negative-motor-damping",
        [((*NOMINAL, "motor_damping"), -15.0)],
        "joints[0].nominal.motor_damping",
        "must be >= 0 N m s/rad, got -15.0",
    ),
    case(
        "negative-link-damping",
        [((*NOMINAL, "link_damping"), -0.005)],
        "joints[0].nominal.link_damping",
        "must be >= 0 N m s/rad, got -0.005",
    ),
    case("zero-sample-time", [(("sample_time",), 0.0)], "sample_time", "must be > 0 s, got 0.0"),
    case(
        "negative-bound",
        [((*BOUNDS, "matched"), -1.0)],
        "joints[0].disturbance_bounds.matched",
        "must be >= 0 N m/s^3, got -1.0",
    ),
    # the design region
    case(
        "min-damping-one",
        [((*DESIGN, "min_damping"), 1.0)],
        "joints[0].design.min_damping",
        "must be < 1, got 1.0",
    ),
    case(
        "min-damping-above-one",
        [((*DESIGN, "min_damping"), 1.5)],
        "joints[0].design.min_damping",
        "must be < 1, got 1.5",
    ),
    case(
        "min-damping-negative",
        [((*DESIGN, "min_damping"), -0.1)],
        "joints[0].design.min_damping",
        "must be >= 0, got -0.1",
    ),
    case(
        "zero-decay-rate",
        [((*DESIGN, "decay_rate"), 0.0)],
        "joints[0].design.decay_rate",
        "must be > 0 rad/s, got 0.0",
    ),
    # sample time against the poles (0.0005 s supports up to 1000 rad/s)
    case(
        "sample-time-too-long-for-observer",
        [(("sample_time",), 0.004), ((*DESIGN, "max_natural_frequency"), 100.0)],
        "joints[0].observer.bandwidth",
        "sample_time 0.004 s cannot support the observer pole at 150 rad/s",
    ),
    case(
        "bandwidth-too-fast-for-sample-time",
        [((*OBSERVER, "bandwidth"), 1200.0)],
        "joints[0].observer.bandwidth",
        "sample_time 0.0005 s cannot support the observer pole at 1200 rad/s",
    ),
    case(
        "sample-time-too-long-for-design",
        [(("sample_time",), 0.004), ((*OBSERVER, "bandwidth"), 100.0)],
        "joints[0].design.max_natural_frequency",
        "sample_time 0.004 s cannot support a closed-loop natural frequency of 200 rad/s",
    ),
    case(
        "explicit-pole-too-fast",
        [(OBSERVER, {"poles": [-400.0, -300.0, -1200.0]})],
        "joints[0].observer.poles",
        "cannot support the observer pole at 1200 rad/s",
    ),
    # the observer poles
    case(
        "one-pole",
        [(OBSERVER, {"poles": [-300.0]})],
        "joints[0].observer.poles",
        "expected exactly 3 poles (a {re, im} pair counts as 2), got 1",
    ),
    case(
        "two-poles",
        [(OBSERVER, {"poles": [-300.0, -200.0]})],
        "joints[0].observer.poles",
        "expected exactly 3 poles (a {re, im} pair counts as 2), got 2",
    ),
    case(
        "four-poles-with-a-pair",
        [(OBSERVER, {"poles": [-300.0, {"re": -200.0, "im": 100.0}, -100.0]})],
        "joints[0].observer.poles",
        "expected exactly 3 poles",
    ),
    case(
        "four-pole-items",
        [(OBSERVER, {"poles": [-1.0, -2.0, -3.0, -4.0]})],
        "joints[0].observer.poles",
        "expected at most 3 item(s), got 4",
    ),
    case(
        "no-poles",
        [(OBSERVER, {"poles": []})],
        "joints[0].observer.poles",
        "expected at least 1 item(s), got 0",
    ),
    case(
        "positive-pole",
        [(OBSERVER, {"poles": [-100.0, 200.0, -300.0]})],
        "joints[0].observer.poles[1]",
        "must be < 0 rad/s, got 200.0",
    ),
    case(
        "zero-pole",
        [(OBSERVER, {"poles": [-100.0, -200.0, 0.0]})],
        "joints[0].observer.poles[2]",
        "must be < 0 rad/s, got 0.0",
    ),
    case(
        "positive-pair-real-part",
        [(OBSERVER, {"poles": [-400.0, {"re": 300.0, "im": 200.0}]})],
        "joints[0].observer.poles[1].re",
        "must be < 0 rad/s, got 300.0",
    ),
    case(
        "negative-pair-imaginary-part",
        [(OBSERVER, {"poles": [-400.0, {"re": -300.0, "im": -200.0}]})],
        "joints[0].observer.poles[1].im",
        "must be > 0 rad/s, got -200.0",
    ),
    case(
        "pair-missing-im",
        [(OBSERVER, {"poles": [-400.0, {"re": -300.0}]})],
        "joints[0].observer.poles[1].im",
        "missing required field",
    ),
    case(
        "zero-bandwidth",
        [((*OBSERVER, "bandwidth"), 0.0)],
        "joints[0].observer.bandwidth",
        "must be > 0 rad/s, got 0.0",
    ),
    case(
        "bandwidth-and-poles",
        [(OBSERVER, {"bandwidth": 300.0, "poles": [-300.0, -300.0, -300.0]})],
        "joints[0].observer",
        "give exactly one of bandwidth | poles, got both of",
    ),
    case(
        "neither-bandwidth-nor-poles",
        [(OBSERVER, {})],
        "joints[0].observer",
        "give exactly one of bandwidth | poles, got none of",
    ),
    # names
    case(
        "duplicate-joint-name",
        [(("joints",), append_copy_of_first)],
        "joints[1].name",
        "duplicate joint name 'joint1' (first used at joints[0].name)",
    ),
    case(
        "name-starts-with-digit",
        [((*J0, "name"), "1joint")],
        "joints[0].name",
        "must be a valid C identifier (a letter or _, then letters, digits or _), got '1joint'",
    ),
    case(
        "name-with-dash",
        [((*J0, "name"), "joint-1")],
        "joints[0].name",
        "must be a valid C identifier",
    ),
    case("name-empty", [((*J0, "name"), "")], "joints[0].name", "must be a valid C identifier"),
    case(
        "name-c-keyword",
        [((*J0, "name"), "int")],
        "joints[0].name",
        "must not be a C keyword or reserved name, got 'int'",
    ),
    case(
        "name-reserved-underscore",
        [((*J0, "name"), "__joint")],
        "joints[0].name",
        "must not start with __ or _ and a capital",
    ),
    case(
        "joint-name-too-long",
        [((*J0, "name"), "j" * 32)],
        "joints[0].name",
        "must be at most 31 characters, got 32",
    ),
    case(
        "spec-name-too-long",
        [(("name",), "s" * 25)],
        "name",
        "must be at most 24 characters, got 25",
    ),
    case("spec-name-with-dash", [(("name",), "bench-sea")], "name", "must be a valid C identifier"),
    # format version and joint list
    case(
        "version-2", [(("seadesign",), 2)], "seadesign", "unsupported value 2: this version reads 1"
    ),
    case(
        "version-as-string",
        [(("seadesign",), "1")],
        "seadesign",
        "unsupported value '1': this version reads 1",
    ),
    case("version-as-bool", [(("seadesign",), True)], "seadesign", "unsupported value true"),
    case("empty-joints", [(("joints",), [])], "joints", "expected at least 1 item(s), got 0"),
    case(
        "too-many-joints",
        [(("joints",), with_joints(65))],
        "joints",
        "expected at most 64 item(s), got 65",
    ),
]


@pytest.mark.parametrize(("changes", "path", "phrase"), BAD_DICTS)
def test_bad_spec_is_refused(changes: list[Change], path: str, phrase: str) -> None:
    err = refusal(mutated(bench_dict(), *changes))
    assert err.exit_code == EXIT_BAD_INPUT
    assert isinstance(err, ValueError)
    assert err.source == "test.yaml"
    assert_single_problem(err, path, phrase)


def test_negative_stiffness_message_is_exact() -> None:
    err = refusal(mutated(bench_dict(), ((*NOMINAL, "stiffness"), -5.0)))
    assert [str(p) for p in err.problems] == [
        "joints[0].nominal.stiffness: must be > 0 N m/rad, got -5.0"
    ]
    assert str(err) == (
        "test.yaml: 1 problem:\n  joints[0].nominal.stiffness: must be > 0 N m/rad, got -5.0"
    )


ACCEPTED = [
    pytest.param([((*NOMINAL, "motor_damping"), 0.0)], id="zero-motor-damping"),
    pytest.param([((*NOMINAL, "link_damping"), 0.0)], id="zero-link-damping"),
    pytest.param(
        [((*NOMINAL, "motor_damping"), 0), ((*NOMINAL, "link_damping"), 0)],
        id="zero-damping-both-int",
    ),
    pytest.param([((*DESIGN, "min_damping"), 0.0)], id="zero-min-damping"),
    pytest.param([(BOUNDS, {"matched": 0.0, "mismatched": 0.0})], id="zero-bounds"),
    pytest.param([((*OBSERVER, "bandwidth"), 1000.0)], id="bandwidth-at-rate-limit"),
    pytest.param(
        [((*DESIGN, "max_natural_frequency"), 1000.0)], id="natural-frequency-at-rate-limit"
    ),
    pytest.param([((*J0, "name"), "j" * 31)], id="joint-name-31-chars"),
    pytest.param([(("name",), "s" * 24)], id="spec-name-24-chars"),
    pytest.param([((*J0, "name"), "_joint_1")], id="name-leading-underscore"),
    pytest.param([((*J0, "mode"), "force")], id="force-mode"),
    pytest.param([(("description",), "a bench SEA")], id="description"),
    pytest.param([(("joints",), with_joints(64))], id="64-joints"),
    pytest.param([(OBSERVER, {"poles": [-100, -200, -300]})], id="three-integer-poles"),
]


@pytest.mark.parametrize("changes", ACCEPTED)
def test_edge_values_are_accepted(changes: list[Change]) -> None:
    validate_spec(mutated(bench_dict(), *changes))


def test_zero_damping_loads_from_a_file(tmp_path: Path) -> None:
    text = bench_text_with("motor_damping: 15.0", "motor_damping: 0")
    text = text.replace("link_damping: 0.005", "link_damping: 0.0")
    spec = load_spec(write(tmp_path, text))
    assert spec.joints[0].nominal.motor_damping == 0.0
    assert spec.joints[0].nominal.link_damping == 0.0
    assert isinstance(spec.joints[0].nominal.motor_damping, float)


def _yaml_case(case_id: str, text: Callable[[], str], path: str, *phrases: str) -> Any:
    return pytest.param(text, path, phrases, id=case_id)


BAD_YAML = [
    _yaml_case(
        "duplicate-key-top",
        lambda: bench_text() + "sample_time: 0.001\n",
        "",
        "not valid YAML at line 23",
        "duplicate key 'sample_time'",
    ),
    _yaml_case(
        "duplicate-key-nested",
        lambda: bench_text_with(
            "      stiffness: 5000.0", "      stiffness: 5000.0\n      stiffness: 4000.0"
        ),
        "",
        "not valid YAML at line 11",
        "duplicate key 'stiffness'",
    ),
    _yaml_case(
        "syntax-error",
        lambda: bench_text_with("stiffness: 5000.0", "stiffness: 5000.0: 1"),
        "",
        "not valid YAML at line 10, column",
        "mapping values are not allowed here",
    ),
    _yaml_case(
        "python-tag",
        lambda: bench_text_with(
            "name: bench_sea ", 'name: !!python/object/apply:os.system ["true"] '
        ),
        "",
        "not valid YAML at line 2",
        "could not determine a constructor for the tag",
        "python/object/apply:os.system",
    ),
    _yaml_case(
        "unhashable-key",
        lambda: bench_text() + "? [a, b]\n: 1\n",
        "",
        "a mapping key must be a plain value",
    ),
    _yaml_case(
        "top-level-list",
        lambda: "- seadesign: 1\n- name: x\n",
        "",
        "expected a mapping, got a list of 2",
    ),
    _yaml_case(
        "top-level-scalar", lambda: "bench_sea\n", "", "expected a mapping, got 'bench_sea'"
    ),
    _yaml_case("empty-file", lambda: "", "", "the file is empty"),
    _yaml_case("comments-only-file", lambda: "# nothing here\n", "", "the file is empty"),
]


@pytest.mark.parametrize(("text", "path", "phrases"), BAD_YAML)
def test_bad_yaml_is_refused(
    tmp_path: Path, text: Callable[[], str], path: str, phrases: tuple[str, ...]
) -> None:
    file = write(tmp_path, text())
    with pytest.raises(SpecError) as info:
        load_spec(file)
    err = info.value
    assert err.exit_code == EXIT_BAD_INPUT
    assert err.source == str(file)
    assert str(err).startswith(f"{file}: 1 problem:\n")
    assert len(err.problems) == 1, err.problems
    assert err.problems[0].path == path
    for phrase in phrases:
        assert phrase in err.problems[0].message


@pytest.mark.parametrize(
    "tag",
    [
        "!!python/object/apply:os.system",
        "!!python/object/new:os.system",
        "!!python/name:os.system",
        "!!python/module:os",
        "!!python/object:os.system",
    ],
    ids=["object-apply", "object-new", "name", "module", "object"],
)
def test_python_tags_execute_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tag: str
) -> None:
    calls: list[Any] = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args) or 0)
    marker = tmp_path / "executed"
    text = f'seadesign: 1\nname: {tag} ["touch {marker}"]\n'
    with pytest.raises(SpecError) as info:
        load_spec(write(tmp_path, text))
    assert "could not determine a constructor for the tag" in str(info.value)
    assert calls == []
    assert not marker.exists()


def test_merge_key_without_override_is_accepted(tmp_path: Path) -> None:
    text = bench_text_with("    nominal:  ", "    nominal: &nominal  ")
    text += (
        "  - name: joint2\n    mode: force\n    nominal:\n      <<: *nominal\n"
        "    observer: {bandwidth: 300.0}\n"
        "    design: {decay_rate: 30.0, min_damping: 0.7, max_natural_frequency: 400.0}\n"
        "    disturbance_bounds: {matched: 1000.0, mismatched: 1000.0}\n"
    )
    spec = load_spec(write(tmp_path, text))
    assert spec.joints[1].nominal == spec.joints[0].nominal


def test_merge_key_with_override_is_accepted(tmp_path: Path) -> None:
    text = bench_text_with("  - name: joint1", "  - &joint1\n    name: joint1")
    text += "  - <<: *joint1\n    name: joint2\n"
    spec = load_spec(write(tmp_path, text))
    assert [j.name for j in spec.joints] == ["joint1", "joint2"]


# --------------------------------------------------------------------------------------------
# 3. All problems at once
# --------------------------------------------------------------------------------------------


ALL_AT_ONCE = [
    pytest.param(
        [
            (("colour",), "red"),
            (("joints",), append_copy_of_first),
            ((*NOMINAL, "stiffness"), -5.0),
        ],
        ["colour", "joints[0].nominal.stiffness", "joints[1].name"],
        id="unknown-key+negative-stiffness+duplicate-name",
    ),
    pytest.param(
        [
            (("seadesign",), 2),
            ((*OBSERVER, "bandwidth"), 1200.0),
            ((*DESIGN, "min_damping"), DELETE),
        ],
        ["seadesign", "joints[0].observer.bandwidth", "joints[0].design.min_damping"],
        id="version+observer-rate+missing-field",
    ),
    pytest.param(
        [
            (("sample_time",), "fast"),
            ((*J0, "name"), "int"),
            (OBSERVER, {"poles": [-1.0, -2.0]}),
        ],
        ["sample_time", "joints[0].name", "joints[0].observer.poles"],
        id="bad-sample-time+keyword-name+pole-count",
    ),
]


@pytest.mark.parametrize(("changes", "paths"), ALL_AT_ONCE)
def test_all_problems_are_reported_at_once(changes: list[Change], paths: list[str]) -> None:
    err = refusal(mutated(bench_dict(), *changes))
    assert sorted(p.path for p in err.problems) == sorted(paths), err.problems
    assert str(err).startswith("test.yaml: 3 problems:\n")
    for problem in err.problems:
        assert f"  {problem}" in str(err)


# --------------------------------------------------------------------------------------------
# 4. Numbers in YAML
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"),
    [
        pytest.param("5e3", 5000.0, id="5e3"),
        pytest.param("5E3", 5000.0, id="5E3"),
        pytest.param("5e+3", 5000.0, id="5e+3"),
        pytest.param("-5e3", -5000.0, id="-5e3"),
        pytest.param("5e-3", 0.005, id="5e-3"),
        pytest.param("1.5e3", 1500.0, id="1.5e3"),
        pytest.param("5.e3", 5000.0, id="5.e3"),
        pytest.param("1_000.5", 1000.5, id="underscore"),
        pytest.param(".5", 0.5, id=".5"),
        pytest.param("+.inf", math.inf, id="+.inf"),
        pytest.param("-.inf", -math.inf, id="-.inf"),
        pytest.param("-.5", -0.5, id="-.5"),
        pytest.param("+.5", 0.5, id="+.5"),
        pytest.param(".5e3", 500.0, id=".5e3"),
    ],
)
def test_yaml_float_spellings(text: str, value: float) -> None:
    parsed = parse_yaml(f"x: {text}\n")["x"]
    assert isinstance(parsed, float)
    assert parsed == value


def test_yaml_nan_is_a_float() -> None:
    assert math.isnan(parse_yaml("x: .nan\n")["x"])


@pytest.mark.parametrize("text", ["5e3x", "e3", "1.2.3", "0.5 ms"], ids=str)
def test_number_like_text_stays_a_string(text: str) -> None:
    assert parse_yaml(f"x: {text}\n") == {"x": text}


def test_exponent_without_dot_in_a_spec(tmp_path: Path) -> None:
    text = bench_text_with("stiffness: 5000.0", "stiffness: 5e3")
    assert parse_yaml(text)["joints"][0]["nominal"]["stiffness"] == 5000.0
    spec = load_spec(write(tmp_path, text))
    assert spec.joints[0].nominal.stiffness == 5000.0
    assert isinstance(spec.joints[0].nominal.stiffness, float)


@pytest.mark.parametrize(
    ("text", "phrase"),
    [
        pytest.param(".nan", "must be finite (N m/rad), got nan", id="nan"),
        pytest.param("+.inf", "must be finite (N m/rad), got inf", id="plus-inf"),
        pytest.param(".inf", "must be finite (N m/rad), got inf", id="inf"),
    ],
)
def test_non_finite_yaml_numbers_are_refused(tmp_path: Path, text: str, phrase: str) -> None:
    file = write(tmp_path, bench_text_with("stiffness: 5000.0", f"stiffness: {text}"))
    with pytest.raises(SpecError) as info:
        load_spec(file)
    assert_single_problem(info.value, "joints[0].nominal.stiffness", phrase)


# --------------------------------------------------------------------------------------------
# 5. Explicit observer poles
# --------------------------------------------------------------------------------------------


def test_explicit_poles_expand_conjugate_pairs(tmp_path: Path) -> None:
    text = bench_text_with("bandwidth: 150.0", "poles: [-400, {re: -300, im: 200}]")
    spec = load_spec(write(tmp_path, text))
    observer = spec.joints[0].observer
    assert observer.bandwidth is None
    assert observer.poles == (complex(-400, 0), complex(-300, 200), complex(-300, -200))
    assert all(isinstance(p, complex) for p in observer.poles)
    assert len(observer.poles) == 3
    # The canonical data keeps what the file said (the pair, not its expansion).
    assert spec.data["joints"][0]["observer"] == {"poles": [-400.0, {"re": -300.0, "im": 200.0}]}


def test_bandwidth_expands_to_a_triple_pole() -> None:
    observer = load_spec(BENCH).joints[0].observer
    assert observer.poles == (complex(-150.0),) * 3


# --------------------------------------------------------------------------------------------
# Messages about the sample time
# --------------------------------------------------------------------------------------------


def _rate_problem(sample_time: float, bandwidth: float) -> str:
    raw = mutated(
        bench_dict(),
        (("sample_time",), sample_time),
        ((*OBSERVER, "bandwidth"), bandwidth),
        ((*DESIGN, "max_natural_frequency"), 1.0),
        ((*DESIGN, "decay_rate"), 0.5),
    )
    err = refusal(raw)
    assert len(err.problems) == 1, err.problems
    return err.problems[0].message


@pytest.mark.parametrize(
    ("sample_time", "bandwidth", "which"),
    [
        pytest.param(0.0005, 1200.0, "pole", id="pole-suggestion-0.0005s-1200"),
        pytest.param(
            0.0005,
            1200.0,
            "sample_time",
            id="sample-time-suggestion-0.0005s-1200",
        ),
        pytest.param(
            0.0003,
            2000.0,
            "pole",
            id="pole-suggestion-0.0003s-2000",
        ),
    ],
)
def test_suggested_rate_limits_are_accepted(
    sample_time: float, bandwidth: float, which: str
) -> None:
    message = _rate_problem(sample_time, bandwidth)
    match = re.search(r"sample_time <= (\S+) s, or a slower pole <= (\S+) rad/s", message)
    assert match, message
    suggested_sample_time, suggested_pole = float(match[1]), float(match[2])
    if which == "sample_time":
        sample_time = suggested_sample_time
    else:
        bandwidth = suggested_pole
    raw = mutated(
        bench_dict(),
        (("sample_time",), sample_time),
        ((*OBSERVER, "bandwidth"), bandwidth),
        ((*DESIGN, "max_natural_frequency"), 1.0),
        ((*DESIGN, "decay_rate"), 0.5),
    )
    validate_spec(raw)


def test_reported_product_exceeds_the_limit() -> None:
    message = _rate_problem(0.000417, 1200.0)
    got = float(message.rsplit("got ", 1)[1])
    assert got > MAX_POLE_SAMPLE_PRODUCT, message


# --------------------------------------------------------------------------------------------
# 6. The JSON Schema
# --------------------------------------------------------------------------------------------


def test_json_schema_is_valid_draft_2020_12() -> None:
    schema = json_schema()
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert "format version 1" in schema["title"]
    json.dumps(schema, allow_nan=False)


def test_bench_spec_validates_against_json_schema() -> None:
    validator = Draft202012Validator(json_schema())
    assert list(validator.iter_errors(bench_dict())) == []
    assert list(validator.iter_errors(load_spec(BENCH).data)) == []


def test_explicit_poles_validate_against_json_schema() -> None:
    raw = mutated(bench_dict(), (OBSERVER, {"poles": [-400, {"re": -300, "im": 200}]}))
    assert list(Draft202012Validator(json_schema()).iter_errors(raw)) == []


SCHEMA_REFUSALS = [
    pytest.param([(("colour",), "red")], id="unknown-key-top"),
    pytest.param([((*NOMINAL, "inertia"), 1.0)], id="unknown-key-nested"),
    pytest.param([(("sample_time",), DELETE)], id="missing-field-top"),
    pytest.param([((*NOMINAL, "stiffness"), DELETE)], id="missing-field-nested"),
    pytest.param([((*J0, "mode"), "torque")], id="wrong-enum"),
    pytest.param([((*NOMINAL, "stiffness"), "5000")], id="string-for-number"),
    pytest.param([((*NOMINAL, "stiffness"), True)], id="bool-for-number"),
    pytest.param([((*NOMINAL, "stiffness"), -5.0)], id="negative-stiffness"),
    pytest.param([((*DESIGN, "min_damping"), 1.0)], id="min-damping-one"),
    pytest.param([(("seadesign",), 2)], id="wrong-version"),
    pytest.param([((*J0, "name"), "joint-1")], id="name-with-dash"),
    pytest.param([(("joints",), [])], id="empty-joints"),
    pytest.param(
        [(OBSERVER, {"bandwidth": 300.0, "poles": [-300.0, -300.0, -300.0]})],
        id="bandwidth-and-poles",
    ),
    pytest.param([(OBSERVER, {})], id="neither-bandwidth-nor-poles"),
    pytest.param([(OBSERVER, {"poles": [-100.0, 200.0, -300.0]})], id="positive-pole"),
]


@pytest.mark.parametrize("changes", SCHEMA_REFUSALS)
def test_json_schema_refuses_what_the_validator_refuses(changes: list[Change]) -> None:
    raw = mutated(bench_dict(), *changes)
    assert list(Draft202012Validator(json_schema()).iter_errors(raw)) != []
    refusal(raw)


# --------------------------------------------------------------------------------------------
# 7. Unreadable files
# --------------------------------------------------------------------------------------------


def test_missing_file_is_refused_with_exit_code_2(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(SpecError) as info:
        load_spec(missing)
    err = info.value
    assert err.exit_code == 2 == EXIT_BAD_INPUT
    assert err.source == str(missing)
    assert_single_problem(err, "", "file not found")
    assert str(err) == f"{missing}: 1 problem:\n  file not found"


def test_directory_is_refused_with_exit_code_2(tmp_path: Path) -> None:
    with pytest.raises(SpecError) as info:
        load_spec(tmp_path)
    err = info.value
    assert err.exit_code == 2
    assert err.source == str(tmp_path)
    assert_single_problem(err, "", "is a directory, expected a spec file")


def test_non_utf8_file_is_refused_with_exit_code_2(tmp_path: Path) -> None:
    file = tmp_path / "latin1.yaml"
    file.write_bytes("description: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(SpecError) as info:
        load_spec(file)
    assert info.value.exit_code == 2
    assert_single_problem(info.value, "", "not UTF-8 text")


def test_alias_bomb_is_refused_quickly() -> None:
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for i in range(1, 12):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    with pytest.raises(SpecError, match="expands to more than"):
        parse_yaml("\n".join(lines) + "\n")


def test_float_version_is_refused() -> None:
    raw = mutated(bench_dict(), (("seadesign",), 1.0))
    with pytest.raises(SpecError, match=r"unsupported value 1\.0"):
        validate_spec(raw)


# --------------------------------------------------------------------------------------------
# Hardening found in review
# --------------------------------------------------------------------------------------------


def test_name_with_trailing_newline_is_refused() -> None:
    raw = mutated(bench_dict(), ((*J0, "name"), "joint1\n"))
    with pytest.raises(SpecError, match="valid C identifier"):
        validate_spec(raw)


def test_lightly_damped_observer_poles_are_refused() -> None:
    raw = mutated(
        bench_dict(),
        ((*OBSERVER,), {"poles": [-300.0, {"re": -1.0, "im": 300.0}]}),
    )
    with pytest.raises(SpecError, match="damping ratio"):
        validate_spec(raw)


def test_huge_integer_literal_is_refused_without_traceback(tmp_path: Path) -> None:
    text = BENCH.read_text().replace("5000.0", "9" * 400, 1)
    with pytest.raises(SpecError, match="finite"):
        load_spec(write(tmp_path, text))


def test_deep_nesting_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="nested too deeply"):
        load_spec(write(tmp_path, "a: " + "[" * 2000 + "]" * 2000 + "\n"))


def test_oversized_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text("# " + "x" * (2 << 20) + "\n")
    with pytest.raises(SpecError, match="larger than"):
        load_spec(path)


def test_absurd_disturbance_bound_is_refused() -> None:
    raw = mutated(bench_dict(), ((*J0, "disturbance_bounds", "matched"), 1e300))
    with pytest.raises(SpecError, match="<= 1e\\+12"):
        validate_spec(raw)


# --------------------------------------------------------------------------------------------
# Implementation assumptions
# --------------------------------------------------------------------------------------------


def test_implementation_defaults_are_the_stated_conservative_ones() -> None:
    spec = validate_spec(bench_dict(), "test.yaml")
    impl = spec.joints[0].implementation
    T = spec.sample_time
    assert impl.velocity == "difference" and impl.velocity_filter == pytest.approx(1.0 / T)
    assert impl.max_delay == T and impl.encoder_bits == 16
    assert (impl.tolerance.stiffness, impl.tolerance.motor_inertia) == (0.1, 0.1)
    assert impl.tolerance.link_inertia == 0.1
    assert impl.min_decay_rate == pytest.approx(0.5 * spec.joints[0].design.decay_rate)


def test_joint_implementation_overrides_the_spec_section_field_by_field() -> None:
    data = bench_dict()
    data["implementation"] = {
        "max_delay": 0.0002,
        "encoder_bits": 20,
        "tolerance": {"stiffness": 0.2},
    }
    data["joints"][0]["implementation"] = {
        "velocity": "measured",
        "tolerance": {"link_inertia": 0.3},
    }
    impl = validate_spec(data, "test.yaml").joints[0].implementation
    assert impl.velocity == "measured" and impl.max_delay == 0.0002 and impl.encoder_bits == 20
    assert impl.tolerance.stiffness == 0.2 and impl.tolerance.link_inertia == 0.3
    assert impl.tolerance.motor_inertia == 0.1
    assert validate_spec(data, "t").data["implementation"]["max_delay"] == 0.0002


@pytest.mark.parametrize(
    ("change", "path", "phrase"),
    [
        ({"sensors": {"encoder_bits": 20}}, "sensors", "renamed to implementation"),
        ({"implementation": {"max_delay": 0.01}}, "implementation.max_delay", "at most 8 samples"),
        ({"implementation": {"max_delay": -1e-4}}, "implementation.max_delay", "must be >= 0"),
        (
            {"implementation": {"velocity": "measured", "velocity_filter": 500.0}},
            "implementation.velocity_filter",
            "only used with velocity: difference",
        ),
        (
            {"implementation": {"tolerance": {"stiffness": 0.7}}},
            "implementation.tolerance.stiffness",
            "must be <= 0.5",
        ),
        ({"implementation": {"velocity": "ideal"}}, "implementation.velocity", "difference"),
        ({"implementation": {"min_decay_rate": 0.0}}, "implementation.min_decay_rate", "> 0"),
    ],
)
def test_bad_implementation_is_refused(change: dict[str, Any], path: str, phrase: str) -> None:
    data = {**bench_dict(), **change}
    assert_single_problem(refusal(data), path, phrase)


def test_bad_joint_implementation_is_refused_with_its_path() -> None:
    data = bench_dict()
    data["joints"][0]["implementation"] = {"seed": 3}  # the seed is per spec
    assert_single_problem(refusal(data), "joints[0].implementation.seed", "unknown key")
    data["joints"][0]["implementation"] = {"max_delay": 1.0}
    assert_single_problem(refusal(data), "joints[0].implementation.max_delay", "at most 8")
