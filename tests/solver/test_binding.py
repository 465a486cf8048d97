"""Binding a constraint set to a clip: names (own and H-Anim), units, recruiting, rows, limits."""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.clip import Clip
from solver.errors import ConstraintSetError
from solver.files.bvh import read_bvh
from solver.files.units import clip_units
from solver.sets import binding
from solver.sets.binding import bind_constraint_set, constraint_rows, recruited_joints
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH, TEST_DATA, set_document, write_set_document
from tests.solver.skeletons import ZXY, right_arm_skeleton

SETS = TEST_DATA / "sets"
REPO = Path(__file__).resolve().parents[2]


def _skeleton() -> Skeleton:
    """The arm skeleton with a forearm lacking Yrotation, an End Site on the hand and a shin
    that turns about X only (channels a joint lacks, for the limit checks)."""
    return right_arm_skeleton(
        forearm_channels=("Zrotation", "Xrotation"), hand_end_site=(-8.0, 0.0, 0.0), shin=True
    )


def _clip(frames: int = 5) -> Clip:
    skel = _skeleton()
    rng = np.random.default_rng(0)
    return Clip(skel, rng.normal(0.0, 10.0, (frames, skel.n_channels)), 1 / 30)


def _set(**fields) -> ConstraintSet:
    return constraint_set_from_dict(set_document(**fields), "test.json")


def _one(**constraint) -> ConstraintSet:
    return _set(constraints=[{"name": "c", "priority": 1, **constraint}])


@pytest.fixture(scope="module")
def pirouette() -> Clip:
    return read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")


# ------------------------------------------------------------------------ names and indices
def test_full_file_binds_with_own_names():
    clip = _clip()
    names = clip.skeleton.names
    bound = bind_constraint_set(load_constraint_set(SETS / "valid_full.json"), clip, "cm")
    hand, foot, hips = bound.constraints
    assert names[hand.effector] == "RHand" and names[foot.effector] == "RShin"
    assert hand.goals[0].frame == names.index("RArm") and hand.goals[1].frame == -1
    assert (hand.priority, foot.priority, hips.priority) == (2, 1, 1)
    assert hand.hold_when_inactive is False and hips.hold_when_inactive is True
    assert hand.goals[0].timing == (0.0, 0.0, 0.3, 0.3)
    assert [g.kind for g in hand.goals] == ["position", "offset"]
    assert bound.preserve_joint_angles is False
    for array in (hand.offset, hand.rows, hand.goals[0].value):
        assert not array.flags.writeable


def test_hanim_names_resolve_on_the_pirouette_clip(pirouette):
    names = pirouette.skeleton.names
    cset = load_constraint_set(SETS / "spec_example.json")
    cset = dataclasses.replace(
        cset,
        constraints=(
            dataclasses.replace(
                cset.constraints[0],
                goals=(dataclasses.replace(cset.constraints[0].goals[0], frame="r_shoulder"),),
            ),
        ),
    )
    bound = bind_constraint_set(cset, pirouette)
    (c,) = bound.constraints
    assert names[c.effector] == "rForeArm"
    assert names[c.goals[0].frame] == "rShldr"
    ((column, limit),) = bound.limits.items()
    assert limit == (-150.0, 0.0)
    j = names.index("rForeArm")
    assert pirouette.skeleton.channel_joint[column] == j
    assert pirouette.skeleton.joints[j].channels[column - pirouette.skeleton.channel_start[j]] == (
        "Xrotation"
    )
    # The own name binds to the same joint.
    own = _one(effector="rForeArm", recruit=["rShldr", "r_shoulder"])
    with pytest.raises(ConstraintSetError, match="same joint") as info:
        bind_constraint_set(own, pirouette)
    assert info.value.json_path == "constraints[0].recruit[1]"


@pytest.mark.parametrize(
    ("cset", "where"),
    [
        (_one(effector="RHnad"), "constraints[0].effector"),
        (
            _one(
                effector="RHand",
                goals=[{"kind": "offset", "offset": [0, 0, 0], "frame": "RAm", "timing": [0] * 4}],
            ),
            "constraints[0].goals[0].frame",
        ),
        (_one(effector="RHand", recruit=["Spine", "RForArm"]), "constraints[0].recruit[1]"),
        (_set(joint_limits={"RForeArmm": {"Xrotation": [0, 1]}}), "joint_limits.RForeArmm"),
    ],
)
def test_unknown_joint_names_are_refused_with_suggestions(cset, where):
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(cset, _clip())
    err = info.value
    assert err.json_path == where and err.path == "test.json"
    assert err.suggestions, "no closest names offered"
    wrong = str(err).split("unknown joint ")[1].split("'")[1]
    assert err.suggestions[0] in {"RHand", "RArm", "RForeArm"}, (wrong, err.suggestions)
    assert str(err).startswith(f"test.json: {where}: unknown joint")


