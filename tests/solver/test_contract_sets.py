"""Acceptance tests of constraint-set v1 files (../shared/specs/constraint-set-v1.md).

What an outside tool relies on: the spec's example document is accepted as it is printed; the
defaults of the spec's table; every refusal the spec lists names the file, the JSON path in the
spec's form (``constraints[2].goals[0].timing``) and what is wrong, with the closest valid names
for a joint; H-Anim 1.1 and 2.0 names work wherever a joint name does, on every naming family.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from solver.errors import ConstraintSetError
from solver.files.bvh import read_bvh
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set, parse_constraint_set
from tests.conftest import SHARED_BVH, SHARED_SPECS

SPEC = SHARED_SPECS / "constraint-set-v1.md"
FILE = "sets/my set.json"


def spec_example() -> dict:
    return json.loads(re.search(r"```json\n(.*?)```", SPEC.read_text("utf-8"), re.S).group(1))


@pytest.fixture(scope="module")
def poser():
    """A real clip with Poser names (rHand, rForeArm, lFoot...), H-Anim-mappable."""
    return read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")


def doc_with(*constraints: dict, **fields) -> dict:
    return {
        "format": "defmove.constraints",
        "version": 1,
        **fields,
        "constraints": list(constraints),
    }


def constraint(name: str = "c", **fields) -> dict:
    return {"name": name, "effector": "r_wrist", "priority": 1, **fields}


def refusal(doc_or_text, clip=None) -> ConstraintSetError:
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    with pytest.raises(ConstraintSetError) as info:
        cset = parse_constraint_set(text, FILE)
        if clip is not None:
            bind_constraint_set(cset, clip)
    return info.value


def assert_names(err: ConstraintSetError, json_path: str, *reason: str) -> None:
    """One message naming the file, the JSON path in the spec's form and what is wrong."""
    message = str(err)
    assert err.json_path == json_path, message
    assert message.startswith(f"{FILE}: {json_path}: " if json_path else f"{FILE}: "), message
    for word in reason:
        assert word.lower() in message.lower(), (word, message)


# ----------------------------------------------------------------------------- the example
def test_the_spec_example_is_accepted_as_printed(poser):
    cset = parse_constraint_set(json.dumps(spec_example()), FILE)
    bound = bind_constraint_set(cset, poser)
    names = poser.skeleton.names
    (c,) = bound.constraints
    assert names[c.effector] == "rForeArm"  # r_elbow
    assert c.priority == 1 and c.hold_when_inactive
    assert [g.kind for g in c.goals] == ["position", "offset"]
    assert [g.timing for g in c.goals] == [(1.0, 1.5, 2.5, 3.0), (4.0, 4.2, 5.0, 5.5)]
    assert all(g.frame == -1 for g in c.goals)
    column = poser.skeleton.channel_start[names.index("rForeArm")]
    column += poser.skeleton.joints[names.index("rForeArm")].channels.index("Xrotation")
    assert bound.limits == {int(column): (-150.0, 0.0)}
    assert bound.preserve_joint_angles and bound.set_to_clip == 1.0


def test_the_defaults_are_the_spec_table(poser):
    doc = doc_with(
        constraint(goals=[{"kind": "position", "target": [1, 2, 3], "timing": [0, 1, 2, 3]}])
    )
    cset = parse_constraint_set(json.dumps(doc), FILE)
    assert cset.units == "clip" and cset.preserve_joint_angles is True
    assert dict(cset.joint_limits) == {}
    bound = bind_constraint_set(cset, poser)
    (c,) = bound.constraints
    sk = poser.skeleton
    wrist = sk.names.index("rHand")
    assert np.array_equal(c.offset, [0, 0, 0])
    # recruit "root": every ancestor up to the root, the root (and its translation) included.
    assert set(c.recruit_joints) == set(sk.ancestors(wrist)) and 0 in c.recruit_joints
    assert np.array_equal(c.rows, np.eye(3))  # constrain "point": three rows
    assert c.hold_when_inactive is True
    assert c.goals[0].frame == -1  # "world"
    assert bound.limits == {} and bound.set_to_clip == 1.0
    no_goals = parse_constraint_set(json.dumps(doc_with(constraint())), FILE)
    assert no_goals.constraints[0].goals == ()


