"""Forward kinematics against hand computation, an independent scipy computation and invariants."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from solver.files.bvh import read_bvh
from solver.kinematics import (
    end_site_positions,
    forward_kinematics,
    point_in_joint,
    to_joint_frame,
)
from solver.skeleton import Skeleton
from tests.conftest import SHARED_BVH, TEST_DATA, shared_bvh_files


def scipy_fk(sk: Skeleton, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference FK, one joint and one frame at a time, rotations from scipy's intrinsic Euler."""
    F, J = channels.shape[0], sk.n_joints
    R_w, p_w = np.zeros((F, J, 3, 3)), np.zeros((F, J, 3))
    for f in range(F):
        for j, joint in enumerate(sk.joints):
            t = np.array(joint.offset, dtype=float)
            angles, axes = [], ""
            for name, value in zip(joint.channels, channels[f, list(sk.columns(j))], strict=True):
                if name.endswith("position"):
                    t["XYZ".index(name[0])] = value  # a position channel replaces the offset
                else:
                    axes += name[0]
                    angles.append(value)
            R = Rotation.from_euler(axes, angles, degrees=True).as_matrix() if axes else np.eye(3)
            p = sk.parents[j]
            if p < 0:
                R_w[f, j], p_w[f, j] = R, t
            else:
                R_w[f, j] = R_w[f, p] @ R
                p_w[f, j] = p_w[f, p] + R_w[f, p] @ t
    return R_w, p_w


