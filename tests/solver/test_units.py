"""Units and up axis: the shared files' units as SOURCES.md states them, overrides, errors."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from solver.errors import UnitsError
from solver.files.bvh import parse_bvh, read_bvh
from solver.files.units import (
    UNIT_METRES,
    ClipUnits,
    clip_units,
    detect_units,
    detect_up_axis,
    standing_height,
    unit_factor,
)
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH, TEST_DATA

# From ../shared/data/bvh/SOURCES.md (origin statements or the data). pymo_av_8walk: SOURCES says
# "unit not stated (hip height about 33-36 units, looks like inches)"; we agree: in inches the
# hips are 0.84-0.91 m high and the rest pose 1.54 m tall, an ordinary adult, while in CMU units
# it would be 3.4 m and in cm 0.6 m. fair1_jumping_zup is left out on purpose: its 45-unit
# height is as implausible in inches (1.15 m) as in CMU units (2.56 m), and no origin says.
EXPECTED_UNITS = {
    "mocapbank_19joints_crlf.bvh": "cm",
    "bandai_dance-short_normal_001.bvh": "cm",
    "bandai_walk_normal_001.bvh": "cm",
    "bandai_run_normal_001.bvh": "cm",
    "bandai2_raise-up-right-hand_normal_001.bvh": "cm",
    "mixamo_style_fingers_freebvh.bvh": "cm",
    "cmu_05_11_dance_pirouette.bvh": "cm",
    "geno_lafan1_resolved_bind_fingers.bvh": "cm",
    "pybvh_test2_yxz_crlf.bvh": "cm",
    "cmu_131_03_hop_meters.bvh": "m",
    "pfnn_hierarchy_meters_crlf.bvh": "m",
    "cmu_01_01_jump.bvh": "cmu",
    "cmu_jumping_jacks_30fps.bvh": "cmu",
    "pymo_av_8walk_xyz.bvh": "in",
}
HUMANS = [*EXPECTED_UNITS, "fair1_jumping_zup.bvh"]
TINY = ["simple_2joints.bvh", "sinusoidal_4joints_60fps.bvh", "frame_time_23976fps_2joints.bvh"]


def test_unit_table():
    assert UNIT_METRES["m"] == 1.0 and UNIT_METRES["cm"] == 0.01 and UNIT_METRES["mm"] == 0.001
    assert UNIT_METRES["in"] == 0.0254
    # CMU: 1 unit = 1/0.45 inch (CMU FAQ: lengths times (1/0.45) * 2.54/100 give metres)
    assert math.isclose(UNIT_METRES["cmu"], 0.056444, rel_tol=1e-4)


@pytest.mark.parametrize("name", list(EXPECTED_UNITS), ids=str)
def test_shared_file_units(name: str):
    units = clip_units(read_bvh(SHARED_BVH / name))
    assert units.name == EXPECTED_UNITS[name]
    assert units.metres_per_unit == UNIT_METRES[units.name]
    assert units.detected
    assert 1.2 < units.height * units.metres_per_unit < 2.3  # a human, in metres


@pytest.mark.parametrize("name", HUMANS, ids=str)
def test_shared_file_up_axis(name: str):
    expected = "z" if name == "fair1_jumping_zup.bvh" else "y"
    clip = read_bvh(SHARED_BVH / name)
    assert detect_up_axis(clip.skeleton) == expected
    assert clip_units(clip).up == expected


def test_up_axis_follows_a_rotated_skeleton():
    """Permuting the axes of every offset of a Y-up skeleton moves the detected up axis."""
    sk = read_bvh(SHARED_BVH / "mocapbank_19joints_crlf.bvh").skeleton
    for perm, up in [((1, 0, 2), "x"), ((0, 2, 1), "z"), ((0, 1, 2), "y")]:
        joints = [
            Joint(
                j.name,
                j.parent,
                tuple(j.offset[i] for i in perm),
                j.channels,
                tuple(tuple(s[i] for i in perm) for s in j.end_sites),
            )
            for j in sk.joints
        ]
        assert detect_up_axis(Skeleton(joints)) == up


def test_standing_height_is_rest_extent_along_up():
    sk = read_bvh(TEST_DATA / "chain3.bvh").skeleton  # 0 -> -10 -> -18 (+ End Site z only)
    assert standing_height(sk, "y") == 18.0
    assert standing_height(sk, "z") == 7.0  # shin offset z 2 + End Site z 5
    assert standing_height(sk, "Y") == 18.0


def test_detect_units_from_skeleton_alone():
    sk = read_bvh(SHARED_BVH / "mocapbank_19joints_crlf.bvh").skeleton
    assert detect_units(sk) == "cm"
    assert detect_units(sk, "y") == "cm"
    # the same skeleton scaled to metres and to millimetres
    for factor, unit in [(0.01, "m"), (10.0, "mm"), (1 / 2.54, "in")]:
        scaled = Skeleton(
            [
                Joint(
                    j.name,
                    j.parent,
                    tuple(v * factor for v in j.offset),
                    j.channels,
                    tuple(tuple(v * factor for v in s) for s in j.end_sites),
                )
                for j in sk.joints
            ]
        )
        assert detect_units(scaled) == unit


def test_bandai_needs_the_motion_for_its_height():
    """Bandai offsets are joint-oriented (every bone along its local x): the rest pose is not
    standing, so only the clip's poses give a human height in cm."""
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    rest = standing_height(clip.skeleton, "y")
    units = clip_units(clip)
    assert units.height > 1.3 * rest
    assert units.name == "cm"


