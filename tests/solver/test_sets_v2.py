"""Constraint-set v2 files (constraint-set-v2.md): orientation, aim and centre-of-mass
constraints, rotation goals, masses; lossless round trips, the version written, every refusal
with its JSON path, and the published schema."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from defmove_resources import resource_path
from solver.errors import ConstraintSetError
from solver.sets.io import (
    constraint_set_from_dict,
    constraint_set_to_dict,
    dump_constraint_set,
    load_constraint_set,
    parse_constraint_set,
    required_version,
)
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import TEST_DATA
from tests.solver.json_asserts import assert_contains

SETS = TEST_DATA / "sets"
V2 = SETS / "v2"
V2_VALID = sorted(V2.glob("valid_*.json"))
SCHEMA_V2 = json.loads(resource_path("constraint-set-v2.schema.json").read_text("utf-8"))
SCHEMA_V1 = json.loads(resource_path("constraint-set-v1.schema.json").read_text("utf-8"))


def _doc(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def _refused(doc: Any) -> ConstraintSetError:
    with pytest.raises(ConstraintSetError) as info:
        constraint_set_from_dict(doc, "set.json")
    return info.value


# ------------------------------------------------------------------------ reading
def test_v2_file_fields():
    cset = load_constraint_set(V2 / "valid_v2_full.json")
    palm, look, balance, point, head = cset.constraints
    assert palm.constrain == "orientation" and palm.direction is None and palm.recruit == 3
    assert palm.goals[0] == Goal(
        "orientation",
        (0.0, 0.0, 0.7071068, 0.7071068),
        (0.5, 1.0, 2.0, 2.5),
        "world",
        {"x_note": "flat"},
    )
    assert palm.goals[1].kind == "turn" and len(palm.goals[1].value) == 4
    assert look.constrain == "aim" and look.direction == (0.0, 0.0, 2.0)
    assert look.goals[0].kind == "position" and look.goals[0].frame == "l_wrist"
    assert balance.is_centre_of_mass and balance.effector == "centre_of_mass"
    assert point.is_centre_of_mass and point.effector == "center_of_mass"  # spelling kept
    assert point.recruit == ("l_hip", "r_hip", "humanoid_root")
    assert cset.masses == {"l_hip": 10.5, "l_knee": 4.3, "humanoid_root": 11.2, "skullbase": 5.0}
    assert head.goals[0].value == (0.0, 0.0, 0.0, 1.0005)  # kept as written, bound normalised
    assert palm.extra == {"x_colour": "#00ff00"}
    assert cset.extra == {"x_editor": {"current_frame": 3}}
    assert required_version(cset) == 2


def test_v1_files_read_as_before_and_are_version_1():
    for path in [*sorted(SETS.glob("valid_*.json")), SETS / "spec_example.json"]:
        cset = load_constraint_set(path)
        assert cset.masses is None and required_version(cset) == 1, path
        assert all(not c.is_centre_of_mass for c in cset.constraints)
        assert json.loads(dump_constraint_set(cset))["version"] == 1


# ------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("path", V2_VALID, ids=lambda p: p.name)
def test_v2_round_trip_is_lossless(path):
    original = _doc(path)
    cset = load_constraint_set(path)
    text = dump_constraint_set(cset)
    out = json.loads(text)
    again = parse_constraint_set(text)
    assert again == cset
    assert dump_constraint_set(again) == text  # dump -> load -> dump is a fixed point
    expected = copy.deepcopy(original)
    if required_version(cset) == 1:
        expected["version"] = 1  # no field of version 2: written as version 1
    assert_contains(expected, out)


def test_version_written_is_1_without_v2_fields_and_2_with_any():
    plain = ConstraintSet(
        constraints=(
            Constraint("a", "r_wrist", 1, goals=(Goal("position", (1, 2, 3), (0, 0, 1, 1)),)),
        )
    )
    assert constraint_set_to_dict(plain)["version"] == 1
    v2_sets = [
        ConstraintSet(masses={"l_hip": 1.0}),
        ConstraintSet(constraints=(Constraint("c", "centre_of_mass", 1),)),
        ConstraintSet(constraints=(Constraint("c", "center_of_mass", 1),)),
        ConstraintSet(constraints=(Constraint("o", "r_wrist", 1, constrain="orientation"),)),
        ConstraintSet(
            constraints=(Constraint("a", "skullbase", 1, constrain="aim", direction=(0, 0, 1)),)
        ),
        ConstraintSet(
            constraints=(
                Constraint(
                    "t",
                    "r_wrist",
                    1,
                    constrain="orientation",
                    goals=(Goal("turn", (0.0, 0.0, 0.0, 1.0), (0, 0, 1, 1)),),
                ),
            )
        ),
    ]
    for cset in v2_sets:
        doc = constraint_set_to_dict(cset)
        assert doc["version"] == 2, cset
        assert parse_constraint_set(dump_constraint_set(cset)) == cset


def test_version_1_file_saved_by_the_writer_stays_version_1_after_a_v2_edit_is_undone():
    cset = load_constraint_set(V2 / "valid_v2_without_v2_fields.json")
    assert json.loads(dump_constraint_set(cset))["version"] == 1


_unit = st.floats(-1.0, 1.0, allow_nan=False)
_num = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
# Times in milliseconds: the writer rounds timings to the microsecond.
_timing = st.lists(st.integers(0, 100_000), min_size=4, max_size=4).map(
    lambda ts: [t / 1000 for t in sorted(ts)]
)


@st.composite
def _quaternions(draw):
    q = draw(st.lists(_unit, min_size=4, max_size=4).filter(lambda v: sum(x * x for x in v) > 1e-3))
    n = math.sqrt(sum(x * x for x in q))
    return [x / n for x in q]


@st.composite
def _v2_documents(draw):
    constraints = []
    for i in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["orientation", "aim", "com", "point"]))
        c: dict[str, Any] = {"name": f"c{i}", "priority": draw(st.integers(1, 3))}
        if kind == "orientation":
            frame = draw(st.sampled_from(["world", "Hips", "l_wrist"]))
            c |= {"effector": "r_wrist", "constrain": "orientation"}
            c["goals"] = [
                {
                    "kind": draw(st.sampled_from(["orientation", "turn"])),
                    "rotation": draw(_quaternions()),
                    "frame": frame,
                    "timing": draw(_timing),
                }
                for _ in range(draw(st.integers(0, 3)))
            ]
        elif kind == "aim":
            axis = draw(st.lists(_unit, min_size=3, max_size=3).filter(lambda v: any(v)))
            c |= {"effector": "skullbase", "constrain": {"aim": axis}}
            c["goals"] = [
                {
                    "kind": "position",
                    "target": draw(st.lists(_num, min_size=3, max_size=3)),
                    "timing": draw(_timing),
                }
            ]
        elif kind == "com":
            c |= {"effector": draw(st.sampled_from(["centre_of_mass", "center_of_mass"]))}
            c["constrain"] = draw(
                st.sampled_from(["point", {"line": [0, 1, 0]}, {"plane": [0, 1, 0]}])
            )
            c["goals"] = [
                {
                    "kind": "offset",
                    "offset": draw(st.lists(_num, min_size=3, max_size=3)),
                    "timing": draw(_timing),
                }
            ]
        else:
            c |= {"effector": "l_ankle"}
        constraints.append(c)
    doc: dict[str, Any] = {
        "format": "defmove.constraints",
        "version": 2,
        "constraints": constraints,
    }
    if draw(st.booleans()):
        doc["masses"] = {"l_hip": draw(st.floats(1e-6, 1e6)), "Hips": draw(st.floats(1, 1e6))}
    return doc


@settings(max_examples=60, deadline=None)
@given(_v2_documents())
def test_property_v2_load_save_load_is_identical(doc):
    cset = constraint_set_from_dict(doc)
    text = dump_constraint_set(cset)
    assert parse_constraint_set(text) == cset
    out = json.loads(text)
    assert out["version"] == required_version(cset)
    expected = copy.deepcopy(doc)
    expected["version"] = out["version"]
    assert_contains(expected, out)


# ------------------------------------------------------------------------ refusals
def _base() -> dict[str, Any]:
    return {
        "format": "defmove.constraints",
        "version": 2,
        "constraints": [
            {"name": "foot", "effector": "l_ankle", "priority": 1},
            {
                "name": "palm",
                "effector": "r_wrist",
                "priority": 1,
                "constrain": "orientation",
                "goals": [
                    {"kind": "orientation", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}
                ],
            },
            {
                "name": "look",
                "effector": "skullbase",
                "priority": 2,
                "constrain": {"aim": [0, 0, 1]},
                "goals": [{"kind": "position", "target": [0, 1, 2], "timing": [0, 0, 1, 1]}],
            },
            {
                "name": "balance",
                "effector": "centre_of_mass",
                "priority": 1,
                "constrain": {"line": [0, 1, 0]},
                "goals": [{"kind": "offset", "offset": [1, 0, 0], "timing": [0, 0, 1, 1]}],
            },
        ],
    }


def _with(edit) -> dict[str, Any]:
    doc = _base()
    edit(doc)
    return doc


def _goal(doc, i, **fields):
    doc["constraints"][i]["goals"][0] = {"timing": [0, 0, 1, 1], **fields}


C = "constraints"


def _goal_refused(i: int, field: str, words: str, **goal):
    """A refusal (edit, JSON path, words of the message): constraint i's first goal replaced by
    `goal` (on timing 0 0 1 1), refused at that goal's `field`."""
    return (lambda d: _goal(d, i, **goal), f"constraints[{i}].goals[0].{field}", words)