def test_recruit_root_on_the_root_itself_includes_its_translation(poser):
    cset = parse_constraint_set(json.dumps(doc_with(constraint(effector="HumanoidRoot"))), FILE)
    (c,) = bind_constraint_set(cset, poser).constraints
    assert c.recruit_joints == (0,)


def test_priorities_have_no_level_limit_and_may_share_a_level(poser):
    doc = doc_with(
        constraint("a", priority=1), constraint("b", priority=1), constraint("c", priority=10**9)
    )
    bound = bind_constraint_set(parse_constraint_set(json.dumps(doc), FILE), poser)
    assert [c.priority for c in bound.constraints] == [1, 1, 10**9]


# ----------------------------------------------------------------------------- refusals
def test_bad_json_names_the_file_and_where():
    err = refusal('{"format": "defmove.constraints",\n "version": 1\n "constraints": []}')
    assert_names(err, "", "line 3", "JSON")


@pytest.mark.parametrize(
    ("drop", "json_path"),
    [
        (("constraints",), "constraints"),
        (("constraints", 2, "name"), "constraints[2].name"),
        (("constraints", 2, "effector"), "constraints[2].effector"),
        (("constraints", 2, "priority"), "constraints[2].priority"),
        (("constraints", 2, "goals", 0, "kind"), "constraints[2].goals[0].kind"),
        (("constraints", 2, "goals", 0, "target"), "constraints[2].goals[0].target"),
        (("constraints", 2, "goals", 0, "timing"), "constraints[2].goals[0].timing"),
    ],
)
def test_a_missing_field_is_named_by_its_json_path(drop, json_path):
    goal = {"kind": "position", "target": [0, 1, 0], "timing": [0, 1, 2, 3]}
    doc = doc_with(constraint("a"), constraint("b"), constraint("c", goals=[goal]))
    node = doc
    for key in drop[:-1]:
        node = node[key]
    del node[drop[-1]]
    assert_names(refusal(doc), json_path, "missing")


@pytest.mark.parametrize(
    ("field", "value", "json_path"),
    [
        ("priority", "1", "constraints[2].priority"),
        ("priority", 1.5, "constraints[2].priority"),
        ("priority", True, "constraints[2].priority"),
        ("effector", 7, "constraints[2].effector"),
        ("offset", [0, 0], "constraints[2].offset"),
        ("offset", [0, "1", 0], "constraints[2].offset[1]"),
        ("hold_when_inactive", "yes", "constraints[2].hold_when_inactive"),
        ("recruit", "all", "constraints[2].recruit"),
        ("recruit", 1.5, "constraints[2].recruit"),
        ("constrain", "points", "constraints[2].constrain"),
        ("goals", {}, "constraints[2].goals"),
    ],
)
def test_a_wrong_type_is_named_by_its_json_path(field, value, json_path):
    doc = doc_with(constraint("a"), constraint("b"), constraint("c", **{field: value}))
    assert_names(refusal(doc), json_path)


def test_wrong_types_at_the_top_level():
    assert_names(refusal({**doc_with(), "units": "furlong"}), "units", "furlong")
    assert_names(refusal({**doc_with(), "preserve_joint_angles": 1}), "preserve_joint_angles")
    assert_names(refusal({**doc_with(), "joint_limits": []}), "joint_limits")
    assert_names(refusal({**doc_with(), "format": "bvh"}), "format", "defmove.constraints")
    assert_names(refusal({**doc_with(), "version": 3}), "version", "3")
    assert_names(refusal([]), "", "object")


def test_timing_out_of_order_at_the_spec_path():
    late = {"kind": "offset", "offset": [0, 1, 0], "timing": [0.0, 0.5, 0.4, 1.0]}
    doc = doc_with(constraint("a"), constraint("b"), constraint("c", goals=[late]))
    assert_names(refusal(doc), "constraints[2].goals[0].timing", "0.4", "t1 <= t2")


