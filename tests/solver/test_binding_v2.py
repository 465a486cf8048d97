"""Binding v2 constraints to clips (constraint-set-v2.md): orientation, aim and centre-of-mass
tasks, rotation goals, masses by name, on real clips of several naming families."""

from __future__ import annotations

import copy
import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.clip import Clip
from solver.errors import ConstraintSetError
from solver.files.bvh import read_bvh
from solver.kinematics import forward_kinematics, point_in_joint
from solver.names.hanim import hanim_names
from solver.sets.binding import bind_constraint_set, com_recruit, recruited_joints
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH, TEST_DATA

V2 = TEST_DATA / "sets" / "v2"
CLIPS = {
    "cmu": "cmu_01_01_jump.bvh",
    "poser": "cmu_05_11_dance_pirouette.bvh",
    "mixamo": "mixamo_style_fingers_freebvh.bvh",
    "bandai": "bandai_walk_normal_001.bvh",
    "lafan": "geno_lafan1_resolved_bind_fingers.bvh",
    "biovision": "mocapbank_19joints_crlf.bvh",
}


@pytest.fixture(scope="module", params=sorted(CLIPS))
def clip(request) -> Clip:
    return read_bvh(SHARED_BVH / CLIPS[request.param])


def _set(*constraints, **fields):
    doc = {"format": "defmove.constraints", "version": 2, "constraints": list(constraints)}
    return constraint_set_from_dict({**doc, **fields}, "set.json")


# One constraint of each v2 kind, as a set file holds it (`_constraint` copies one).
CONSTRAINTS = {
    "orientation": {
        "name": "palm",
        "effector": "l_wrist",
        "priority": 1,
        "constrain": "orientation",
        "goals": [
            {"kind": "orientation", "rotation": [0, 0, 0.6, 0.8], "timing": [0, 0, 1, 1]},
            {"kind": "turn", "rotation": [0, 0, 0, 1.0009], "timing": [1, 1, 2, 2]},
        ],
    },
    "aim": {
        "name": "look",
        "effector": "skullbase",
        "priority": 2,
        "constrain": {"aim": [0, 0, 3]},
        "goals": [{"kind": "position", "target": [0, 1, 2], "timing": [0, 0, 1, 1]}],
    },
    "centre of mass": {
        "name": "balance",
        "effector": "centre_of_mass",
        "priority": 1,
        "constrain": {"line": [0, 1, 0]},
    },
}


def _constraint(kind: str, **fields) -> dict:
    """A fresh copy of the JSON object of `CONSTRAINTS[kind]`, `fields` added or replaced."""
    return {**copy.deepcopy(CONSTRAINTS[kind]), **fields}


# ------------------------------------------------------------------------ orientation
def test_orientation_binds_identity_rows_and_unit_quaternions(clip):
    skel = clip.skeleton
    (c,) = bind_constraint_set(_set(_constraint("orientation", offset=[1, 2, 3])), clip).constraints
    wrist = hanim_names(skel.names).index("l_radiocarpal")
    assert c.task == "orientation" and c.effector == wrist
    assert np.array_equal(c.rows, np.eye(3)) and not c.offset.any()
    assert c.effector in c.recruit_joints  # its own rotation turns its frame
    assert set(skel.ancestors(c.effector)) <= set(c.recruit_joints)
    g0, g1 = c.goals
    assert (g0.kind, g1.kind) == ("orientation", "turn") and g0.value.shape == (4,)
    assert g0.value == pytest.approx([0, 0, 0.6, 0.8])
    assert np.linalg.norm(g1.value) == pytest.approx(1.0, abs=1e-15)
    assert not g0.value.flags.writeable


def test_orientation_recruit_n_includes_the_effector():
    clip = read_bvh(SHARED_BVH / CLIPS["cmu"])
    skel = clip.skeleton
    (c,) = bind_constraint_set(_set(_constraint("orientation", recruit=2)), clip).constraints
    assert c.recruit_joints == tuple(sorted((c.effector, *skel.ancestors(c.effector)[:2])))
    (c,) = bind_constraint_set(
        _set(_constraint("orientation", recruit=["LeftArm"])), clip
    ).constraints
    assert c.recruit_joints == (skel.names.index("LeftArm"),)  # a list is exactly that
    # The point task keeps v1's rule: a zero-offset effector is not recruited.
    point = recruited_joints(skel, c.effector, (0, 0, 0), 2)
    assert c.effector not in point