def _kind_refused(i: int, constrain: str, kind: str, **value):
    """A refusal: constraint i (a `constrain` one) given a first goal of a `kind` it cannot take,
    refused at that goal's kind by a message that names both."""
    words = f"{kind} goal cannot drive an {constrain} constraint"
    return _goal_refused(i, "kind", words, kind=kind, **value)


def _constraint_refused(i: int, where: str, words: str, **fields):
    """A refusal (edit, JSON path, words of the message): constraint i given `fields`, refused at
    `where` in it."""
    return (lambda d: d[C][i].update(fields), f"constraints[{i}].{where}", words)


def _document_refused(where: str, words: str, **fields):
    """A refusal (edit, JSON path, words of the message): the document given `fields`, refused
    at `where`."""
    return (lambda d: d.update(fields), where, words)


REFUSALS = {
    "orientation goal on a point": _constraint_refused(
        0,
        "goals[0].kind",
        '"constrain": "orientation"',
        goals=[{"kind": "orientation", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}],
    ),
    "turn goal on a plane": _constraint_refused(
        0,
        "goals[0].kind",
        "turn goal",
        constrain={"plane": [0, 1, 0]},
        goals=[{"kind": "turn", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}],
    ),
    "turn goal on a line": _constraint_refused(
        0,
        "goals[0].kind",
        "line constraint",
        constrain={"line": [0, 1, 0]},
        goals=[{"kind": "turn", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}],
    ),
    "orientation goal on an aim": _goal_refused(
        2, "kind", "aim constraint", kind="orientation", rotation=[0, 0, 0, 1]
    ),
    "orientation goal on the centre of mass": _goal_refused(
        3, "kind", "centre of mass", kind="orientation", rotation=[0, 0, 0, 1]
    ),
    "position goal on an orientation": _kind_refused(
        1, "orientation", "position", target=[0, 1, 0]
    ),
    "offset goal on an orientation": _kind_refused(1, "orientation", "offset", offset=[0, 1, 0]),
    "offset goal on an aim": _kind_refused(2, "aim", "offset", offset=[0, 1, 0]),
    "quaternion too long": _goal_refused(
        1, "rotation", "norm 1.0011", kind="orientation", rotation=[0, 0, 0, 1.0011]
    ),
    "quaternion too short": _goal_refused(
        1, "rotation", "unit quaternion", kind="turn", rotation=[0, 0, 0, 0.998]
    ),
    "zero quaternion": _goal_refused(1, "rotation", "norm 0", kind="turn", rotation=[0, 0, 0, 0]),
    "quaternion of three numbers": _goal_refused(
        1, "rotation", "exactly 4 items", kind="orientation", rotation=[0, 0, 1]
    ),
    "orientation goal without rotation": _goal_refused(
        1, "rotation", "required field is missing", kind="orientation", target=[0, 0, 1]
    ),
    "orientation goal with a target too": _goal_refused(
        1,
        "target",
        "orientation goal has no 'target'",
        kind="orientation",
        rotation=[0, 0, 0, 1],
        target=[0, 0, 1],
    ),
    "position goal with a rotation": _goal_refused(
        2,
        "rotation",
        "position goal has no 'rotation'",
        kind="position",
        target=[0, 0, 1],
        rotation=[0, 0, 0, 1],
    ),
    "zero aim axis": _constraint_refused(
        2, "constrain.aim", "aim axis has zero length", constrain={"aim": [0, 0.0, 0]}
    ),
    "aim axis of two numbers": _constraint_refused(
        2, "constrain.aim", "exactly 3 items", constrain={"aim": [0, 1]}
    ),
    "aim axis not numbers": _constraint_refused(
        2, "constrain.aim[1]", "must be a number", constrain={"aim": [0, "1", 0]}
    ),
    "unknown constrain": _constraint_refused(2, "constrain", '"orientation"', constrain="orient"),
    "offset on the centre of mass": _constraint_refused(
        3, "offset", "centre of mass has no offset", offset=[0, 0.5, 0]
    ),
    "integer recruit on the centre of mass": _constraint_refused(
        3, "recruit", "not a number of ancestors", recruit=2
    ),
    "orientation of the centre of mass": _constraint_refused(
        3, "constrain", "centre of mass is a point", constrain="orientation", goals=[]
    ),
    "aim of the centre of mass": _constraint_refused(
        3, "constrain", "centre of mass is a point", constrain={"aim": [0, 0, 1]}, goals=[]
    ),
    "mixed frames in one orientation constraint": (
        lambda d: d[C][1]["goals"].append(
            {"kind": "turn", "rotation": [0, 0, 0, 1], "frame": "Hips", "timing": [1, 1, 2, 2]}
        ),
        "constraints[1].goals[1].frame",
        "share one frame",
    ),
    "zero mass": _document_refused(
        "masses.l_knee", "greater than 0", masses={"l_hip": 1, "l_knee": 0}
    ),
    "negative mass": _document_refused("masses.l_hip", "greater than 0", masses={"l_hip": -1}),
    "mass not a number": _document_refused(
        "masses.l_hip", "must be a number", masses={"l_hip": "3"}
    ),
    "mass true": _document_refused("masses.l_hip", "must be a number", masses={"l_hip": True}),
    "mass too large": _document_refused(
        "masses.l_hip", "positive finite number", masses={"l_hip": 1e300}
    ),
    "masses empty": _document_refused("masses", "must not be empty", masses={}),
    "masses not an object": _document_refused("masses", "must be an object", masses=[1, 2]),
    "mass of an empty name": _document_refused("masses", "", masses={"": 1}),
    "version 2.0": _document_refused("version", "JSON integer 2", version=2.0),
    "version 3": _document_refused("version", "versions 1 and 2", version=3),
    "version '2'": _document_refused("version", "unsupported version", version="2"),
}


