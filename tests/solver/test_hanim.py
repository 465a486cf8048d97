"""H-Anim names: families of the shared BVH files, 1.1/2.0 resolution, suggestions, properties.

The expected tables below were written from reading each file's hierarchy (joint names, nesting
and offsets), not from the code's output.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.errors import InputError
from solver.names.hanim import (
    HANIM_1_1_TO_2_0,
    HANIM_2_0_NAMES,
    UnknownJointNameError,
    canonical_hanim,
    closest_names,
    detect_family,
    hanim_names,
    resolve_joint,
)
from tests.conftest import SHARED_BVH, shared_bvh_files

_JOINT_LINE = re.compile(r"^[ \t]*(?:ROOT|JOINT)[ \t]+(.+?)[ \t]*$", re.M)


def joint_names(path: Path) -> list[str]:
    """Joint names of a BVH file in file order, read with a regex (not with solver.files.bvh)."""
    text = path.read_bytes().decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    return _JOINT_LINE.findall(text)


def mapping(path: Path) -> dict[str, str | None]:
    names = joint_names(path)
    return dict(zip(names, hanim_names(names), strict=True))


# ---------------------------------------------------------------------------------------------
# The name tables themselves


def test_2_0_names_are_unique_and_use_the_2_0_spelling():
    assert len(HANIM_2_0_NAMES) == len(set(HANIM_2_0_NAMES)) == 146
    for name in ("humanoid_root", "sacroiliac", "l_radiocarpal", "r_talocrural", "vl5", "vt10"):
        assert name in HANIM_2_0_NAMES
    for old in ("HumanoidRoot", "l_wrist", "l_ankle", "l_thumb1", "r_index0"):
        assert old not in HANIM_2_0_NAMES


def test_1_1_names_map_to_2_0_names_one_to_one():
    assert set(HANIM_1_1_TO_2_0.values()) <= set(HANIM_2_0_NAMES)
    assert len(set(HANIM_1_1_TO_2_0.values())) == len(HANIM_1_1_TO_2_0)
    assert HANIM_1_1_TO_2_0["HumanoidRoot"] == "humanoid_root"
    assert HANIM_1_1_TO_2_0["l_wrist"] == "l_radiocarpal"
    assert HANIM_1_1_TO_2_0["r_ankle"] == "r_talocrural"
    assert HANIM_1_1_TO_2_0["l_thumb1"] == "l_carpometacarpal_1"
    assert HANIM_1_1_TO_2_0["l_index1"] == "l_metacarpophalangeal_2"
    assert HANIM_1_1_TO_2_0["r_pinky3"] == "r_carpal_distal_interphalangeal_5"
    for same in ("sacroiliac", "l_hip", "r_knee", "vl5", "vt10", "vc4", "skullbase", "l_elbow"):
        assert HANIM_1_1_TO_2_0[same] == same


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("HumanoidRoot", "humanoid_root"),
        ("humanoid_root", "humanoid_root"),
        ("l_wrist", "l_radiocarpal"),
        ("l_radiocarpal", "l_radiocarpal"),
        ("L_Ankle", "l_talocrural"),
        ("SKULLBASE", "skullbase"),
        ("l_sternoclavicular", "l_sternoclavicular"),
        ("LeftHand", None),
        ("l_hand", None),
        ("l_clavicle", None),  # an H-Anim segment, not a joint
        ("", None),
    ],
)
def test_canonical_hanim(name, expected):
    assert canonical_hanim(name) == expected


# ---------------------------------------------------------------------------------------------
# Each family of the shared files, with its main joints

# Two vocabularies most families share for the limbs; the same word names another joint in each.
_MIXAMO_LIMBS = {  # LeftShoulder is the clavicle, LeftArm the shoulder, LeftUpLeg the hip
    "LeftShoulder": "l_sternoclavicular",
    "RightShoulder": "r_sternoclavicular",
    "LeftArm": "l_shoulder",
    "RightArm": "r_shoulder",
    "LeftForeArm": "l_elbow",
    "RightForeArm": "r_elbow",
    "LeftHand": "l_radiocarpal",
    "RightHand": "r_radiocarpal",
    "LeftUpLeg": "l_hip",
    "RightUpLeg": "r_hip",
    "LeftLeg": "l_knee",
    "RightLeg": "r_knee",
    "LeftFoot": "l_talocrural",
    "RightFoot": "r_talocrural",
}
_BIOVISION_LIMBS = {  # LeftCollar is the clavicle, LeftShoulder the shoulder, LeftHip the hip
    "LeftCollar": "l_sternoclavicular",
    "RightCollar": "r_sternoclavicular",
    "LeftShoulder": "l_shoulder",
    "RightShoulder": "r_shoulder",
    "LeftElbow": "l_elbow",
    "RightElbow": "r_elbow",
    "LeftWrist": "l_radiocarpal",
    "RightWrist": "r_radiocarpal",
    "LeftHip": "l_hip",
    "RightHip": "r_hip",
    "LeftKnee": "l_knee",
    "RightKnee": "r_knee",
    "LeftAnkle": "l_talocrural",
    "RightAnkle": "r_talocrural",
}

_CMU_MB = {  # cgspeed MotionBuilder-friendly names: Mixamo's limb words
    **_MIXAMO_LIMBS,
    "Hips": "humanoid_root",
    "LowerBack": "vl5",
    "Spine1": "vt10",
    "Head": "skullbase",
    "LHipJoint": None,
    "RHipJoint": None,
    "LeftToeBase": "l_metatarsophalangeal_2",
    "LThumb": None,  # offset 0 from LeftHand: it turns about the wrist, not the thumb base
    "LeftFingerBase": None,
}
_CMU_MAX = {  # cgspeed 3ds-Max-friendly names: Biovision's limb words
    **_BIOVISION_LIMBS,
    "Hips": "humanoid_root",
    "lowerback": "vl5",
    "Chest2": "vt10",
    "lowerneck": "vc7",
    "Neck": "vc4",
    "Head": "skullbase",
    "LHipJoint": None,
    "lhand": None,  # the palm bone after the wrist, like CMU's LeftFingerBase
}
_BANDAI = {
    "joint_Root": None,  # floor-level trajectory joint above the pelvis
    "Hips": "humanoid_root",
    "Spine": "vl5",
    "Chest": "vt10",
    "Neck": "vc4",
    "Head": "skullbase",
    "Shoulder_L": "l_sternoclavicular",
    "Shoulder_R": "r_sternoclavicular",
    "UpperArm_L": "l_shoulder",
    "UpperArm_R": "r_shoulder",
    "LowerArm_L": "l_elbow",
    "LowerArm_R": "r_elbow",
    "Hand_L": "l_radiocarpal",
    "Hand_R": "r_radiocarpal",
    "UpperLeg_L": "l_hip",
    "UpperLeg_R": "r_hip",
    "LowerLeg_L": "l_knee",
    "LowerLeg_R": "r_knee",
    "Foot_L": "l_talocrural",
    "Foot_R": "r_talocrural",
    "Toes_L": "l_metatarsophalangeal_2",
}
_BIOVISION_19 = {
    **_BIOVISION_LIMBS,
    "Hips": "humanoid_root",
    "Chest": "vl5",
    "Chest2": "vt10",
    "Neck": "vc4",
    "Head": "skullbase",
}
_BIOVISION_23 = {
    **_BIOVISION_19,
    "Chest2": "vl3",
    "Chest3": "vl1",
    "Chest4": "vt10",
    "LeftToe": "l_metatarsophalangeal_2",
    "RightToe": "r_metatarsophalangeal_2",
}
_POSER = {  # Daz-friendly CMU 05_11: lButtock is the pelvis-to-hip bone, lThigh the hip
    "hip": "humanoid_root",
    "abdomen": "vl5",
    "chest": "vt10",
    "neck": "vc4",
    "head": "skullbase",
    "leftEye": "l_eyeball_joint",
    "lCollar": "l_sternoclavicular",
    "rCollar": "r_sternoclavicular",
    "lShldr": "l_shoulder",
    "rShldr": "r_shoulder",
    "lForeArm": "l_elbow",
    "rForeArm": "r_elbow",
    "lHand": "l_radiocarpal",
    "rHand": "r_radiocarpal",
    "lThumb1": "l_carpometacarpal_1",
    "lIndex1": "l_metacarpophalangeal_2",
    "lIndex2": "l_carpal_proximal_interphalangeal_2",
    "rMid1": "r_metacarpophalangeal_3",
    "lPinky2": "l_carpal_proximal_interphalangeal_5",
    "lButtock": None,
    "rButtock": None,
    "lThigh": "l_hip",
    "rThigh": "r_hip",
    "lShin": "l_knee",
    "rShin": "r_knee",
    "lFoot": "l_talocrural",
    "rFoot": "r_talocrural",
}
_MIXAMO = {  # Mixamo's own files: every name after the "mixamorig:" prefix
    f"mixamorig:{name}": hanim
    for name, hanim in {
        **_MIXAMO_LIMBS,
        "Hips": "humanoid_root",
        "Spine": "vl5",
        "Spine1": "vl1",
        "Spine2": "vt10",
        "Neck": "vc4",
        "Head": "skullbase",
        "HeadTop_End": None,
        "LeftEye": "l_eyeball_joint",
        "LeftHandThumb1": "l_carpometacarpal_1",
        "LeftHandThumb3": "l_carpal_interphalangeal_1",
        "LeftHandIndex1": "l_metacarpophalangeal_2",
        "RightHandMiddle3": "r_carpal_distal_interphalangeal_3",
        "LeftToeBase": "l_metatarsophalangeal_2",
    }.items()
}
_GENO = {  # LaFAN1-resolved: 4 spine joints, 2 neck joints, *4 finger tips and *End helpers
    **_MIXAMO_LIMBS,
    "Hips": "humanoid_root",
    "Spine": "vl5",
    "Spine3": "vt10",
    "Neck": "vc7",
    "Neck1": "vc4",
    "Head": "skullbase",
    "HeadEnd": None,
    "LeftHandIndex1": "l_metacarpophalangeal_2",
    "LeftHandIndex4": None,
    "RightHandThumb2": "r_metacarpophalangeal_1",
    "LeftForeArmEnd": None,
    "LeftUpLegEnd": None,
}
_FAIR1 = {  # AnimatedDrawings fair1: Mixamo words without prefix, four spine joints
    **_MIXAMO_LIMBS,
    "Hips": "humanoid_root",
    "Spine": "vl5",
    "Spine3": "vt10",
    "Neck": "vc4",
    "Head": "skullbase",
    "LeftHandEnd": None,
}
_PYMO = {  # PyMO: one spine joint carrying the head and the clavicles, no neck joint
    **_MIXAMO_LIMBS,
    "Hips": "humanoid_root",
    "Spine": "vl5",
    "Head": "skullbase",
    "LeftHand_End": None,
}

FILE_CASES = [
    ("cmu_01_01_jump.bvh", "cmu", {**_CMU_MB, "Spine": "vl1", "Neck": "vc7", "Neck1": "vc4"}),
    (
        "pfnn_hierarchy_meters_crlf.bvh",
        "cmu",
        {**_CMU_MB, "LeftHandIndex1": "l_metacarpophalangeal_2"},
    ),
    ("cmu_131_03_hop_meters.bvh", "cmu", _CMU_MAX),
    ("cmu_jumping_jacks_30fps.bvh", "cmu", _CMU_MAX),
    ("cmu_05_11_dance_pirouette.bvh", "poser", _POSER),
    ("bandai_dance-short_normal_001.bvh", "bandai", _BANDAI),
    ("bandai_walk_normal_001.bvh", "bandai", _BANDAI),
    ("bandai_run_normal_001.bvh", "bandai", _BANDAI),
    ("bandai2_raise-up-right-hand_normal_001.bvh", "bandai", _BANDAI),
    ("mocapbank_19joints_crlf.bvh", "biovision", _BIOVISION_19),
    ("pybvh_test2_yxz_crlf.bvh", "biovision", _BIOVISION_23),
    ("mixamo_style_fingers_freebvh.bvh", "mixamo", _MIXAMO),
    ("geno_lafan1_resolved_bind_fingers.bvh", "lafan", _GENO),
    ("fair1_jumping_zup.bvh", "mixamo", _FAIR1),
    ("pymo_av_8walk_xyz.bvh", "mixamo", _PYMO),
    ("frame_time_23976fps_2joints.bvh", "unknown", {"Hips": "humanoid_root", "Head": "skullbase"}),
    ("simple_2joints.bvh", "unknown", {"Base": None, "End": None}),
    ("sinusoidal_4joints_60fps.bvh", "unknown", dict.fromkeys(("base", "child1", "child3"))),
]


@pytest.mark.parametrize(("file", "family", "expected"), FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_shared_file_family_and_main_joints(file, family, expected):
    names = joint_names(SHARED_BVH / file)
    assert detect_family(names) == family
    got = mapping(SHARED_BVH / file)
    assert {own: got[own] for own in expected} == expected


def test_every_shared_file_is_covered_by_a_case():
    assert {p.name for p in shared_bvh_files()} == {c[0] for c in FILE_CASES}


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_no_two_joints_share_an_hanim_name(path):
    names = joint_names(path)
    mapped = [h for h in hanim_names(names) if h is not None]
    assert len(mapped) == len(set(mapped))
    assert set(mapped) <= set(HANIM_2_0_NAMES)


# ---------------------------------------------------------------------------------------------
# The same word in two families


def test_left_shoulder_is_the_clavicle_with_left_arm_and_the_shoulder_with_left_collar():
    mixamo_like = ["Hips", "Spine", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"]
    biovision = ["Hips", "Chest", "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist"]
    assert hanim_names(mixamo_like)[2] == "l_sternoclavicular"
    assert hanim_names(mixamo_like)[3] == "l_shoulder"
    assert hanim_names(biovision)[2] == "l_sternoclavicular"
    assert hanim_names(biovision)[3] == "l_shoulder"
    assert resolve_joint(mixamo_like, "l_shoulder") == 3
    assert resolve_joint(biovision, "l_shoulder") == 3


def test_ambiguous_word_without_a_family_maps_to_none():
    names = ["Hips", "LeftShoulder", "Head"]
    assert detect_family(names) == "unknown"
    assert hanim_names(names) == ["humanoid_root", None, "skullbase"]


# ---------------------------------------------------------------------------------------------
# Prefixes, case and separators


@pytest.mark.parametrize(
    "prefix", ["mixamorig:", "mixamorig1:", "mixamorig_", "Character1_", "Armature:", ""]
)
def test_prefixes_do_not_change_the_mapping(prefix):
    bare = [
        n.split(":", 1)[1] for n in joint_names(SHARED_BVH / "mixamo_style_fingers_freebvh.bvh")
    ]
    prefixed = [prefix + n for n in bare]
    assert hanim_names(prefixed) == hanim_names(bare)
    assert hanim_names(prefixed)[bare.index("LeftForeArm")] == "l_elbow"
    assert resolve_joint(prefixed, "l_wrist") == bare.index("LeftHand")


def test_case_and_separators_do_not_change_the_mapping():
    names = ["HIPS", "left_up_leg", "Left.Leg", "left-foot", "LEFT ARM", "left_fore_arm", "Spine"]
    assert hanim_names(names) == [
        "humanoid_root",
        "l_hip",
        "l_knee",
        "l_talocrural",
        "l_shoulder",
        "l_elbow",
        "vl5",
    ]


def test_biped_names_with_bip01_prefix():
    names = [
        "Bip01",
        "Bip01 Pelvis",
        "Bip01 Spine",
        "Bip01 Spine1",
        "Bip01 Neck",
        "Bip01 Head",
        "Bip01 HeadNub",
        "Bip01 L Clavicle",
        "Bip01 L UpperArm",
        "Bip01 L Forearm",
        "Bip01 L Hand",
        "Bip01 L Finger0",
        "Bip01 L Finger1",
        "Bip01 L Finger11",
        "Bip01 R Clavicle",
        "Bip01 R UpperArm",
        "Bip01 R Forearm",
        "Bip01 R Hand",
        "Bip01 L Thigh",
        "Bip01 L Calf",
        "Bip01 L Foot",
        "Bip01 L Toe0",
        "Bip01 R Thigh",
        "Bip01 R Calf",
        "Bip01 R Foot",
    ]
    assert detect_family(names) == "biped"
    expected = [
        "humanoid_root",
        "sacroiliac",
        "vl5",
        "vt10",
        "vc4",
        "skullbase",
        None,
        "l_sternoclavicular",
        "l_shoulder",
        "l_elbow",
        "l_radiocarpal",
        "l_carpometacarpal_1",
        "l_metacarpophalangeal_2",
        "l_carpal_proximal_interphalangeal_2",
        "r_sternoclavicular",
        "r_shoulder",
        "r_elbow",
        "r_radiocarpal",
        "l_hip",
        "l_knee",
        "l_talocrural",
        "l_metatarsophalangeal_2",
        "r_hip",
        "r_knee",
        "r_talocrural",
    ]
    assert hanim_names(names) == expected
    # Underscores instead of spaces, another number: the same skeleton.
    assert hanim_names([n.replace("Bip01", "Bip001").replace(" ", "_") for n in names]) == expected


def test_hanim_named_skeleton_maps_to_itself_in_2_0_form():
    names = ["HumanoidRoot", "sacroiliac", "l_hip", "l_knee", "l_ankle", "vl5", "skullbase",
             "l_shoulder", "l_elbow", "l_wrist", "hanim_r_radiocarpal"]  # fmt: skip
    assert detect_family(names) == "hanim"
    assert hanim_names(names) == [
        "humanoid_root",
        "sacroiliac",
        "l_hip",
        "l_knee",
        "l_talocrural",
        "vl5",
        "skullbase",
        "l_shoulder",
        "l_elbow",
        "l_radiocarpal",
        "r_radiocarpal",
    ]


# ---------------------------------------------------------------------------------------------
# Spine and neck by count


@pytest.mark.parametrize(
    ("count", "expected"),
    [
        (1, ["vl5"]),
        (2, ["vl5", "vt10"]),
        (3, ["vl5", "vl1", "vt10"]),
        (4, ["vl5", "vl3", "vl1", "vt10"]),
        (6, ["vl5", "vl4", "vl3", "vl1", "vt12", "vt10"]),
        (8, ["vl5", "vl4", "vl3", "vl1", "vt12", None, None, "vt10"]),
    ],
)
def test_spine_joints_named_by_count_chest_is_always_vt10(count, expected):
    spine = ["Spine"] + [f"Spine{i}" for i in range(1, count)]
    names = ["Hips", *spine, "Neck", "Head", "LeftShoulder", "LeftArm", "LeftUpLeg"]
    assert hanim_names(names)[1 : 1 + count] == expected


def test_two_neck_joints_are_neck_base_and_mid_neck():
    names = ["Hips", "Spine", "Spine1", "Neck", "Neck1", "Head", "LeftArm", "LeftUpLeg"]
    assert hanim_names(names)[3:6] == ["vc7", "vc4", "skullbase"]


# ---------------------------------------------------------------------------------------------
# resolve_joint and suggestions

_RESOLVE_FILES = [c for c in FILE_CASES if c[1] != "unknown"]


@pytest.mark.parametrize(
    ("file", "_family", "_expected"), _RESOLVE_FILES, ids=[c[0] for c in _RESOLVE_FILES]
)
def test_1_1_and_2_0_names_resolve_to_the_same_joint(file, _family, _expected):
    names = joint_names(SHARED_BVH / file)
    for old, new in [
        ("HumanoidRoot", "humanoid_root"),
        ("l_wrist", "l_radiocarpal"),
        ("r_wrist", "r_radiocarpal"),
        ("l_ankle", "l_talocrural"),
        ("r_ankle", "r_talocrural"),
        ("l_elbow", "l_elbow"),
        ("skullbase", "skullbase"),
    ]:
        index = resolve_joint(names, new)
        assert resolve_joint(names, old) == index
        assert hanim_names(names)[index] == new


def test_own_names_win_over_hanim_names_and_loose_own_names_resolve():
    names = joint_names(SHARED_BVH / "mixamo_style_fingers_freebvh.bvh")
    assert resolve_joint(names, "mixamorig:LeftHand") == names.index("mixamorig:LeftHand")
    assert resolve_joint(names, "LeftHand") == names.index("mixamorig:LeftHand")
    assert resolve_joint(names, "mixamorig1:left_hand") == names.index("mixamorig:LeftHand")


def test_unknown_name_raises_with_suggestions():
    names = joint_names(SHARED_BVH / "mocapbank_19joints_crlf.bvh")
    with pytest.raises(UnknownJointNameError) as info:
        resolve_joint(names, "LeftWirst")
    err = info.value
    assert isinstance(err, KeyError) and isinstance(err, InputError)
    assert err.name == "LeftWirst"
    assert err.suggestions[0] == "LeftWrist"
    assert 1 <= len(err.suggestions) <= 3
    assert "LeftWrist" in str(err)


def test_misspelt_hanim_name_suggests_the_hanim_names_present():
    names = joint_names(SHARED_BVH / "bandai_walk_normal_001.bvh")
    with pytest.raises(UnknownJointNameError) as info:
        resolve_joint(names, "l_wirst")
    assert "l_wrist" in info.value.suggestions
    for s in info.value.suggestions:
        resolve_joint(names, s)  # every suggestion is a valid name for this skeleton


def test_hanim_name_absent_from_skeleton_is_unknown():
    names = joint_names(SHARED_BVH / "mocapbank_19joints_crlf.bvh")  # no toes, no fingers
    with pytest.raises(UnknownJointNameError):
        resolve_joint(names, "l_metatarsophalangeal_2")


def test_closest_names_best_first_and_bounded():
    candidates = ["LeftHand", "LeftHandIndex1", "RightHand", "Head", "l_radiocarpal"]
    assert closest_names("lefthand", candidates)[0] == "LeftHand"
    assert len(closest_names("Hand", candidates, n=2)) == 2
    assert closest_names("zzzzqqq", candidates) == []
    assert closest_names("LeftHnad", candidates, n=1) == ["LeftHand"]


# ---------------------------------------------------------------------------------------------
# Properties

_ALL_SHARED_NAMES = sorted({n for p in shared_bvh_files() for n in joint_names(p)})


@settings(max_examples=200, deadline=None)
@given(st.lists(st.text(min_size=1, max_size=12), min_size=1, max_size=20, unique=True), st.data())
def test_resolve_joint_on_any_own_name_returns_its_index(names, data):
    index = data.draw(st.integers(0, len(names) - 1))
    assert resolve_joint(names, names[index]) == index


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(_ALL_SHARED_NAMES), min_size=1, max_size=40, unique=True))
def test_any_mix_of_real_names_never_shares_an_hanim_name(names):
    mapped = hanim_names(names)
    assert len(mapped) == len(names)
    present = [h for h in mapped if h is not None]
    assert len(present) == len(set(present))
    assert set(present) <= set(HANIM_2_0_NAMES)
    for i, h in enumerate(mapped):
        if h is not None:
            assert resolve_joint(names, h) == i