def test_unknown_hanim_like_name_on_real_clip(pirouette):
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(_one(effector="r_elbw"), pirouette, path="mine.json")
    assert "r_elbow" in info.value.suggestions
    assert str(info.value).startswith("mine.json: constraints[0].effector: ")


def test_an_unknown_joint_without_close_names_lists_the_clips_joints(pirouette):
    # Nothing looks like "l_ankle" on a two-joint chain: the message still says what the
    # valid names are (a short skeleton's all, a long one's first few) and how to see them all.
    two = read_bvh(SHARED_BVH / "simple_2joints.bvh")
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(_one(effector="l_ankle"), two)
    err = str(info.value)
    assert not info.value.suggestions
    joints = ", ".join(repr(n) for n in two.skeleton.names)
    assert f"the clip's 2 joints: {joints}" in err, err
    assert f"defmove info {two.source}" in err, err
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(_one(effector="ZZZZZZZ"), pirouette)
    err = str(info.value)
    first = ", ".join(repr(n) for n in pirouette.skeleton.names[:8])
    assert f"the clip's {pirouette.skeleton.n_joints} joints begin {first}, ..." in err, err
    assert f"defmove info {pirouette.source}" in err, err


# ------------------------------------------------------------------------ units
def test_clip_units_set_is_not_scaled():
    cset = _one(
        effector="RHand",
        offset=[1, 2, 3],
        goals=[{"kind": "position", "target": [4, 5, 6], "timing": [0, 1, 2, 3]}],
    )
    bound = bind_constraint_set(cset, _clip(), clip_units="mm")
    assert bound.set_to_clip == 1.0
    np.testing.assert_array_equal(bound.constraints[0].offset, [1, 2, 3])
    np.testing.assert_array_equal(bound.constraints[0].goals[0].value, [4, 5, 6])


@pytest.mark.parametrize(
    ("set_units", "clip_units", "factor"),
    [("m", "cm", 100.0), ("cm", "m", 0.01), ("mm", "in", 0.001 / 0.0254), ("in", "in", 1.0)],
)
def test_lengths_convert_to_clip_units(set_units, clip_units, factor):
    cset = _set(
        units=set_units,
        constraints=[
            {
                "name": "c",
                "effector": "RHand",
                "priority": 1,
                "offset": [1, 0, -2],
                "goals": [
                    {"kind": "position", "target": [0.5, 1, 0], "timing": [0, 1, 2, 3]},
                    {"kind": "offset", "offset": [0, 0, 3], "timing": [1, 2, 3, 4]},
                ],
            }
        ],
    )
    bound = bind_constraint_set(cset, _clip(), clip_units=clip_units)
    assert bound.set_to_clip == pytest.approx(factor, rel=1e-12)
    c = bound.constraints[0]
    np.testing.assert_allclose(c.offset, np.array([1, 0, -2]) * factor, rtol=1e-12)
    np.testing.assert_allclose(c.goals[0].value, np.array([0.5, 1, 0]) * factor, rtol=1e-12)
    np.testing.assert_allclose(c.goals[1].value, np.array([0, 0, 3]) * factor, rtol=1e-12)
    assert c.goals[1].timing == (1.0, 2.0, 3.0, 4.0)  # seconds are not lengths


def test_units_are_detected_from_the_clip(pirouette):
    # The pirouette clip is in centimetres (hip height about 85).
    cset = _set(units="m", constraints=[{"name": "w", "effector": "r_wrist", "priority": 1}])
    bound = bind_constraint_set(cset, pirouette)
    assert bound.set_to_clip == pytest.approx(100.0)


# ------------------------------------------------------------------------ recruiting
def _recruit(effector: str, offset=(0.0, 0.0, 0.0), recruit="root") -> list[str]:
    clip = _clip()
    cset = _one(effector=effector, offset=list(offset), recruit=recruit)
    (c,) = bind_constraint_set(cset, clip).constraints
    return [clip.skeleton.names[j] for j in c.recruit_joints]