@pytest.mark.parametrize("name", sorted(REFUSALS))
def test_refusal_names_its_json_path(name):
    edit, where, words = REFUSALS[name]
    err = _refused(_with(edit))
    assert err.json_path == where, (err.json_path, str(err))
    assert words in str(err), str(err)
    assert str(err).startswith(f"set.json: {where}" if where else "set.json")


def test_base_document_is_valid():
    constraint_set_from_dict(_base())


def test_non_finite_numbers_are_refused_at_their_path():
    for old, new, where in [
        ("[0, 0, 0, 1]", "[0, 0, 0, NaN]", "constraints[1].goals[0].rotation[3]"),
        ('"aim": [0, 0, 1]', '"aim": [0, Infinity, 1]', "constraints[2].constrain.aim[1]"),
    ]:
        doc = json.dumps(_base()).replace(old, new)
        with pytest.raises(ConstraintSetError) as info:
            parse_constraint_set(doc, "set.json")
        assert info.value.json_path == where, str(info.value)
    err = _refused(_with(lambda d: d.update(masses={"l_hip": 1e309})))
    assert err.json_path == "masses.l_hip"


def test_quaternion_within_tolerance_is_accepted_as_written():
    doc = _with(lambda d: _goal(d, 1, kind="orientation", rotation=[0, 0, 0, 0.9991]))
    assert constraint_set_from_dict(doc).constraints[1].goals[0].value == (0, 0, 0, 0.9991)