@pytest.mark.parametrize("timing", [[1, 0, 2, 3], [0, 1, 3, 2], [0, 2, 1, 3], [3, 2, 1, 0]])
def test_every_out_of_order_timing_is_refused(timing):
    goal = {"kind": "position", "target": [0, 0, 0], "timing": timing}
    assert_names(refusal(doc_with(constraint(goals=[goal]))), "constraints[0].goals[0].timing")


@pytest.mark.parametrize("priority", [0, -1, -100])
def test_a_priority_below_1_is_refused(priority):
    doc = doc_with(constraint("a"), constraint("b", priority=priority))
    assert_names(refusal(doc), "constraints[1].priority", str(priority))


@pytest.mark.parametrize(
    ("constrain", "json_path"),
    [
        ({"plane": [0, 0, 0]}, "constraints[0].constrain.plane"),
        ({"plane": [0.0, -0.0, 0.0]}, "constraints[0].constrain.plane"),
        ({"line": [0, 0, 0]}, "constraints[0].constrain.line"),
    ],
)
def test_a_zero_length_normal_or_direction_is_refused(constrain, json_path):
    assert_names(refusal(doc_with(constraint(constrain=constrain))), json_path, "zero")


def test_a_tiny_but_nonzero_normal_is_accepted(poser):
    doc = doc_with(constraint(constrain={"plane": [0.0, 1e-300, 0.0]}))
    (c,) = bind_constraint_set(parse_constraint_set(json.dumps(doc), FILE), poser).constraints
    assert np.allclose(c.rows, [[0, 1, 0]])


@pytest.mark.parametrize(
    ("where", "json_path"),
    [
        ("effector", "constraints[1].effector"),
        ("frame", "constraints[1].goals[0].frame"),
        ("recruit", "constraints[1].recruit[1]"),
        ("limits", "joint_limits.r_elbw"),
    ],
)
def test_an_unknown_joint_gets_the_closest_valid_names(poser, where, json_path):
    goal = {"kind": "position", "target": [0, 1, 0], "timing": [0, 1, 2, 3]}
    c = constraint("b", goals=[goal])
    limits = {}
    if where == "effector":
        c["effector"] = "r_elbw"
    elif where == "frame":
        goal["frame"] = "r_elbw"
    elif where == "recruit":
        c["recruit"] = ["r_shoulder", "r_elbw"]
    else:
        limits = {"r_elbw": {"Xrotation": [-10, 10]}}
    doc = doc_with(constraint("a"), c, joint_limits=limits)
    err = refusal(doc, poser)
    assert_names(err, json_path, "r_elbw")
    assert "r_elbow" in err.suggestions
    assert "r_elbow" in str(err)


def test_an_unknown_own_name_suggests_own_names(poser):
    err = refusal(doc_with(constraint(effector="rForArm")), poser)
    assert_names(err, "constraints[0].effector", "rForArm")
    assert "rForeArm" in err.suggestions


def test_the_first_problem_in_document_order_is_the_one_reported():
    late = {"kind": "offset", "offset": [0, 1, 0], "timing": [1, 0, 2, 3]}
    doc = doc_with(constraint("a", priority=0), constraint("b", goals=[late]))
    assert_names(refusal(doc), "constraints[0].priority")


def test_files_that_are_not_readable_json_name_the_file(tmp_path: Path):
    cases = {
        "empty.json": b"",
        "blank.json": b"  \n\n",
        "latin1.json": '{"format": "defmove.constraints", "n": "é"}'.encode("latin-1"),
        "utf16.json": '{"format": "defmove.constraints"}'.encode("utf-16"),
        "nan.json": b'{"format": "defmove.constraints", "version": NaN}',
        "deep.json": b"[" * 100_000 + b"]" * 100_000,
        "deep_inside.json": (
            b'{"format": "defmove.constraints", "version": 1, "constraints": [], "x": '
            + b"[" * 5000
            + b"]" * 5000
            + b"}"
        ),
    }
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(ConstraintSetError) as info:
            load_constraint_set(path)
        assert str(info.value).startswith(f"{path}: "), (name, str(info.value))
    with pytest.raises(ConstraintSetError, match="cannot read"):
        load_constraint_set(tmp_path)
    with pytest.raises(ConstraintSetError, match="cannot read"):
        load_constraint_set(tmp_path / "missing.json")