DEMO_SETS = sorted((REPO / "resources").glob("demo_*.json"))
# The human clips of the shared data, by their detected unit (and up axis where it is not Y).
CM_CLIPS = [
    "bandai2_raise-up-right-hand_normal_001.bvh",
    "bandai_dance-short_normal_001.bvh",
    "bandai_run_normal_001.bvh",
    "bandai_walk_normal_001.bvh",
    "cmu_05_11_dance_pirouette.bvh",
    "geno_lafan1_resolved_bind_fingers.bvh",
    "mixamo_style_fingers_freebvh.bvh",
    "mocapbank_19joints_crlf.bvh",
    "pybvh_test2_yxz_crlf.bvh",
]
OTHER_UNIT_CLIPS = [
    "cmu_01_01_jump.bvh",  # cmu
    "cmu_131_03_hop_meters.bvh",  # m
    "cmu_jumping_jacks_30fps.bvh",  # cmu
    "fair1_jumping_zup.bvh",  # in, Z up
    "pfnn_hierarchy_meters_crlf.bvh",  # m
    "pymo_av_8walk_xyz.bvh",  # in
]


def _far_warnings(caplog, cset, clip) -> list[str]:
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        bind_constraint_set(cset, clip)
    return [r.getMessage() for r in caplog.records if "figure's size" in r.getMessage()]


@pytest.mark.parametrize("name", [*CM_CLIPS, "demo"])
def test_demo_sets_on_clips_of_their_units_give_no_far_target_warning(caplog, name):
    clip = read_bvh(REPO / "resources" / "demo_dance.bvh" if name == "demo" else SHARED_BVH / name)
    for path in DEMO_SETS:
        assert _far_warnings(caplog, load_constraint_set(path), clip) == [], path.name


@pytest.mark.parametrize("name", OTHER_UNIT_CLIPS)
def test_a_set_in_clip_units_far_off_another_units_clip_is_warned_of(caplog, name):
    # demo_constraints' targets are centimetres in "clip" units: on a clip in metres the elbow's
    # target is 160 m up, on one in inches 4 m; on a Z-up clip "up" is its Y, 4 m sideways. The
    # set records no up axis: only a warning can say so, once per clip.
    clip = read_bvh(SHARED_BVH / name)
    cset = load_constraint_set(REPO / "resources" / "demo_constraints.json")
    warnings = _far_warnings(caplog, cset, clip)
    assert len(warnings) == 1, warnings
    assert warnings[0].startswith(f"{clip.source}: {cset.source}: constraints[2].goals[0].target ")
    assert "(and 1 more)" in warnings[0] and '"units": "clip"' in warnings[0], warnings[0]
    assert _far_warnings(caplog, cset, clip) == []  # once per clip
    # demo_reach in "cm" is converted: no warning on any clip of another unit.
    assert (
        _far_warnings(caplog, load_constraint_set(REPO / "resources" / "demo_reach.json"), clip)
        == []
    )


def _farthest(monkeypatch, cset, clip) -> float:
    """How far, in figure sizes, the set's farthest world target lies beyond every point the
    figure reaches (negative: within), as `far_world_targets` measures it."""
    monkeypatch.setattr(binding, "FAR_TARGET_SIZES", -math.inf)  # every target, none left out
    far = binding.far_world_targets(bind_constraint_set(cset, clip).constraints, clip)
    return max(sizes for _, _, sizes in far)


def test_another_up_axis_in_the_same_units_is_not_told_apart(monkeypatch):
    # The documented limit (docs/cli.md): demo_constraints, made on a Y-up clip in cm, lies at
    # most 0.62 figure sizes beyond the figure on the shared Y-up clips in cm, and 0.75 on a
    # Z-up clip in cm (its "heights" sideways, its depths within the figure's height): no
    # threshold between the two is safe, so the far-target warning (1 figure size) says
    # nothing of it.
    cset = load_constraint_set(REPO / "resources" / "demo_constraints.json")
    same = [_farthest(monkeypatch, cset, read_bvh(SHARED_BVH / name)) for name in CM_CLIPS]
    zup = read_bvh(TEST_DATA / "orientation" / "zup_60_joints.bvh")
    assert (clip_units(zup).name, clip_units(zup).up) == ("cm", "z")
    assert max(same) == pytest.approx(0.62, abs=0.005)
    assert _farthest(monkeypatch, cset, zup) == pytest.approx(0.75, abs=0.005)
    monkeypatch.undo()
    assert binding.far_world_targets(bind_constraint_set(cset, zup).constraints, zup) == []


