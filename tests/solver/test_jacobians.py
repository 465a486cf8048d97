"""Channel-space FK and Jacobians against forward_kinematics and central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from solver.files.bvh import read_bvh
from solver.ik.jacobians import DofLayout, evaluate, solver_channels
from solver.ik.solve import Task, task_error_jacobian
from solver.kinematics import forward_kinematics, point_in_joint
from solver.sets.binding import constraint_rows
from solver.sets.goals import GoalTerm
from tests.conftest import SHARED_BVH

# (file, rotation order it exercises): ZXY, ZYX, XYZ, YXZ.
CLIPS = [
    ("cmu_05_11_dance_pirouette.bvh", "ZXY"),
    ("cmu_01_01_jump.bvh", "ZYX"),
    ("pymo_av_8walk_xyz.bvh", "XYZ"),
    ("pybvh_test2_yxz_crlf.bvh", "YXZ"),
]
H = 1e-6  # finite-difference step (radians / clip units)


def _load(name):
    clip = read_bvh(SHARED_BVH / name)
    return clip, clip.skeleton


def _leaves(sk):
    """Joints with no children (deepest chains), at most four, plus one mid-chain joint."""
    leaves = [j for j in range(sk.n_joints) if not sk.children(j)]
    leaves.sort(key=sk.depth, reverse=True)
    mid = sk.parents[leaves[0]]
    return [*leaves[:4], int(mid)]


def _chain_columns(sk, joints):
    cols = set()
    for j in joints:
        for a in sk.chain(j):
            cols.update(sk.rotation_columns[a])
            if sk.parents[a] < 0:
                cols.update(int(c) for c in sk.position_columns[a] if c >= 0)
    return np.array(sorted(cols))


def _fd_point(sk, channels, layout, joint, offset):
    """(B, 3, n) central differences of the world point through forward_kinematics."""
    B = channels.shape[0]
    out = np.zeros((B, 3, layout.n))
    for i, c in enumerate(layout.columns):
        step = np.degrees(H) if sk.channel_is_rotation[c] else H
        d = np.zeros(sk.n_channels)
        d[c] = step
        xp = point_in_joint(forward_kinematics(sk, channels + d), joint, offset)
        xm = point_in_joint(forward_kinematics(sk, channels - d), joint, offset)
        out[:, :, i] = (xp - xm) / (2 * H)
    return out


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_clip_exercises_its_rotation_order(name, order):
    _, sk = _load(name)
    assert order in sk.rotation_order


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_positions_match_forward_kinematics(name, order):
    clip, sk = _load(name)
    joints = _leaves(sk)
    layout = DofLayout.build(sk, _chain_columns(sk, joints), np.array(joints))
    frames = clip.channels[:: max(1, clip.n_frames // 7)]
    kin = evaluate(layout, solver_channels(sk, frames))
    pose = forward_kinematics(sk, frames)
    for j in layout.fk_joints:
        r = layout.row(int(j))
        np.testing.assert_allclose(kin.p[:, r], pose.p_world[:, j], atol=1e-9)
        np.testing.assert_allclose(kin.R[:, r], pose.R_world[:, j], atol=1e-12)


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_point_jacobian_matches_finite_differences(name, order):
    clip, sk = _load(name)
    rng = np.random.default_rng(len(name))
    joints = _leaves(sk)
    layout = DofLayout.build(sk, _chain_columns(sk, joints), np.array(joints))
    assert (~layout.dof_rotation).any(), "the root's position channels take part"
    frames = clip.channels[[0, clip.n_frames // 3, clip.n_frames - 1]]
    kin = evaluate(layout, solver_channels(sk, frames))
    size = np.ptp(forward_kinematics(sk, frames).p_world, axis=1).max()
    for j in joints:
        offset = rng.normal(scale=0.1 * size, size=3)
        x = kin.point(j, offset)
        J = kin.point_jacobian(j, x)
        J_fd = _fd_point(sk, frames, layout, j, offset)
        np.testing.assert_allclose(J, J_fd, atol=1e-6 * size, rtol=1e-6)
        # Unknowns that do not move the joint have zero columns.
        assert np.all(J[:, :, ~layout.moves[j]] == 0)


def _task(layout, effector, offset, rows, terms, B):
    return Task(
        effector=effector,
        offset=np.asarray(offset, dtype=float),
        rows=rows,
        priority=1,
        recruited=np.ones(layout.n, dtype=bool),
        constrained=np.ones(B, dtype=bool),
        terms=terms,
    )


def _fd_task(layout, task, values):
    """(B, m, n) central differences of rows @ (x - g) through `evaluate` of shifted values."""
    B = values.shape[0]
    out = np.zeros((B, task.rows.shape[0], layout.n))
    for i, c in enumerate(layout.columns):
        d = np.zeros(values.shape[1])
        d[c] = H
        ep, _ = task_error_jacobian(evaluate(layout, values + d), task)
        em, _ = task_error_jacobian(evaluate(layout, values - d), task)
        out[:, :, i] = -(ep - em) / (2 * H)  # the Jacobian of x - g is minus de/dθ
    return out


@pytest.mark.parametrize("constrain", ["point", "line", "plane"])
def test_task_jacobian_point_line_plane_and_mobile_frame(constrain):
    clip, sk = _load("cmu_05_11_dance_pirouette.bvh")
    hand, head, chest = sk.index("lHand"), sk.index("head"), sk.index("chest")
    layout = DofLayout.build(sk, _chain_columns(sk, [hand, head]), np.array([hand, head, chest]))
    frames = clip.channels[[10, 300, 500]]
    B = frames.shape[0]
    values = solver_channels(sk, frames)
    direction = {"point": None, "line": (0.3, 1.0, -0.2), "plane": (0.5, 0.2, 1.0)}[constrain]
    rows = constraint_rows(constrain, direction)
    rng = np.random.default_rng(7)
    # A goal mixing the world, the head's frame and the chest's frame (mobile frames whose
    # joints the hand's chain shares: the relative Jacobian matters).
    terms = (
        GoalTerm(-1, np.full(B, 0.2), rng.normal(size=(B, 3)) * 20),
        GoalTerm(head, np.full(B, 0.5), rng.normal(size=(B, 3)) * 10),
        GoalTerm(chest, np.full(B, 0.3), rng.normal(size=(B, 3)) * 10),
    )
    task = _task(layout, hand, (1.0, -2.0, 0.5), rows, terms, B)
    _, J = task_error_jacobian(evaluate(layout, values), task)
    assert J.shape == (B, rows.shape[0], layout.n)
    np.testing.assert_allclose(J, _fd_task(layout, task, values), atol=1e-5, rtol=1e-6)
    # The mobile terms contribute: without them the Jacobian differs.
    plain = _task(layout, hand, (1.0, -2.0, 0.5), rows, terms[:1], B)
    _, J_plain = task_error_jacobian(evaluate(layout, values), plain)
    assert np.abs(J - J_plain).max() > 1.0