@pytest.mark.parametrize("name", TINY, ids=str)
def test_tiny_chains_default_and_say_so(name: str, caplog):
    with caplog.at_level(logging.INFO, logger="solver"):
        units = clip_units(read_bvh(SHARED_BVH / name))
    assert units.name == "m" and units.up == "y"
    assert not units.detected
    assert "too few to judge units" in units.reason
    assert "too few" in caplog.text


def test_non_human_size_defaults_and_says_so():
    # a 5-joint chain 40 km tall is not a human in any unit
    joints = [Joint("a", -1, (0, 0, 0))] + [Joint(f"j{i}", i, (0, 1e4, 0)) for i in range(4)]
    clip = parse_bvh(
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n"
        + "".join(f"JOINT j{i}\n{{\nOFFSET 0 10000 0\n" for i in range(4))
        + "}\n" * 5
        + "MOTION\nFrames: 0\nFrame Time: 0.1\n"
    )
    assert clip.skeleton.joints == tuple(joints)
    units = clip_units(clip)
    assert units.name == "m" and not units.detected and "not human-sized" in units.reason


def test_overrides():
    clip = read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh")
    auto = clip_units(clip)
    assert auto == ClipUnits("cmu", UNIT_METRES["cmu"], "y", auto.height, True, auto.reason)
    forced = clip_units(clip, override_units="cm", override_up="Z")
    assert (forced.name, forced.up, forced.metres_per_unit, forced.detected) == (
        "cm",
        "z",
        0.01,
        False,
    )
    assert clip_units(clip, override_units="auto", override_up="auto") == auto
    only_up = clip_units(clip, override_up="y")
    assert only_up.name == "cmu" and not only_up.detected


@pytest.mark.parametrize("bad", ["metre", "CM", "", "feet"])
def test_unknown_unit_names_raise_units_error_listing_the_valid_ones(bad: str):
    clip = read_bvh(TEST_DATA / "chain3.bvh")
    with pytest.raises(UnitsError) as e:
        clip_units(clip, override_units=bad)
    assert str(e.value) == f"unknown unit {bad!r} (valid: m, cm, mm, in, cmu)"
    with pytest.raises(UnitsError, match="valid: m, cm, mm, in, cmu"):
        unit_factor(bad, "m")


def test_unknown_up_axis():
    with pytest.raises(UnitsError, match="valid: x, y, z"):
        clip_units(read_bvh(TEST_DATA / "chain3.bvh"), override_up="w")


def test_unit_factor():
    assert unit_factor("cm", "m") == 0.01
    assert unit_factor("m", "cm") == 100.0
    assert math.isclose(unit_factor("in", "cm"), 2.54)
    assert math.isclose(unit_factor("cmu", "in"), 1 / 0.45)
    for a in UNIT_METRES:
        for b in UNIT_METRES:
            assert math.isclose(unit_factor(a, b) * unit_factor(b, a), 1.0)


def test_pfnn_and_cmu_agree_in_metres():
    """The same CMU skeleton family in metres (pfnn) and CMU units (01_01): similar size in m."""
    a = clip_units(read_bvh(SHARED_BVH / "pfnn_hierarchy_meters_crlf.bvh"))
    b = clip_units(read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh"))
    ratio = (a.height * a.metres_per_unit) / (b.height * b.metres_per_unit)
    assert 0.8 < ratio < 1.2
    assert np.isfinite(ratio)