def test_orientation_goals_in_a_mobile_frame_resolve_the_frame():
    clip = read_bvh(SHARED_BVH / CLIPS["mixamo"])
    goals = _constraint("orientation")["goals"]
    for g in goals:
        g["frame"] = "humanoid_root"
    (c,) = bind_constraint_set(_set(_constraint("orientation", goals=goals)), clip).constraints
    assert {g.frame for g in c.goals} == {clip.skeleton.names.index("mixamorig:Hips")}


# ------------------------------------------------------------------------ aim
def test_aim_binds_a_unit_axis_and_zero_rows(clip):
    (c,) = bind_constraint_set(_set(_constraint("aim", offset=[0, 0.5, 0])), clip).constraints
    assert c.task == "aim" and c.rows.shape == (2, 3) and not c.rows.any()
    assert c.aim_axis == pytest.approx([0, 0, 1]) and not c.aim_axis.flags.writeable
    assert c.offset == pytest.approx([0, 0.5, 0])  # the effector point, clip units
    assert c.effector in c.recruit_joints
    assert c.goals[0].kind == "position" and c.goals[0].value == pytest.approx([0, 1, 2])


def test_aim_lengths_are_converted_to_clip_units():
    clip = read_bvh(SHARED_BVH / CLIPS["cmu"])  # CMU units
    bound = bind_constraint_set(_set(_constraint("aim", offset=[0, 0.1, 0]), units="m"), clip)
    (c,) = bound.constraints
    assert c.offset[1] == pytest.approx(0.1 * bound.set_to_clip)
    assert c.goals[0].value == pytest.approx(np.array([0, 1, 2]) * bound.set_to_clip)
    assert c.aim_axis == pytest.approx([0, 0, 1])  # a direction: no unit


# ------------------------------------------------------------------------ centre of mass
def test_centre_of_mass_binds_to_the_root_with_weights_summing_to_one(clip):
    skel = clip.skeleton
    (c,) = bind_constraint_set(_set(_constraint("centre of mass")), clip).constraints
    assert c.task == "com" and c.effector == skel.roots[0] and not c.offset.any()
    assert c.rows.shape == (2, 3)  # a line: as in v1
    assert c.com_weights.sum() == pytest.approx(1.0, abs=1e-12) and (c.com_weights > 0).all()
    assert c.com_points.shape == (len(c.com_joints), 3) == (c.com_weights.size, 3)
    rotating = {j for j in range(skel.n_joints) if skel.rotation_columns[j]}
    assert set(c.recruit_joints) == rotating | set(skel.roots)
    assert c.recruit_joints == com_recruit(skel)


def test_centre_of_mass_recruit_list_and_other_spelling():
    clip = read_bvh(SHARED_BVH / CLIPS["poser"])
    skel = clip.skeleton
    cset = _set(
        _constraint(
            "centre of mass", effector="center_of_mass", recruit=["l_hip", "hip"], constrain="point"
        )
    )
    (c,) = bind_constraint_set(cset, clip).constraints
    assert c.recruit_joints == tuple(sorted((skel.names.index("lThigh"), skel.names.index("hip"))))
    assert np.array_equal(c.rows, np.eye(3))


def test_masses_override_binds_midpoints_and_matches_fk():
    clip = read_bvh(SHARED_BVH / CLIPS["cmu"])
    skel = clip.skeleton
    cset = _set(_constraint("centre of mass"), masses={"l_hip": 3.0, "LeftLeg": 1.0})
    (c,) = bind_constraint_set(cset, clip).constraints
    thigh, shin = skel.names.index("LeftUpLeg"), skel.names.index("LeftLeg")
    assert c.com_joints == (thigh, shin) and c.com_weights == pytest.approx([0.75, 0.25])
    pose = forward_kinematics(skel, clip.channels[:5])
    foot = skel.names.index("LeftFoot")
    knee_w, foot_w = pose.p_world[:, shin], pose.p_world[:, foot]
    hip_w = pose.p_world[:, thigh]
    expected = 0.75 * (hip_w + knee_w) / 2 + 0.25 * (knee_w + foot_w) / 2
    got = sum(
        w * point_in_joint(pose, j, p)
        for j, p, w in zip(c.com_joints, c.com_points, c.com_weights, strict=True)
    )
    assert got == pytest.approx(expected, abs=1e-9)