def test_same_frame_for_every_orientation_goal_is_accepted():
    def edit(d):
        for g in d[C][1]["goals"]:
            g["frame"] = "Hips"
        d[C][1]["goals"].append(
            {"kind": "turn", "rotation": [0, 0, 0, 1], "frame": "Hips", "timing": [1, 1, 2, 2]}
        )
        # Mixed frames are fine on other kinds of constraint.
        d[C][2]["goals"].append(
            {"kind": "position", "target": [0, 1, 2], "frame": "Hips", "timing": [1, 1, 2, 2]}
        )

    constraint_set_from_dict(_with(edit))


# case -> (which constraint of _base() joins the foot, masses added, path, words)
V1_REFUSALS = {
    "masses": (None, True, "masses", '"masses" field'),
    "com": (3, False, "constraints[1].effector", "centre-of-mass effector"),
    "orientation": (1, False, "constraints[1].constrain", "orientation constraint"),
    "aim": (2, False, "constraints[1].constrain", "aim constraint"),
}


@pytest.mark.parametrize("name", sorted(V1_REFUSALS))
def test_v2_field_in_a_version_1_file_is_refused(name):
    which, masses, where, words = V1_REFUSALS[name]
    doc = _base()
    doc["version"] = 1
    doc["constraints"] = [doc["constraints"][0]] + (
        [] if which is None else [doc["constraints"][which]]
    )
    if masses:
        doc["masses"] = {"l_hip": 1}
    err = _refused(doc)
    assert err.json_path == where, str(err)
    assert words in str(err) and "needs version 2" in str(err) and '"version": 1' in str(err)


