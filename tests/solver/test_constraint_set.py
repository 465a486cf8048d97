"""Constraint-set v1 files: schema, refusals with file + JSON path, lossless round trip."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from defmove_resources import resource_path
from solver.errors import ConstraintSetError, InputError
from solver.sets.io import (
    check_constraint_set,
    constraint_set_from_dict,
    constraint_set_to_dict,
    dump_constraint_set,
    json_path,
    load_constraint_set,
    parse_constraint_set,
    save_constraint_set,
    unknown_fields,
    validate_document,
)
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import SHARED_SPECS, TEST_DATA
from tests.solver.json_asserts import assert_contains

SETS = TEST_DATA / "sets"
VALID = sorted(SETS.glob("valid_*.json"))
SCHEMA = json.loads(resource_path("constraint-set-v1.schema.json").read_text(encoding="utf-8"))

# file -> (JSON path, words the message must contain). The paths point into the files.
INVALID = {
    "invalid_json_syntax.json": ("", "line 5, column 21"),
    "invalid_duplicate_key.json": ("constraints[0].priority", "twice"),
    "invalid_nan.json": ("constraints[0].offset[1]", "NaN"),
    "invalid_format.json": ("format", "not a DefMove constraint set"),
    "invalid_version.json": ("version", "unsupported version 3"),
    "invalid_missing_constraints.json": ("constraints", "required field is missing"),
    "invalid_missing_name.json": ("constraints[1].name", "required field is missing"),
    "invalid_missing_timing.json": ("constraints[0].goals[1].timing", "required field is missing"),
    "invalid_missing_target.json": ("constraints[0].goals[0].target", "required field is missing"),
    "invalid_type_priority.json": ("constraints[0].priority", "must be an integer"),
    "invalid_type_target.json": ("constraints[0].goals[0].target[1]", "must be a number"),
    "invalid_type_hold.json": ("constraints[0].hold_when_inactive", "true or false"),
    "invalid_type_offset_length.json": ("constraints[0].offset", "exactly 3 items"),
    "invalid_type_preserve.json": ("preserve_joint_angles", "true or false"),
    "invalid_type_recruit.json": ("constraints[0].recruit", '"root"'),
    "invalid_type_frame.json": ("constraints[0].goals[0].frame", "must be a string"),
    "invalid_type_limit.json": ("joint_limits.Spine.Yrotation", "exactly 2 items"),
    "invalid_timing_order.json": ("constraints[2].goals[0].timing", "t0 <= t1 <= t2 <= t3"),
    "invalid_priority_zero.json": ("constraints[1].priority", "at least 1"),
    "invalid_priority_fraction.json": ("constraints[1].priority", "must be an integer"),
    "invalid_zero_normal.json": ("constraints[0].constrain.plane", "zero length"),
    "invalid_zero_direction.json": ("constraints[1].constrain.line", "zero length"),
    "invalid_duplicate_names.json": ("constraints[2].name", "duplicate constraint name"),
    "invalid_units.json": ("units", 'unknown units "furlong"'),
    "invalid_negative_recruit.json": ("constraints[0].recruit", "at least 0"),
    "invalid_limit_order.json": ("joint_limits.RForeArm.Zrotation", "greater than max"),
    "invalid_limit_channel.json": ("joint_limits.Spine.Xposition", "rotation channel"),
    "invalid_goal_field.json": ("constraints[0].goals[1].target", "offset goal has no 'target'"),
    "invalid_goal_kind.json": ("constraints[0].goals[1].kind", 'unknown kind "rotation"'),
    "invalid_constrain.json": ("constraints[1].constrain", '{"plane": [nx, ny, nz]}'),
}


def _doc(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


# ------------------------------------------------------------------------ valid files
def test_every_invalid_file_has_an_expectation():
    assert {p.name for p in SETS.glob("invalid_*.json")} == set(INVALID)
    assert len(VALID) >= 2


def test_spec_example_loads_with_every_field():
    cset = load_constraint_set(SETS / "spec_example.json")
    assert cset.units == "clip" and cset.preserve_joint_angles is True
    assert cset.joint_limits == {"r_elbow": {"Xrotation": (-150.0, 0.0)}}
    (c,) = cset.constraints
    assert (c.name, c.effector, c.priority, c.recruit) == ("right elbow", "r_elbow", 1, "root")
    assert c.constrain == "point" and c.direction is None and c.hold_when_inactive
    assert c.goals == (
        Goal("position", (0.3, 1.4, 0.2), (1.0, 1.5, 2.5, 3.0), "world"),
        Goal("offset", (0.0, 0.1, 0.0), (4.0, 4.2, 5.0, 5.5), "world"),
    )
    assert cset.source == str(SETS / "spec_example.json")


def test_full_file_fields():
    cset = load_constraint_set(SETS / "valid_full.json")
    hand, foot, hips = cset.constraints
    assert cset.units == "cm" and cset.preserve_joint_angles is False
    assert hand.recruit == 3 and hand.constrain == "plane" and hand.direction == (0.0, 2.0, 0.0)
    assert hand.offset == (0.0, 5.5, 0.0) and hand.hold_when_inactive is False
    assert hand.goals[0].frame == "RArm" and hand.goals[1].frame == "world"
    assert foot.recruit == ("RThigh", "Hips") and foot.constrain == "line"
    assert hips.goals == () and hips.recruit == "root"
    assert hand.extra == {"x_colour": "#ff0000"}
    assert hand.goals[0].extra == {"x_note": {"by": "test", "tags": [1, 2]}}
    assert cset.extra == {"x_editor": {"current_frame": 12, "view": [1.5, 2.5]}}
    assert unknown_fields(cset) == (
        "x_editor",
        "constraints[0].x_colour",
        "constraints[0].goals[0].x_note",
    )


@pytest.mark.parametrize("path", [*VALID, SETS / "spec_example.json"], ids=lambda p: p.name)
def test_round_trip_is_lossless_and_a_fixed_point(path, tmp_path):
    original = _doc(path)
    cset = load_constraint_set(path)
    text = dump_constraint_set(cset)
    assert_contains(original, json.loads(text))
    again = parse_constraint_set(text)
    assert again == cset
    assert dump_constraint_set(again) == text
    out = tmp_path / "out.json"
    save_constraint_set(cset, out)
    assert out.read_text(encoding="utf-8") == text
    assert load_constraint_set(out) == cset


def test_dump_is_pretty_json_with_two_space_indent():
    text = dump_constraint_set(load_constraint_set(SETS / "valid_full.json"))
    assert text.endswith("}\n") and not text.endswith("\n\n")
    lines = text.splitlines()
    assert lines[0] == "{" and lines[1] == '  "format": "defmove.constraints",'
    for line in lines:
        indent = len(line) - len(line.lstrip(" "))
        assert indent % 2 == 0 and not line.startswith("\t"), line
    assert '"target": [1.0, 2.0, 3.0]' in text  # short vectors stay on one line


def test_defaults_are_written_explicitly():
    doc = json.loads(dump_constraint_set(load_constraint_set(SETS / "valid_minimal.json")))
    assert doc["units"] == "clip" and doc["preserve_joint_angles"] is True
    c = doc["constraints"][0]
    assert c["offset"] == [0.0, 0.0, 0.0] and c["recruit"] == "root"
    assert c["constrain"] == "point" and c["hold_when_inactive"] is True
    assert c["goals"][0]["frame"] == "world"


def test_integral_float_priority_is_refused():
    # A priority is a JSON integer (issue 9): 2.0, which JSON Schema calls an integer, is not.
    doc = _doc(SETS / "valid_minimal.json")
    doc["constraints"][0]["priority"] = 2.0
    with pytest.raises(ConstraintSetError, match="JSON integer") as info:
        constraint_set_from_dict(doc)
    assert info.value.json_path == "constraints[0].priority"


def test_empty_set_round_trips():
    doc = {"format": "defmove.constraints", "version": 1, "constraints": []}
    cset = constraint_set_from_dict(doc)
    assert cset == ConstraintSet()
    assert constraint_set_from_dict(constraint_set_to_dict(cset)) == cset


# ------------------------------------------------------------------------ refusals
@pytest.mark.parametrize("name", sorted(INVALID))
def test_invalid_file_is_refused_with_file_path_and_reason(name):
    path = SETS / name
    where, words = INVALID[name]
    with pytest.raises(ConstraintSetError) as info:
        load_constraint_set(path)
    err = info.value
    assert isinstance(err, InputError)
    assert err.path == str(path) and err.json_path == where
    text = str(err)
    assert text.startswith(str(path)) and words in text
    if where:
        assert f": {where}: " in text


@pytest.mark.parametrize(
    "name",
    sorted(
        n
        for n in INVALID
        if n not in {"invalid_json_syntax.json", "invalid_duplicate_key.json", "invalid_nan.json"}
    ),
)
def test_validate_document_refuses_the_same_way(name):
    where, words = INVALID[name]
    with pytest.raises(ConstraintSetError) as info:
        validate_document(_doc(SETS / name), "doc.json")
    assert info.value.json_path == where and words in str(info.value)
    assert str(info.value).startswith("doc.json: ")


def test_validate_document_accepts_valid_files():
    for path in VALID:
        assert validate_document(_doc(path), str(path)) is None


def test_not_an_object_and_not_utf8(tmp_path):
    with pytest.raises(ConstraintSetError, match="JSON object"):
        parse_constraint_set("[1, 2]", "x.json")
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"format": "defmove.constraints", "version": 1, "x": "\xe9"}')
    with pytest.raises(ConstraintSetError, match="not UTF-8"):
        load_constraint_set(bad)
    with pytest.raises(ConstraintSetError, match="cannot read") as info:
        load_constraint_set(tmp_path / "missing.json")
    assert info.value.path == str(tmp_path / "missing.json")


def test_a_byte_outside_utf8_is_named_by_line_and_column(tmp_path):
    # The rule for bad input: the message names the line; a byte offset into a pretty-printed
    # set of thousands of lines leaves the user counting.
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{\n  "format": "defmove.constraints",\n  "name": "caf\xe9"\n}\n')
    with pytest.raises(ConstraintSetError) as info:
        load_constraint_set(bad)
    assert info.value.path == str(bad)
    assert "line 3, column 15" in str(info.value) and "not UTF-8" in str(info.value)


@pytest.mark.parametrize(
    ("inside", "column", "words"),
    [
        ("left\tfoot", 16, "a tab (U+0009) inside a string"),
        ("left\nfoot", 16, "a line break (U+000A) inside a string"),  # or a closing " forgotten
        ("left\x01foot", 16, "a control character (U+0001) inside a string"),
    ],
)
def test_a_control_character_in_a_string_is_explained(tmp_path, inside, column, words):
    # json's own message is "Invalid control character at" (the "at" naming nothing): the
    # refusal gives the file, line and column, the character and how to write it.
    bad = tmp_path / "tab.json"
    bad.write_text('{\n  "format": "defmove.constraints",\n  "name": "' + inside + '"\n}\n')
    with pytest.raises(ConstraintSetError) as info:
        load_constraint_set(bad)
    message = str(info.value)
    assert info.value.path == str(bad)
    assert f"invalid JSON at line 3, column {column}: {words}" in message, message
    assert "escape" in message and not message.endswith(" at"), message


def test_an_unterminated_string_is_explained():
    with pytest.raises(ConstraintSetError) as info:
        parse_constraint_set('{\n  "name": "left foot', "open.json")  # the file ends in it
    message = str(info.value)
    assert "line 2, column 11" in message and "never closed" in message, message


def test_utf8_bom_is_tolerated(tmp_path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + (SETS / "valid_minimal.json").read_bytes())
    assert load_constraint_set(path) == load_constraint_set(SETS / "valid_minimal.json")


def test_overflowing_numbers_are_refused():
    doc = _doc(SETS / "valid_minimal.json")
    text = json.dumps(doc).replace("[10.0, 20.0, 5.0]", "[1e999, 20.0, 5.0]")
    with pytest.raises(ConstraintSetError, match="too large"):
        parse_constraint_set(text)
    doc["constraints"][0]["goals"][0]["target"] = [10**400, 0, 0]
    with pytest.raises(ConstraintSetError) as info:
        constraint_set_from_dict(doc)
    assert info.value.json_path == "constraints[0].goals[0].target[0]"


def test_recruit_list_with_a_name_twice_is_refused():
    doc = _doc(SETS / "valid_full.json")
    doc["constraints"][1]["recruit"] = ["Hips", "RThigh", "Hips"]
    with pytest.raises(ConstraintSetError) as info:
        validate_document(doc)
    assert info.value.json_path == "constraints[1].recruit[2]" and "twice" in str(info.value)


def test_format_is_checked_before_anything_else():
    # A newer version with other problems is refused for its version.
    doc = {"format": "defmove.constraints", "version": 3, "units": 7}
    with pytest.raises(ConstraintSetError) as info:
        validate_document(doc)
    assert info.value.json_path == "version"


def test_first_problem_in_document_order_is_reported():
    doc = _doc(SETS / "valid_full.json")
    doc["constraints"][2]["priority"] = "x"
    doc["constraints"][0]["goals"][1]["timing"] = [1, 2]
    with pytest.raises(ConstraintSetError) as info:
        validate_document(doc)
    assert info.value.json_path == "constraints[0].goals[1].timing"


def test_check_constraint_set_refuses_bad_sets_built_in_code():
    good = load_constraint_set(SETS / "valid_full.json")
    c0 = good.constraints[0]
    cases = {
        "constraints[0].priority": dataclasses.replace(c0, priority=0),
        "constraints[0].recruit": dataclasses.replace(c0, recruit=-3),
        "constraints[0].constrain.plane": dataclasses.replace(c0, direction=(0.0, 0.0, 0.0)),
        "constraints[0].offset": dataclasses.replace(c0, offset=(0.0, math.nan, 0.0)),
        "constraints[0].goals[1].timing": dataclasses.replace(
            c0, goals=(c0.goals[0], dataclasses.replace(c0.goals[1], timing=(1.0, 0.0, 2.0, 3.0)))
        ),
    }
    for where, bad in cases.items():
        cset = dataclasses.replace(good, constraints=(bad, *good.constraints[1:]))
        with pytest.raises(ConstraintSetError) as info:
            check_constraint_set(cset, "made.json")
        assert info.value.json_path == where
        # An invalid set is never written.
        with pytest.raises(ConstraintSetError):
            dump_constraint_set(cset)
    with pytest.raises(ConstraintSetError) as info:
        check_constraint_set(dataclasses.replace(good, units="furlong"))
    assert info.value.json_path == "units"


def test_saving_an_invalid_set_leaves_the_existing_file(tmp_path):
    out = tmp_path / "set.json"
    out.write_text("previous content\n", encoding="utf-8")
    good = load_constraint_set(SETS / "valid_minimal.json")
    bad = dataclasses.replace(good, constraints=good.constraints * 2)  # duplicate names
    with pytest.raises(ConstraintSetError, match="duplicate constraint name"):
        save_constraint_set(bad, out)
    assert out.read_text(encoding="utf-8") == "previous content\n"
    assert [p.name for p in tmp_path.iterdir()] == ["set.json"]


def test_json_path_quotes_keys_that_are_not_identifiers():
    assert json_path(["constraints", 2, "goals", 0, "timing"]) == "constraints[2].goals[0].timing"
    assert json_path(["joint_limits", "Bip01 L Hand", "Xrotation"]) == (
        'joint_limits["Bip01 L Hand"].Xrotation'
    )
    assert json_path([]) == ""


def test_limits_on_names_with_spaces_report_a_quoted_path():
    doc = _doc(SETS / "valid_minimal.json")
    doc["joint_limits"] = {"Bip01 R Forearm": {"Zrotation": [5, -5]}}
    with pytest.raises(ConstraintSetError) as info:
        validate_document(doc)
    assert info.value.json_path == 'joint_limits["Bip01 R Forearm"].Zrotation'


# ------------------------------------------------------------------------ the schema itself
def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_schema_alone_accepts_valid_files_and_unknown_fields():
    validator = jsonschema.Draft202012Validator(SCHEMA)
    for path in [*VALID, SETS / "spec_example.json"]:
        assert list(validator.iter_errors(_doc(path))) == [], path


# The files whose problem a schema can express: a third-party tool using only the published
# schema refuses them too.
SCHEMA_LEVEL = [
    n
    for n in INVALID
    if n.startswith(("invalid_type", "invalid_missing", "invalid_format", "invalid_version"))
    or n
    in {
        "invalid_priority_zero.json",
        "invalid_priority_fraction.json",
        "invalid_units.json",
        "invalid_negative_recruit.json",
        "invalid_limit_channel.json",
        "invalid_goal_field.json",
        "invalid_goal_kind.json",
        "invalid_constrain.json",
    }
]


@pytest.mark.parametrize("name", sorted(SCHEMA_LEVEL))
def test_schema_alone_refuses_type_and_shape_errors(name):
    validator = jsonschema.Draft202012Validator(SCHEMA)
    assert list(validator.iter_errors(_doc(SETS / name)))


def test_schema_knows_exactly_the_fields_of_the_spec_example():
    spec = (SHARED_SPECS / "constraint-set-v1.md").read_text(encoding="utf-8")
    example = json.loads(spec.split("```json", 1)[1].split("```", 1)[0])
    assert parse_constraint_set(json.dumps(example)) == load_constraint_set(
        SETS / "spec_example.json"
    )
    constraint = example["constraints"][0]
    goal_keys = {k for g in constraint["goals"] for k in g}
    assert set(SCHEMA["properties"]) == set(example)
    assert set(SCHEMA["$defs"]["constraint"]["properties"]) == set(constraint)
    assert set(SCHEMA["$defs"]["goal"]["properties"]) == goal_keys


# ------------------------------------------------------------------------ property: round trip
_num = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
_vec = st.tuples(_num, _num, _num)
_name = st.text(min_size=1, max_size=12)


@st.composite
def _timing(draw):
    # Timings are saved to the microsecond (solver.sets.io.TIMING_DECIMALS): a set that
    # round-trips exactly has them on that grid (test_timing_rounding covers the rest).
    values = draw(st.lists(_num, min_size=4, max_size=4))
    return tuple(sorted(round(x, 6) + 0.0 for x in values))


_goal = st.builds(
    Goal,
    kind=st.sampled_from(["position", "offset"]),
    value=_vec,
    timing=_timing(),
    frame=st.one_of(st.just("world"), _name),
    extra=st.dictionaries(st.sampled_from(["x_a", "note"]), st.integers() | st.text(), max_size=2),
)


@st.composite
def _constraint(draw, name):
    constrain = draw(st.sampled_from(["point", "plane", "line"]))
    direction = None
    if constrain != "point":
        direction = draw(_vec.filter(lambda v: any(x != 0 for x in v)))
    return Constraint(
        name=name,
        effector=draw(_name),
        priority=draw(st.integers(1, 10**6)),
        offset=draw(_vec),
        recruit=draw(
            st.one_of(
                st.just("root"),
                st.integers(0, 50),
                st.lists(_name, unique=True, max_size=3).map(tuple),
            )
        ),
        constrain=constrain,
        direction=direction,
        hold_when_inactive=draw(st.booleans()),
        goals=tuple(draw(st.lists(_goal, max_size=3))),
        extra=draw(st.dictionaries(st.just("x_tag"), st.lists(st.integers(), max_size=2))),
    )


@st.composite
def _constraint_set(draw):
    names = draw(st.lists(_name, unique=True, max_size=4))
    limits = draw(
        st.dictionaries(
            _name,
            st.dictionaries(
                st.sampled_from(["Xrotation", "Yrotation", "Zrotation"]),
                st.tuples(_num, _num).map(lambda t: tuple(sorted(t))),
                min_size=1,
            ),
            max_size=2,
        )
    )
    return ConstraintSet(
        constraints=tuple(draw(_constraint(n)) for n in names),
        units=draw(st.sampled_from(["clip", "m", "cm", "mm", "in"])),
        preserve_joint_angles=draw(st.booleans()),
        joint_limits=limits,
        extra=draw(st.dictionaries(st.just("x_editor"), st.dictionaries(_name, _num))),
    )


@settings(max_examples=60, deadline=None)
@given(_constraint_set())
def test_any_valid_set_round_trips_exactly(cset):
    text = dump_constraint_set(cset)
    again = parse_constraint_set(text)
    assert again == cset
    assert dump_constraint_set(again) == text