def test_a_utf8_bom_is_tolerated(tmp_path: Path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(spec_example()).encode())
    assert load_constraint_set(path).constraints[0].name == "right elbow"


# ----------------------------------------------------------------------------- H-Anim names
# family clip: own names of (wrist, elbow, shoulder, ankle, skull base, root), right side for
# the arm and left for the ankle, as the family writes them.
FAMILIES = {
    "poser": ("cmu_05_11_dance_pirouette.bvh", "rHand rForeArm rShldr lFoot head hip"),
    "cmu": ("cmu_01_01_jump.bvh", "RightHand RightForeArm RightArm LeftFoot Head Hips"),
    "mixamo": (
        "mixamo_style_fingers_freebvh.bvh",
        "mixamorig:RightHand mixamorig:RightForeArm mixamorig:RightArm mixamorig:LeftFoot "
        "mixamorig:Head mixamorig:Hips",
    ),
    "biovision": (
        "mocapbank_19joints_crlf.bvh",
        "RightWrist RightElbow RightShoulder LeftAnkle Head Hips",
    ),
    "bandai": ("bandai_walk_normal_001.bvh", "Hand_R LowerArm_R UpperArm_R Foot_L Head Hips"),
    "lafan": (
        "geno_lafan1_resolved_bind_fingers.bvh",
        "RightHand RightForeArm RightArm LeftFoot Head Hips",
    ),
}
HANIM_11 = ("r_wrist", "r_elbow", "r_shoulder", "l_ankle", "skullbase", "HumanoidRoot")
HANIM_20 = ("r_radiocarpal", "r_elbow", "r_shoulder", "l_talocrural", "skullbase", "humanoid_root")


def full_set(wrist, elbow, shoulder, ankle, skull, root) -> str:
    """Every place a joint name may stand: effector, goal frame, recruit list, limit keys."""
    goal = {"kind": "position", "target": [0, 1, 0], "frame": ankle, "timing": [0, 0, 1, 1]}
    doc = doc_with(
        constraint("hand", effector=wrist, recruit=[shoulder, elbow], goals=[goal]),
        constraint("head", effector=skull, recruit=[root], priority=2),
        joint_limits={elbow: {"Xrotation": [-150, 0]}},
    )
    return json.dumps(doc)


def bound_names(clip, text: str):
    bound = bind_constraint_set(parse_constraint_set(text, FILE), clip)
    names = clip.skeleton.names
    hand, head = bound.constraints
    limited = sorted(names[int(clip.skeleton.channel_joint[c])] for c in bound.limits)
    return (
        names[hand.effector],
        [names[j] for j in hand.recruit_joints],
        names[hand.goals[0].frame],
        names[head.effector],
        [names[j] for j in head.recruit_joints],
        limited,
    )


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_hanim_11_and_20_names_work_wherever_a_joint_name_does(family):
    file, own = FAMILIES[family]
    clip = read_bvh(SHARED_BVH / file)
    wrist, elbow, shoulder, ankle, skull, root = own.split()
    expected = (wrist, [shoulder, elbow], ankle, skull, [root], [elbow])
    assert bound_names(clip, full_set(*own.split())) == expected
    assert bound_names(clip, full_set(*HANIM_11)) == expected
    assert bound_names(clip, full_set(*HANIM_20)) == expected


def test_one_set_applies_to_every_family():
    """The point of H-Anim names: a set made on one character binds on the others."""
    text = json.dumps(spec_example())
    for file, own in FAMILIES.values():
        clip = read_bvh(SHARED_BVH / file)
        (c,) = bind_constraint_set(parse_constraint_set(text, FILE), clip).constraints
        assert clip.skeleton.names[c.effector] == own.split()[1], file