def test_rotation_goal_in_a_version_1_file_is_refused_at_its_kind():
    doc = _base()
    doc["version"] = 1
    doc["constraints"] = [doc["constraints"][0]]
    doc["constraints"][0]["goals"] = [
        {"kind": "turn", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}
    ]
    err = _refused(doc)
    assert err.json_path == "constraints[0].goals[0].kind" and "needs version 2" in str(err)


def test_v2_fixture_refusals():
    with pytest.raises(ConstraintSetError) as info:
        load_constraint_set(V2 / "invalid_v2_in_version_1.json")
    assert info.value.json_path == "constraints[1].constrain"
    assert "needs version 2" in str(info.value)
    with pytest.raises(ConstraintSetError) as info:
        load_constraint_set(V2 / "invalid_v2_quaternion_norm.json")
    assert info.value.json_path == "constraints[0].goals[1].rotation"


def _one_orientation(goal: Goal) -> ConstraintSet:
    """A set made in code: one orientation constraint, "o" on r_wrist at priority 1, holding
    `goal` alone."""
    return ConstraintSet(
        constraints=(Constraint("o", "r_wrist", 1, constrain="orientation", goals=(goal,)),)
    )


def test_code_made_sets_are_held_to_the_same_rules():
    bad = _one_orientation(Goal("orientation", (0.0, 0.0, 0.0, 2.0), (0, 0, 1, 1)))
    with pytest.raises(ConstraintSetError) as info:
        dump_constraint_set(bad)
    assert info.value.json_path == "constraints[0].goals[0].rotation"
    with pytest.raises(ConstraintSetError) as info:
        dump_constraint_set(ConstraintSet(masses={"l_hip": math.nan}))
    assert info.value.json_path == "masses.l_hip"


