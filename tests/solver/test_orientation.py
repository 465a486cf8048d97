"""Up axis and units from the motion (issue 8, item 1): the synthetic cases that the rest pose
alone gets wrong (tests/data/orientation, made by make_fixtures.py there), a clip turned upside
down, and every shared clip."""

from __future__ import annotations

import importlib.util
import logging

import numpy as np
import pytest

from solver.errors import UnitsError
from solver.files.bvh import parse_bvh, read_bvh
from solver.files.units import (
    UP_AXES,
    axis_index,
    check_axis,
    clip_units,
    detect_up_axis,
    rest_points,
)
from tests.conftest import SHARED_BVH, TEST_DATA

ORIENTATION = TEST_DATA / "orientation"

# file: (unit, up, what the rest pose alone says)
SYNTHETIC = {
    "bone_local_rest_yup.bvh": ("cm", "y", "x"),  # every bone along its local +X
    "zup_60_joints.bvh": ("cm", "z", "y"),  # rest pose Y-up, the root turns the motion Z-up
    "root_offset_far_yup.bvh": ("cm", "y", "z"),  # Hips OFFSET 4 m away, overridden by channels
}


def _fixtures():
    spec = importlib.util.spec_from_file_location(
        "orientation_fixtures", ORIENTATION / "make_fixtures.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", list(SYNTHETIC), ids=str)
def test_synthetic_clips_upright_at_human_size(name: str):
    unit, up, _ = SYNTHETIC[name]
    units = clip_units(read_bvh(ORIENTATION / name))
    assert (units.name, units.up) == (unit, up)
    assert units.detected and units.warnings == ()
    assert 1.6 < units.height * units.metres_per_unit < 1.9  # the figure is 1.75 m tall
    assert "feet to the head" in units.reason


@pytest.mark.parametrize("name", list(SYNTHETIC), ids=str)
def test_the_rest_pose_alone_is_wrong_on_them(name: str):
    """The cases are the issue's: the rest pose's offsets alone give their up axis wrong (as
    the editor did: a clip on its side, a Z-up clip read Y-up, "m, up z" on a 4 m pole)."""
    clip = read_bvh(ORIENTATION / name)
    assert detect_up_axis(clip.skeleton) == SYNTHETIC[name][2]


def test_far_root_offset_replaced_by_its_position_channels():
    clip = read_bvh(ORIENTATION / "root_offset_far_yup.bvh")
    hips = clip.skeleton.names.index("Hips")
    assert clip.skeleton.offsets[hips][2] == 400.0
    offsets_only = rest_points(clip.skeleton)[:, 2]
    assert offsets_only.max() - offsets_only.min() > 400  # a figure on a 4 m pole
    with_channels = rest_points(clip.skeleton, clip.channels)
    extent = with_channels.max(axis=0) - with_channels.min(axis=0)
    assert 150 < extent[1] < 200 and extent[2] < 60  # standing along y, shallow along z


def test_upside_down_clip_reads_minus_y(tmp_path):
    f = _fixtures()
    flip = np.diag([1.0, -1.0, -1.0])  # 180 degrees about X
    path = tmp_path / "upside_down.bvh"
    f.write_clip(path, f.BODY, to_world=np.eye(3), root_turn=flip)
    units = clip_units(read_bvh(path))
    assert (units.name, units.up) == ("cm", "-y")
    assert 1.6 < units.height * units.metres_per_unit < 1.9


def test_lying_figure_warns(tmp_path, caplog):
    f = _fixtures()
    c, s = np.cos(np.radians(50)), np.sin(np.radians(50))
    tilt = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])  # 50 degrees off Y, towards Z
    path = tmp_path / "tilted.bvh"
    f.write_clip(path, f.BODY, to_world=np.eye(3), root_turn=tilt)
    with caplog.at_level(logging.WARNING, logger="solver"):
        units = clip_units(read_bvh(path))
    assert units.up == "z"
    assert any("degrees away from the z axis" in w for w in units.warnings)
    assert "lying down" in caplog.text


HUMANS = [
    p.name
    for p in sorted(SHARED_BVH.glob("*.bvh"))
    if read_bvh(p).skeleton.n_joints >= 5  # the tiny chains are tested in test_units
]


@pytest.mark.parametrize("name", HUMANS, ids=str)
def test_every_shared_clip_upright_from_its_motion(name: str):
    units = clip_units(read_bvh(SHARED_BVH / name))
    assert units.up == ("z" if name == "fair1_jumping_zup.bvh" else "y")
    assert "feet to the head" in units.reason
    assert units.warnings == ()
    assert units.detected


def test_signed_axes():
    assert UP_AXES == ("x", "y", "z", "-x", "-y", "-z")
    assert check_axis("+Y") == "y" and check_axis("-Z") == "-z"
    assert axis_index("-z") == (2, -1.0) and axis_index("x") == (0, 1.0)
    with pytest.raises(UnitsError, match=r"valid: x, y, z, -x, -y, -z"):
        check_axis("up")


def test_override_up_with_sign_keeps_detected_units():
    clip = read_bvh(SHARED_BVH / "mocapbank_19joints_crlf.bvh")
    units = clip_units(clip, override_up="-y")
    assert units.up == "-y" and units.name == "cm" and not units.detected
    assert "up -y given" in units.reason


def test_non_human_size_is_a_warning():
    # a 5-joint chain 400 m tall
    clip = parse_bvh(
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n"
        + "".join(f"JOINT j{i}\n{{\nOFFSET 0 10000 0\n" for i in range(4))
        + "}\n" * 5
        + "MOTION\nFrames: 0\nFrame Time: 0.1\n"
    )
    units = clip_units(clip)
    assert not units.detected and units.name == "m"
    assert any("not human-sized" in w and "assumed metres" in w for w in units.warnings)
