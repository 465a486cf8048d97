"""Default recruits through H-Anim names (issue 8, item 3) on several naming families."""

from __future__ import annotations

import pytest

from solver.files.bvh import read_bvh
from solver.names.limbs import ankles, limb_recruit
from solver.sets.binding import recruited_joints
from tests.conftest import SHARED_BVH

# clip: [(limb, its highest recruited joint or None for the root, effectors recruiting up to it)]
FAMILIES = {
    "cmu_01_01_jump.bvh": [  # CMU / cgspeed: LeftShoulder is the clavicle, LHipJoint unnamed
        ("arm", "LeftShoulder", "LeftForeArm", "LThumb"),
        ("arm", "RightShoulder", "RightHand"),
        ("leg", "LeftUpLeg", "LeftFoot"),
        ("leg", "RightUpLeg", "RightToeBase"),
        ("body", None, "Head", "Spine1", "Hips"),
    ],
    "mixamo_style_fingers_freebvh.bvh": [  # Mixamo: namespaced names, fingers
        ("arm", "mixamorig:LeftShoulder", "mixamorig:LeftForeArm"),
        ("arm", "mixamorig:RightShoulder", "mixamorig:RightHandIndex2"),
        ("leg", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg"),
        ("body", None, "mixamorig:Neck"),
    ],
    "bandai_walk_normal_001.bvh": [  # Bandai-Namco: Side suffixes, a trajectory root
        ("arm", "Shoulder_L", "LowerArm_L"),
        ("arm", "Shoulder_R", "Hand_R"),
        ("leg", "UpperLeg_R", "Foot_R"),
        ("leg", "UpperLeg_L", "Toes_L"),
        ("body", None, "Head", "joint_Root"),
    ],
    "cmu_05_11_dance_pirouette.bvh": [  # Poser: rCollar is the clavicle
        ("arm", "rCollar", "rForeArm"),
        ("arm", "lCollar", "lHand"),
        ("leg", "rThigh", "rFoot"),
        ("body", None, "neck"),
    ],
    "mocapbank_19joints_crlf.bvh": [  # Biovision: LeftCollar the clavicle, LeftShoulder not
        ("arm", "LeftCollar", "LeftElbow", "LeftWrist"),
        ("leg", "RightHip", "RightAnkle"),
    ],
}
# (clip, effector) -> (limb, its highest recruited joint or None for the root)
EXPECTED = {
    (clip, effector): (limb, top)
    for clip, groups in FAMILIES.items()
    for limb, top, *effectors in groups
    for effector in effectors
}


@pytest.mark.parametrize(("clip", "joint"), sorted(EXPECTED), ids=str)
def test_a_new_constraint_recruits_its_limb(clip: str, joint: str):
    skel = read_bvh(SHARED_BVH / clip).skeleton
    limb, top = EXPECTED[clip, joint]
    j = skel.names.index(joint)
    got = limb_recruit(skel, j)
    assert got.limb == limb
    if top is None:
        assert got.recruit == "root" and got.top == -1
        return
    assert isinstance(got.recruit, int) and skel.names[got.top] == top
    recruited = {skel.names[i] for i in recruited_joints(skel, j, (0, 0, 0), got.recruit)}
    chain = [skel.names[i] for i in skel.ancestors(j)]
    # exactly the ancestors up to the limb's top joint: nothing of the spine, hips or root
    assert recruited == set(chain[: chain.index(top) + 1])
    assert top in got.description and limb in got.description


def test_an_unnamed_rig_recruits_up_to_the_root():
    skel = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh").skeleton
    assert limb_recruit(skel, skel.n_joints - 1).recruit == "root"


@pytest.mark.parametrize(
    ("clip", "left", "right"),
    [
        ("cmu_01_01_jump.bvh", "LeftFoot", "RightFoot"),
        ("bandai_walk_normal_001.bvh", "Foot_L", "Foot_R"),
        ("mixamo_style_fingers_freebvh.bvh", "mixamorig:LeftFoot", "mixamorig:RightFoot"),
        ("mocapbank_19joints_crlf.bvh", "LeftAnkle", "RightAnkle"),
    ],
)
def test_ankles_by_hanim_name(clip, left, right):
    skel = read_bvh(SHARED_BVH / clip).skeleton
    assert ankles(skel) == (skel.names.index(left), skel.names.index(right))
    assert ankles(read_bvh(SHARED_BVH / "simple_2joints.bvh").skeleton) is None