def test_many_masses_parse_in_linear_time():
    import time

    def timed(n):
        doc = {"format": "defmove.constraints", "version": 2, "constraints": []}
        doc["masses"] = {f"joint{i}": 1.0 + i for i in range(n)}
        text = json.dumps(doc)
        best = math.inf
        for _ in range(7):  # the best of seven: the machine is shared (3 once lost to its noise)
            start = time.perf_counter()
            parse_constraint_set(text)
            best = min(best, time.perf_counter() - start)
        return best

    small, large = timed(5_000), timed(50_000)
    assert large < 30 * max(small, 1e-3)
    doc = {"format": "defmove.constraints", "version": 2, "constraints": []}
    doc["masses"] = {f"j{i}": 1 for i in range(100_001)}
    err = _refused(doc)
    assert err.json_path == "masses" and "100,000" in str(err)


# ------------------------------------------------------------------------ the schema
def test_v2_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA_V2)


def test_v2_schema_accepts_the_v2_and_v1_fixtures():
    validator = jsonschema.Draft202012Validator(SCHEMA_V2)
    for path in [*V2_VALID, *sorted(SETS.glob("valid_*.json")), SETS / "spec_example.json"]:
        assert list(validator.iter_errors(_doc(path))) == [], path


def test_v1_schema_refuses_v2_files():
    validator = jsonschema.Draft202012Validator(SCHEMA_V1)
    for path in V2_VALID:
        assert list(validator.iter_errors(_doc(path))), path


SCHEMA_LEVEL = [
    "quaternion of three numbers",
    "orientation goal without rotation",
    "orientation goal with a target too",
    "position goal with a rotation",
    "aim axis of two numbers",
    "aim axis not numbers",
    "unknown constrain",
    "zero mass",
    "negative mass",
    "mass not a number",
    "mass true",
    "masses empty",
    "masses not an object",
    "mass of an empty name",
    "version 3",
]


@pytest.mark.parametrize("name", SCHEMA_LEVEL)
def test_v2_schema_alone_refuses_shape_errors(name):
    validator = jsonschema.Draft202012Validator(SCHEMA_V2)
    assert list(validator.iter_errors(_with(REFUSALS[name][0])))


def test_v2_schema_names_the_v2_fields():
    assert "masses" in SCHEMA_V2["properties"]
    assert set(SCHEMA_V2["$defs"]["goal"]["properties"]) == {
        "kind",
        "target",
        "offset",
        "rotation",
        "frame",
        "timing",
    }
    assert SCHEMA_V2["properties"]["version"] == {
        "description": SCHEMA_V2["properties"]["version"]["description"],
        "enum": [1, 2],
    }


def test_unknown_goal_kind_in_code_is_named_as_unknown():
    bad = _one_orientation(Goal("spin", (0, 0, 0, 1), (0, 0, 1, 1)))
    with pytest.raises(ConstraintSetError) as info:
        dump_constraint_set(bad)
    assert info.value.json_path == "constraints[0].goals[0].kind" and "unknown" in str(info.value)


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
        lambda q: sum(x * x for x in q) > 0.25
    ),
    st.floats(0.99, 1.01),
)
def test_property_a_rotation_is_accepted_iff_its_norm_is_within_1e_3(direction, norm):
    n = math.sqrt(sum(x * x for x in direction))
    q = [x / n * norm for x in direction]
    real = math.sqrt(sum(x * x for x in q))
    doc = _with(lambda d: _goal(d, 1, kind="orientation", rotation=q))
    if abs(real - 1) <= 0.999e-3:
        constraint_set_from_dict(doc)
    elif abs(real - 1) > 1.001e-3:
        err = _refused(doc)
        assert err.json_path == "constraints[1].goals[0].rotation"


@pytest.mark.parametrize("name", sorted(REFUSALS))
def test_piecewise_schema_check_agrees_with_jsonschema_over_the_whole_document(name):
    from solver.sets.schema import schema_check

    doc = _with(REFUSALS[name][0])
    whole = list(jsonschema.Draft202012Validator(SCHEMA_V2).iter_errors(doc))
    try:
        schema_check(doc, "set.json")
        refused = False
    except ConstraintSetError:
        refused = True
    if name.startswith("version"):
        assert refused  # the header check, before the schema
    else:
        assert refused == bool(whole), (name, whole)
