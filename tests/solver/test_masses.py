"""Segment masses for the centre of mass (solver.names.masses, docs/masses.md): the de Leva (1996)
table, its match through H-Anim names on real clips, the sharing rule, the bone-length fallback
and the override's midpoints."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.files.bvh import read_bvh
from solver.names.hanim import hanim_names
from solver.names.masses import (
    DE_LEVA_1996,
    bone_length_segments,
    child_translations,
    default_segments,
    override_segments,
    segment_ends,
    table_fractions,
    table_segment,
)
from solver.names.tables import HANIM_2_0_NAMES
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH

LIMBS = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")
# One clip of each naming family of the shared clips.
FAMILIES = {
    "cmu": "cmu_01_01_jump.bvh",
    "cmu_max": "cmu_131_03_hop_meters.bvh",
    "poser": "cmu_05_11_dance_pirouette.bvh",
    "bandai": "bandai_dance-short_normal_001.bvh",
    "mixamo": "mixamo_style_fingers_freebvh.bvh",
    "lafan": "geno_lafan1_resolved_bind_fingers.bvh",
    "biovision": "mocapbank_19joints_crlf.bvh",
    "fair1_zup": "fair1_jumping_zup.bvh",
}


@pytest.fixture(scope="module", params=sorted(FAMILIES))
def family_clip(request):
    return request.param, read_bvh(SHARED_BVH / FAMILIES[request.param])


# ------------------------------------------------------------------------ the table
@pytest.mark.parametrize("sex", [0, 1])  # female, male
def test_table_masses_of_a_whole_body_sum_to_one(sex):
    total = sum(
        row[2 + sex] * (1 if name in ("head", "trunk") else 2) for name, row in DE_LEVA_1996.items()
    )
    assert total == pytest.approx(100.0, abs=0.02)


def test_table_values_are_plausible():
    for name, (_origin, _end, mass_f, mass_m, cm_f, cm_m) in DE_LEVA_1996.items():
        assert 0 < mass_f < 50 and 0 < mass_m < 50, name
        assert 30 < cm_f < 80 and 30 < cm_m < 80, name
        assert abs(mass_f - mass_m) < 1.0, name  # the sexes differ by under a point
    fractions = table_fractions()
    body = sum(m * (1 if n in ("head", "trunk") else 2) for n, (m, _c) in fractions.items())
    assert body == pytest.approx(1.0, abs=2e-4)
    # Thigh heaviest limb segment, hand lightest; head and trunk measured from their top.
    assert max(LIMBS, key=lambda n: fractions[n][0]) == "thigh"
    assert min(LIMBS, key=lambda n: fractions[n][0]) == "hand"
    assert fractions["head"][1] == pytest.approx(1 - (48.41 + 50.02) / 200)


def test_every_hanim_name_belongs_to_a_table_segment():
    for name in HANIM_2_0_NAMES:
        segment, side = table_segment(name)
        assert segment in DE_LEVA_1996
        assert side == ("" if segment in ("head", "trunk") else name[0])
    assert table_segment("l_radiocarpal") == ("hand", "l")
    assert table_segment("r_metatarsophalangeal_2") == ("foot", "r")
    assert table_segment("l_sternoclavicular") == ("trunk", "")
    assert table_segment("vc7") == ("head", "") and table_segment("vt10") == ("trunk", "")
    assert table_segment(None) is None


# ------------------------------------------------------------------------ real clips
def test_default_masses_on_each_naming_family(family_clip):
    family, clip = family_clip
    skel = clip.skeleton
    seg = default_segments(skel, clip.channels)
    assert seg.source == "table" and seg.warning is None, family
    assert seg.weights.sum() == pytest.approx(1.0, abs=1e-12)
    assert (seg.weights > 0).all() and len(set(seg.joints)) == len(seg.joints)
    assert seg.points.shape == (len(seg.joints), 3) and np.isfinite(seg.points).all()
    hanim = hanim_names(skel.names)
    weight = dict(zip(seg.joints, seg.weights, strict=True))

    def group(name, side=""):
        """Total weight of the joints whose segment is table segment `name` (`side`)."""
        out = 0.0
        groups = []
        for j in range(skel.n_joints):
            own = table_segment(hanim[j])
            p = int(skel.parents[j])
            groups.append(own if own is not None else (groups[p] if p >= 0 else None))
            if groups[j] == (name, side):
                out += weight.get(j, 0.0)
        return out

    fractions = table_fractions()
    total = 0.99995  # the mean table's whole body
    for side in "lr":
        for name in ("upper_arm", "thigh"):
            assert group(name, side) == pytest.approx(fractions[name][0] / total, rel=1e-9)
    assert group("trunk") == pytest.approx(fractions["trunk"][0] / total, rel=1e-9)
    legs = sum(group(n, s) for n in ("thigh", "shank", "foot") for s in "lr")
    assert legs == pytest.approx(
        2 * sum(fractions[n][0] for n in ("thigh", "shank", "foot")) / total
    )


def test_bandai_floor_joint_carries_no_mass():
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    seg = default_segments(clip.skeleton, clip.channels)
    assert clip.skeleton.names.index("joint_Root") not in seg.joints


def test_position_channels_replace_offsets_by_their_median():
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    skel = clip.skeleton
    hips = skel.names.index("Hips")
    local = child_translations(skel, clip.channels)
    columns = skel.position_columns[hips]
    assert local[hips] == pytest.approx(np.median(clip.channels[:, columns], axis=0))
    assert child_translations(skel)[hips] == pytest.approx(skel.offsets[hips])


def test_a_split_table_segment_shares_its_mass_by_bone_length():
    clip = read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh")
    skel = clip.skeleton
    seg = default_segments(skel, clip.channels)
    ends = segment_ends(skel, child_translations(skel, clip.channels))
    weight = dict(zip(seg.joints, seg.weights, strict=True))
    point = dict(zip(seg.joints, seg.points, strict=True))
    neck = [skel.names.index(n) for n in ("Neck", "Neck1", "Head")]  # the head + neck segment
    lengths = np.linalg.norm(ends[neck], axis=1)
    shares = np.array([weight[j] for j in neck])
    assert shares / shares.sum() == pytest.approx(lengths / lengths.sum())
    head_cm = table_fractions()["head"][1]
    for j in neck:
        assert point[j] == pytest.approx(head_cm * ends[j])
    # An unnamed joint goes with its named ancestor: CMU LHipJoint is pelvis (trunk).
    assert skel.names.index("LHipJoint") in weight


def test_override_puts_each_listed_joint_at_its_segment_midpoint():
    clip = read_bvh(SHARED_BVH / "mixamo_style_fingers_freebvh.bvh")
    skel = clip.skeleton
    names = ("mixamorig:LeftUpLeg", "mixamorig:Hips", "mixamorig:LeftHand")
    masses = {skel.names.index(n): m for n, m in zip(names, (10.5, 11.2, 0.5), strict=True)}
    seg = override_segments(skel, masses, clip.channels)
    assert seg.source == "masses" and seg.joints == tuple(masses)
    assert seg.weights == pytest.approx(np.array([10.5, 11.2, 0.5]) / 22.2)
    ends = segment_ends(skel, child_translations(skel, clip.channels))
    knee = skel.names.index("mixamorig:LeftLeg")
    thigh = skel.names.index("mixamorig:LeftUpLeg")
    assert seg.points[0] == pytest.approx(0.5 * skel.offsets[knee])
    assert seg.points[0] == pytest.approx(0.5 * ends[thigh])


# ------------------------------------------------------------------------ no H-Anim names
def _unnamed_skeleton() -> Skeleton:
    """A figure whose names no family knows: a chain with a fork and an End Site."""
    pos = ("Xposition", "Yposition", "Zposition")
    rot = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton(
        [
            Joint("alpha", -1, (0.0, 0.0, 0.0), pos + rot),
            Joint("beta", 0, (0.0, 3.0, 0.0), rot),
            Joint("gamma", 1, (0.0, 4.0, 0.0), rot, ((0.0, 2.0, 0.0),)),
            Joint("delta", 1, (4.0, 0.0, 0.0), rot, ((2.0, 0.0, 0.0),)),
            Joint("epsilon", 0, (0.0, -6.0, 0.0), rot),  # a bare leaf: no segment
        ]
    )


def test_skeleton_without_hanim_names_gets_bone_length_masses_and_a_warning():
    skel = _unnamed_skeleton()
    seg = default_segments(skel)
    assert seg.source == "bone length"
    assert "H-Anim" in seg.warning and "bone length" in seg.warning and "masses" in seg.warning
    ends = segment_ends(skel, child_translations(skel))
    # alpha -> mean(beta, epsilon) = (0, -1.5, 0); beta -> mean(gamma, delta) = (2, 2, 0).
    assert ends[0] == pytest.approx([0.0, -1.5, 0.0]) and ends[1] == pytest.approx([2, 2, 0])
    lengths = np.array([1.5, np.sqrt(8.0), 2.0, 2.0])  # epsilon has none: no mass
    assert seg.joints == (0, 1, 2, 3)
    assert seg.weights == pytest.approx(lengths / lengths.sum())
    assert seg.points == pytest.approx(0.5 * ends[:4])


def test_a_partial_mapping_names_what_is_missing():
    clip = read_bvh(SHARED_BVH / "frame_time_23976fps_2joints.bvh")  # Hips and Head only
    seg = default_segments(clip.skeleton, clip.channels)
    assert seg.source == "bone length" and "l_knee" in seg.warning
    assert "humanoid_root" not in seg.warning


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 100.0), min_size=1, max_size=5, unique=True))
def test_property_override_weights_are_the_normalised_masses(values):
    skel = _unnamed_skeleton()
    masses = {j: m for j, m in enumerate(values)}
    seg = override_segments(skel, masses)
    assert seg.weights.sum() == pytest.approx(1.0)
    assert seg.weights == pytest.approx(np.array(values) / sum(values))


def test_bone_length_of_a_figure_without_length_is_equal_masses_at_the_origins():
    skel = Skeleton([Joint("a", -1, (0.0, 0.0, 0.0)), Joint("b", 0, (0.0, 0.0, 0.0))])
    seg = bone_length_segments(skel)
    assert seg.weights == pytest.approx([0.5, 0.5]) and not seg.points.any()