def test_binding_detects_the_clips_units_once_and_only_when_needed(monkeypatch, caplog):
    # A set in cm with a target 500 m up on a 3-joint chain (assumed metres): the factor and the
    # far target's warning both need the clip's units, detected once (the warning detected them
    # again); a set in "clip" units with no far target needs them not at all.
    calls: list[str | None] = []
    real = binding.detect_clip_units

    def counted(clip, **overrides):
        calls.append(clip.source)
        return real(clip, **overrides)

    monkeypatch.setattr(binding, "detect_clip_units", counted)
    clip = read_bvh(TEST_DATA / "chain3.bvh")
    shin = {"name": "c", "effector": "Shin", "priority": 1}
    goal = {"kind": "position", "target": [0, 50000, 0], "timing": [0, 0, 0.1, 0.1]}
    far = _set(units="cm", constraints=[{**shin, "goals": [goal]}])
    warnings = _far_warnings(caplog, far, clip)
    assert calls == [clip.source]
    assert len(warnings) == 1 and warnings[0].endswith(
        '(the set: "units": "cm", no up axis recorded; the clip: m, y up)'
    ), warnings
    calls.clear()
    bind_constraint_set(_set(constraints=[shin]), clip)
    assert calls == []


def test_a_refused_set_logs_no_warning_and_the_set_that_binds_every_one(caplog):
    # The units guessed on a 2-joint chain (a set in cm asks for them) are warned of only once
    # the whole set has bound: not before its refusal (the editor's first try), then once, when
    # the set mended binds to the same clip.
    clip = read_bvh(SHARED_BVH / "simple_2joints.bvh")
    refused = load_constraint_set(REPO / "resources" / "demo_reach.json")
    with caplog.at_level(logging.WARNING), pytest.raises(ConstraintSetError, match="l_talocrural"):
        bind_constraint_set(refused, clip)
    assert caplog.records == []
    mended = dataclasses.replace(
        refused,
        constraints=tuple(dataclasses.replace(c, effector="End") for c in refused.constraints[:1]),
    )
    for _ in range(2):  # once per clip
        with caplog.at_level(logging.WARNING):
            bind_constraint_set(mended, clip)
    assert [r.getMessage() for r in caplog.records] == [
        f"{clip.source}: 2 joints: too few to judge units, assumed metres"
    ]


def test_recruit_root():
    assert _recruit("RHand") == ["Hips", "Spine", "RArm", "RForeArm"]
    # A non-zero offset: the effector's own rotation moves the point.
    assert _recruit("RHand", offset=(0, 0, 1)) == ["Hips", "Spine", "RArm", "RForeArm", "RHand"]
    # The root itself: its translation moves it.
    assert _recruit("Hips") == ["Hips"]
    assert _recruit("RShin") == ["Hips", "RThigh"]


def test_recruit_nearest_ancestors():
    assert _recruit("RHand", recruit=2) == ["RArm", "RForeArm"]
    assert _recruit("RHand", offset=(1, 0, 0), recruit=2) == ["RArm", "RForeArm", "RHand"]
    assert _recruit("RHand", recruit=0) == []
    # N beyond the root is clamped to the whole chain.
    assert _recruit("RHand", recruit=99) == _recruit("RHand", recruit="root")
    assert _recruit("Hips", recruit=3) == ["Hips"]  # the root effector moves by translation


def test_recruit_list_is_exactly_those_joints():
    assert _recruit("RHand", recruit=["RThigh", "Spine"]) == ["Spine", "RThigh"]
    assert _recruit("RHand", offset=(1, 1, 1), recruit=["RArm"]) == ["RArm"]
    assert _recruit("RHand", recruit=[]) == []


def test_recruited_joints_of_a_root_without_translation():
    skel = Skeleton([Joint("a", -1, (0, 0, 0), ZXY), Joint("b", 0, (1, 0, 0), ZXY)])
    assert recruited_joints(skel, 0, (0, 0, 0), "root") == (0,)
    assert recruited_joints(skel, 0, (0, 0, 0), 2) == ()  # its rotation cannot move its origin
    assert recruited_joints(skel, 1, (0, 0, 0), 1) == (0,)