def test_an_unknown_mass_joint_is_refused_with_the_closest_names():
    clip = read_bvh(SHARED_BVH / CLIPS["cmu"])
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(
            _set(_constraint("centre of mass"), masses={"l_hip": 1, "LeftUpLegg": 2}), clip
        )
    assert info.value.json_path == "masses.LeftUpLegg"
    assert "LeftUpLeg" in info.value.suggestions
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(_set(masses={"l_hip": 1, "LeftUpLeg": 2}), clip)  # no com: still
    assert info.value.json_path == "masses.LeftUpLeg" and "same joint" in str(info.value)


def _unnamed_clip() -> Clip:
    pos = ("Xposition", "Yposition", "Zposition")
    rot = ("Zrotation", "Xrotation", "Yrotation")
    skel = Skeleton(
        [
            Joint("alpha", -1, (0.0, 0.0, 0.0), pos + rot),
            Joint("beta", 0, (0.0, 3.0, 0.0), rot),
            Joint("gamma", 1, (0.0, 4.0, 0.0), rot, ((0.0, 2.0, 0.0),)),
        ]
    )
    return Clip(skel, np.zeros((3, skel.n_channels)), 1 / 30, source="unnamed.bvh")


def test_skeleton_without_hanim_names_binds_with_a_warning_once(caplog):
    clip = _unnamed_clip()
    with caplog.at_level(logging.WARNING):
        (c,) = bind_constraint_set(_set(_constraint("centre of mass")), clip).constraints
        bind_constraint_set(_set(_constraint("centre of mass")), clip)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and warnings[0].startswith("unnamed.bvh: ")
    assert "bone length" in warnings[0]
    assert c.com_weights == pytest.approx([3 / 9, 4 / 9, 2 / 9])
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        bind_constraint_set(
            _set(_constraint("centre of mass"), masses={"alpha": 1}), _unnamed_clip()
        )
        bind_constraint_set(
            _set(_constraint("aim", effector="gamma")), _unnamed_clip()
        )  # no com: no word
    assert not caplog.records


def test_a_refused_set_gives_no_centre_of_mass_warning_first(caplog):
    # The clip is refused over another constraint's joint: a warning about how its centre of
    # mass would be weighed, printed before the refusal, speaks of an edit that never happens.
    doc = [_constraint("centre of mass"), _constraint("aim", effector="l_ankle")]
    with caplog.at_level(logging.WARNING), pytest.raises(ConstraintSetError, match="l_ankle"):
        bind_constraint_set(_set(*doc), _unnamed_clip())
    assert not caplog.records, [r.getMessage() for r in caplog.records]


ALWAYS = [0, 0, 1, 1]


def _own_frame_warnings(caplog, constraint: dict) -> list[str]:
    """The warnings of binding a set of `constraint` on a fresh copy of the pirouette clip."""
    clip = read_bvh(SHARED_BVH / CLIPS["poser"])  # fresh: warn_once is per clip
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        bind_constraint_set(_set(constraint), clip)
    return [r.getMessage() for r in caplog.records if "own frame" in r.getMessage()]