def test_hand_computed_three_joint_chain():
    clip = read_bvh(TEST_DATA / "chain3.bvh")  # Hips (pos, ZXY) -> Thigh (XYZ) -> Shin (YZX)
    sk = clip.skeleton
    ch = np.zeros((1, sk.n_channels))
    ch[0, :3] = [1.0, 2.0, 3.0]  # root position
    ch[0, 3] = 90.0  # root Zrotation: x -> y, y -> -x
    ch[0, 6] = 90.0  # Thigh Xrotation: y -> z, z -> -y
    pose = forward_kinematics(sk, ch)
    # Thigh: root + Rz90 (0, -10, 0) = (1, 2, 3) + (10, 0, 0)
    # Shin:  thigh + Rz90 Rx90 (0, -8, 2) = thigh + Rz90 (0, -2, -8) = thigh + (2, 0, -8)
    # End:   shin + Rz90 Rx90 (0, 0, 5) = shin + Rz90 (0, -5, 0) = shin + (5, 0, 0)
    assert np.allclose(pose.p_world[0], [[1, 2, 3], [11, 2, 3], [13, 2, -5]], atol=1e-12)
    ends, owners = end_site_positions(sk, pose)
    assert list(owners) == [2]
    assert np.allclose(ends[0, 0], [18, 2, -5], atol=1e-12)
    # Shin's frame: its x axis is Rz90 Rx90 x = y
    assert np.allclose(pose.R_world[0, 2] @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_hand_chain_order_matters():
    sk = read_bvh(TEST_DATA / "chain3.bvh").skeleton
    ch = np.zeros((1, sk.n_channels))
    ch[0, 9:12] = [90.0, 90.0, 0.0]  # Shin: Yrotation 90 then Zrotation 90 (YZX order)
    pose = forward_kinematics(sk, ch)
    # Ry90 Rz90 (0, 0, 5): Rz90 leaves z alone, Ry90 takes z -> x: the End Site moves +5 in x.
    ends, _ = end_site_positions(sk, pose)
    assert np.allclose(ends[0, 0] - pose.p_world[0, 2], [5, 0, 0], atol=1e-12)


CASES = [
    "chain3.bvh",
    "quirks.bvh",
    "two_roots.bvh",
]


@pytest.mark.parametrize(
    "path",
    [TEST_DATA / n for n in CASES]
    + [
        SHARED_BVH / n
        for n in (
            "cmu_131_03_hop_meters.bvh",  # mixed ZYX / ZXY
            "bandai_run_normal_001.bvh",  # position channels on every joint
            "fair1_jumping_zup.bvh",  # XYZ with two YXZ joints
            "pymo_av_8walk_xyz.bvh",  # non-zero root offset
        )
    ],
    ids=lambda p: p.name,
)
def test_matches_independent_scipy_fk(path: Path):
    clip = read_bvh(path)
    frames = np.unique(np.linspace(0, clip.n_frames - 1, 12).round().astype(int))
    ch = clip.channels[frames]
    pose = forward_kinematics(clip.skeleton, ch)
    R_ref, p_ref = scipy_fk(clip.skeleton, ch)
    scale = max(1.0, np.abs(p_ref).max())
    assert np.allclose(pose.R_world, R_ref, atol=1e-12)
    assert np.allclose(pose.p_world, p_ref, atol=1e-12 * scale)


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_bone_lengths_constant_over_all_frames(path: Path):
    clip = read_bvh(path)
    sk = clip.skeleton
    pose = forward_kinematics(sk, clip.channels)
    checked = 0
    for j in range(sk.n_joints):
        p = sk.parents[j]
        if p < 0 or (sk.position_columns[j] >= 0).any():
            continue
        length = np.linalg.norm(pose.p_world[:, j] - pose.p_world[:, p], axis=-1)
        assert np.allclose(length, np.linalg.norm(sk.offsets[j]), rtol=1e-9, atol=1e-12)
        checked += 1
    ends, owners = end_site_positions(sk, pose)
    for e, owner in enumerate(owners):
        length = np.linalg.norm(ends[:, e] - pose.p_world[:, owner], axis=-1)
        site = [s for s in sk.joints[owner].end_sites]
        assert any(np.allclose(length, np.linalg.norm(s)) for s in site)
    # every file but the all-6-channel rigs has bones to check
    assert checked > 0 or (sk.position_columns[sk.parents >= 0] >= 0).all()


@pytest.mark.parametrize(
    "name", ["bandai_walk_normal_001.bvh", "bandai_dance-short_normal_001.bvh"]
)
def test_bandai_position_channels_replace_offsets(name: str):
    """Bandai non-root position channels hold the offset itself: replacing them by the offset
    changes nothing (to the file's printed precision), adding them would double every bone."""
    clip = read_bvh(SHARED_BVH / name)
    sk = clip.skeleton
    ch = clip.channels[::10].copy()
    pose = forward_kinematics(sk, ch)
    replaced = ch.copy()
    for j in range(2, sk.n_joints):  # below joint_Root and Hips, whose channels carry motion
        replaced[:, sk.position_columns[j]] = sk.offsets[j]
    same = forward_kinematics(sk, replaced)
    assert np.abs(same.p_world - pose.p_world).max() < 0.01  # cm
    # The Hips position channel is absolute (about 90 cm high), not added to its 93.9 OFFSET.
    hips = sk.index("Hips")
    assert np.allclose(pose.p_world[:, hips, 1], ch[:, sk.position_columns[hips, 1]])


def test_position_channel_replaces_only_its_own_component():
    sk = read_bvh(TEST_DATA / "quirks.bvh").skeleton  # joint 1 has all 3 positions
    ch = np.zeros((1, sk.n_channels))
    ch[0, sk.position_columns[0]] = [1.0, 2.0, 3.0]
    ch[0, sk.position_columns[1]] = [0.0, 7.0, 0.0]  # replaces OFFSET (12.5, 0, 0)
    pose = forward_kinematics(sk, ch)
    assert np.allclose(pose.p_world[0, 1], [1.0, 9.0, 3.0])
    assert np.allclose(pose.p_world[0, 2], [21.0, 9.0, 3.0])  # child offset (20, 0, 0) unchanged


def test_point_in_joint_and_to_joint_frame_are_inverse():
    clip = read_bvh(SHARED_BVH / "cmu_jumping_jacks_30fps.bvh")
    pose = forward_kinematics(clip.skeleton, clip.channels)
    offset = np.array([1.5, -2.0, 0.25])
    for j in (0, 7, clip.skeleton.n_joints - 1):
        world = point_in_joint(pose, j, offset)
        assert world.shape == (clip.n_frames, 3)
        assert np.allclose(to_joint_frame(pose, j, world), offset, atol=1e-9)
    # the End Site offset seen through point_in_joint is the End Site position
    ends, owners = end_site_positions(clip.skeleton, pose)
    first = int(owners[0])
    site = clip.skeleton.joints[first].end_sites[0]
    assert np.allclose(point_in_joint(pose, first, np.array(site)), ends[:, 0])


def test_world_rotations_are_rotations():
    clip = read_bvh(SHARED_BVH / "mixamo_style_fingers_freebvh.bvh")
    R = forward_kinematics(clip.skeleton, clip.channels).R_world
    eye = np.broadcast_to(np.eye(3), R.shape)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), eye, atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_zero_frames():
    clip = read_bvh(TEST_DATA / "zero_frames.bvh")
    pose = forward_kinematics(clip.skeleton, clip.channels)
    assert pose.p_world.shape == (0, 1, 3) and pose.R_world.shape == (0, 1, 3, 3)
    ends, owners = end_site_positions(clip.skeleton, pose)
    assert ends.shape == (0, 1, 3) and list(owners) == [0]