# ------------------------------------------------------------------------ rows
def test_rows_of_each_constraint_kind():
    clip = _clip()
    cset = _set(
        constraints=[
            {"name": "p", "effector": "RHand", "priority": 1},
            {"name": "n", "effector": "RHand", "priority": 1, "constrain": {"plane": [0, 0, -4]}},
            {"name": "l", "effector": "RHand", "priority": 1, "constrain": {"line": [3, 4, 0]}},
        ]
    )
    point, plane, line = bind_constraint_set(cset, clip).constraints
    np.testing.assert_array_equal(point.rows, np.eye(3))
    np.testing.assert_allclose(plane.rows, [[0, 0, -1]], atol=1e-15)
    assert line.rows.shape == (2, 3)
    np.testing.assert_allclose(line.rows @ line.rows.T, np.eye(2), atol=1e-14)
    np.testing.assert_allclose(line.rows @ [0.6, 0.8, 0.0], [0, 0], atol=1e-14)


_component = st.floats(-1e150, 1e150, allow_nan=False, allow_infinity=False)


@settings(max_examples=80, deadline=None)
@given(st.tuples(_component, _component, _component).filter(lambda v: max(map(abs, v)) > 1e-150))
def test_rows_are_orthonormal_for_any_direction(v):
    d = np.array(v) / np.abs(v).max()
    d /= np.linalg.norm(d)
    plane = constraint_rows("plane", v)
    np.testing.assert_allclose(plane, [d], atol=1e-12)
    line = constraint_rows("line", v)
    np.testing.assert_allclose(line @ line.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(line @ d, [0, 0], atol=1e-12)


# ------------------------------------------------------------------------ limits
def _column_name(skel: Skeleton, column: int) -> tuple[str, str]:
    j = int(skel.channel_joint[column])
    return skel.names[j], skel.joints[j].channels[column - int(skel.channel_start[j])]


def test_limits_map_to_channel_columns():
    clip = _clip()
    limits = bind_constraint_set(load_constraint_set(SETS / "valid_full.json"), clip, "cm").limits
    got = {_column_name(clip.skeleton, col): lim for col, lim in limits.items()}
    assert got == {
        ("RForeArm", "Xrotation"): (-150.0, 0.0),
        ("RForeArm", "Zrotation"): (-10.5, 10.5),
        ("Spine", "Yrotation"): (-30.0, 30.0),
    }


def test_limit_on_a_channel_the_joint_lacks_is_refused():
    cset = _set(joint_limits={"RShin": {"Xrotation": [-160, 0], "Yrotation": [-5, 5]}})
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(cset, _clip())
    assert info.value.json_path == "joint_limits.RShin.Yrotation"
    assert "no Yrotation channel" in str(info.value) and "Xrotation" in str(info.value)


def test_limit_with_min_above_max_is_refused_at_binding_too():
    # A set built in code (the editor) never went through the file checks.
    cset = ConstraintSet(joint_limits={"RShin": {"Xrotation": (10.0, -10.0)}})
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(cset, _clip(), path="edit.json")
    assert info.value.json_path == "joint_limits.RShin.Xrotation"
    assert str(info.value).startswith("edit.json: ")


def test_two_names_limiting_the_same_channel_are_refused(pirouette):
    cset = _set(
        joint_limits={"rForeArm": {"Xrotation": [-150, 0]}, "r_elbow": {"Xrotation": [-100, 0]}}
    )
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(cset, pirouette)
    assert info.value.json_path == "joint_limits.r_elbow.Xrotation"
    assert "joint_limits.rForeArm.Xrotation" in str(info.value)


def test_bound_set_from_code_without_a_file():
    c = Constraint("c", "RHand", 1, goals=(Goal("position", (1.0, 2.0, 3.0), (0, 1, 2, 3)),))
    bound = bind_constraint_set(ConstraintSet(constraints=(c,)), _clip())
    assert bound.constraints[0].goals[0].frame == -1
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(
            ConstraintSet(constraints=(dataclasses.replace(c, effector="nope"),)), _clip()
        )
    assert info.value.path is None and info.value.json_path == "constraints[0].effector"


def test_error_names_the_file_it_was_loaded_from(tmp_path):
    path = write_set_document(
        tmp_path / "set.json", constraints=[{"name": "x", "effector": "Elbow", "priority": 1}]
    )
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(load_constraint_set(path), _clip())
    assert info.value.path == str(path) and str(info.value).startswith(str(path))