@pytest.mark.parametrize(
    ("constraint", "warned"),
    [
        # A point goal in its effector's frame moves with it: 186 units away on every frame.
        ({"goals": [{"kind": "position", "target": [10, 160, 95]}]}, True),
        ({"goals": [{"kind": "offset", "offset": [0, 5, 0]}]}, True),
        # The effector point itself, or an offset of zero: met already, nothing to say.
        ({"offset": [1, 2, 3], "goals": [{"kind": "position", "target": [1, 2, 3]}]}, False),
        ({"goals": [{"kind": "offset", "offset": [0, 0, 0]}]}, False),
        # A plane or a line is met by turning the joint: it may be meant.
        (
            {
                "constrain": {"plane": [0, 1, 0]},
                "goals": [{"kind": "position", "target": [9, 9, 9]}],
            },
            False,
        ),
        (
            {
                "constrain": {"line": [0, 1, 0]},
                "goals": [{"kind": "position", "target": [9, 9, 9]}],
            },
            False,
        ),
        # An orientation or a turn relative to the joint's own frame: never met unless none.
        (
            {
                "constrain": "orientation",
                "goals": [{"kind": "orientation", "rotation": [0, 0, 0.6, 0.8]}],
            },
            True,
        ),
        (
            {"constrain": "orientation", "goals": [{"kind": "turn", "rotation": [0, 0.6, 0, 0.8]}]},
            True,
        ),
        (
            {
                "constrain": "orientation",
                "goals": [{"kind": "orientation", "rotation": [0, 0, 0, 1]}],
            },
            False,
        ),
        # An aim at a point fixed to the joint: never met unless on the axis; at the effector
        # point it has no direction (constraint-set-v2.md): defined, not warned of.
        (
            {"constrain": {"aim": [0, 0, 1]}, "goals": [{"kind": "position", "target": [0, 5, 0]}]},
            True,
        ),
        (
            {"constrain": {"aim": [0, 0, 1]}, "goals": [{"kind": "position", "target": [0, 0, 5]}]},
            False,
        ),
        (
            {"constrain": {"aim": [0, 0, 1]}, "goals": [{"kind": "position", "target": [0, 0, 0]}]},
            False,
        ),
    ],
)
def test_a_goal_in_its_own_effectors_frame_that_can_never_be_met_is_warned_of(
    caplog, constraint, warned
):
    goals = [{**g, "frame": "lForeArm", "timing": ALWAYS} for g in constraint["goals"]]
    doc = {"name": "c", "effector": "l_elbow", "priority": 1, **constraint, "goals": goals}
    warnings = _own_frame_warnings(caplog, doc)
    if not warned:
        assert warnings == []
        return
    assert len(warnings) == 1, warnings
    assert warnings[0].endswith(
        "set.json: constraints[0].goals[0]: the goal is in the effector's own frame "
        "('lForeArm' is 'l_elbow'), so it moves with the effector and can never be met; "
        'give "world" or another joint as its "frame"'
    ), warnings[0]
    # And with a world frame (or another joint) the same goal is not warned of.
    world = {**doc, "goals": [{**g, "frame": "lShldr"} for g in goals]}
    assert _own_frame_warnings(caplog, world) == []


# ------------------------------------------------------------------------ files
def test_v2_fixture_binds_on_clips_of_several_families(clip):
    bound = bind_constraint_set(load_constraint_set(V2 / "valid_v2_full.json"), clip, "cm")
    tasks = [c.task for c in bound.constraints]
    assert tasks == ["orientation", "aim", "com", "com", "orientation"]
    assert all(c.com_weights.sum() == pytest.approx(1.0) for c in bound.constraints[2:4])
    assert len(bound.constraints[2].com_joints) == 4  # the file's masses


def test_v1_sets_bind_to_point_tasks():
    clip = read_bvh(SHARED_BVH / CLIPS["cmu"])
    cset = constraint_set_from_dict(
        {
            "format": "defmove.constraints",
            "version": 1,
            "constraints": [{"name": "a", "effector": "l_wrist", "priority": 1}],
        }
    )
    (c,) = bind_constraint_set(cset, clip).constraints
    assert c.task == "point" and c.aim_axis is None and c.com_points is None


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=3).filter(any),
    st.integers(-200, 200),
)
def test_property_any_non_zero_aim_axis_binds_to_a_unit_vector(axis, exponent):
    clip = _unnamed_clip()
    scaled = [x * 10.0**exponent for x in axis]
    if not any(scaled) or not all(np.isfinite(scaled)):
        return
    cset = _set(_constraint("aim", effector="gamma", constrain={"aim": scaled}))
    (c,) = bind_constraint_set(cset, clip).constraints
    assert np.linalg.norm(c.aim_axis) == pytest.approx(1.0, abs=1e-12)
    assert c.aim_axis @ np.asarray(axis) > 0
