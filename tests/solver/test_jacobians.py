"""The compiled kernels' FK and Jacobians against forward_kinematics and central finite
differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from solver.files.bvh import read_bvh
from solver.ik import kernels
from solver.ik.problem import (
    FKPlan,
    build_problem,
    frame_kinematics,
    free_rotations,
    solver_values,
    task_error_jacobian,
)
from solver.kinematics import forward_kinematics, point_in_joint
from solver.rotations import euler_to_matrix, matrix_to_euler
from solver.sets.binding import constraint_rows
from solver.sets.model import BoundConstraint, BoundGoal, BoundSet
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


def _moved_channels(sk, channels, plan, i, h):
    """(C,) channels with unknown i moved by h (radians / clip units): a channel unknown adds
    h to its channel; a free row's unknown turns its joint by h about the joint's own axis,
    written back as the joint's Euler channels (so forward_kinematics stays independent)."""
    out = np.array(channels, dtype=float)
    s = plan.dof_slot[i]
    if s < 6:
        c = plan.columns[i]
        out[c] += np.degrees(h) if sk.channel_is_rotation[c] else h
        return out
    j = int(plan.joints[plan.dof_row[i]])
    cols, order = list(sk.rotation_columns[j]), sk.rotation_order[j]
    ref = np.radians(out[cols])
    R = euler_to_matrix(ref, order) @ Rotation.from_rotvec(h * np.eye(3)[s - 6]).as_matrix()
    out[cols] = np.degrees(matrix_to_euler(R, order, reference=ref))
    return out


def _fd_point(sk, channels, plan, joint, offset):
    """(3, n) central differences of the world point through forward_kinematics (one frame)."""
    out = np.zeros((3, plan.columns.size))
    for i in range(plan.columns.size):
        plus, minus = (_moved_channels(sk, channels, plan, i, h) for h in (H, -H))
        xp = point_in_joint(forward_kinematics(sk, plus[None]), joint, offset)[0]
        xm = point_in_joint(forward_kinematics(sk, minus[None]), joint, offset)[0]
        out[:, i] = (xp - xm) / (2 * H)
    return out


def _point_jacobian(plan, R, p, axis, pivot, joint, offset):
    """The kernels' Jacobian (3, n) of the point `offset` fixed in `joint` (kernels.task_rows
    builds every task's rows from it)."""
    r = plan.row(joint)
    x = p[r] + R[r] @ offset
    J3 = np.zeros((3, plan.columns.size))
    kernels._add_point_jacobian(plan.moves, plan.dof_slot, axis, pivot, r, x, 1.0, J3)
    return J3


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_clip_exercises_its_rotation_order(name, order):
    _, sk = _load(name)
    assert order in sk.rotation_order


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_positions_match_forward_kinematics(name, order):
    clip, sk = _load(name)
    joints = _leaves(sk)
    plan = FKPlan.build(sk, _chain_columns(sk, joints), set(joints))
    frames = clip.channels[:: max(1, clip.n_frames // 7)]
    pose = forward_kinematics(sk, frames)
    for b, values in enumerate(solver_values(sk, frames)):
        R, p, _, _ = frame_kinematics(plan, values)
        for r, j in enumerate(plan.joints):
            np.testing.assert_allclose(p[r], pose.p_world[b, j], atol=1e-9)
            np.testing.assert_allclose(R[r], pose.R_world[b, j], atol=1e-12)


@pytest.mark.parametrize(("name", "order"), CLIPS)
def test_point_jacobian_matches_finite_differences(name, order):
    clip, sk = _load(name)
    rng = np.random.default_rng(len(name))
    joints = _leaves(sk)
    plan = FKPlan.build(sk, _chain_columns(sk, joints), set(joints))
    slots = plan.dof_slot
    assert ((slots >= 3) & (slots < 6)).any(), "the root's position channels take part"
    assert plan.free_rot.any(), "free rows (rotation increments) take part"
    frames = clip.channels[[0, clip.n_frames // 3, clip.n_frames - 1]]
    size = np.ptp(forward_kinematics(sk, frames).p_world, axis=1).max()
    for channels, values in zip(frames, solver_values(sk, frames), strict=True):
        R, p, axis, pivot = frame_kinematics(plan, values)
        for j in joints:
            offset = rng.normal(scale=0.1 * size, size=3)
            J = _point_jacobian(plan, R, p, axis, pivot, j, offset)
            np.testing.assert_allclose(
                J, _fd_point(sk, channels, plan, j, offset), atol=1e-6 * size, rtol=1e-6
            )
            # Unknowns that do not move the joint have zero columns.
            assert np.all(J[:, ~plan.moves[plan.row(j)]] == 0)


def _shifted(plan, values, i, h):
    """(values, R_free) with unknown i moved by h: a channel unknown adds h to its value; a free
    row's unknown turns the row by h about its own axis (R_free exp(h e_a))."""
    values = np.array(values, dtype=float)
    R_free = free_rotations(plan, values)
    s = plan.dof_slot[i]
    if s >= 6:
        r = plan.dof_row[i]
        R_free[r] = R_free[r] @ Rotation.from_rotvec(h * np.eye(3)[s - 6]).as_matrix()
    else:
        values[plan.columns[i]] += h
    return values, R_free


def _goal_set(sk, hand, head, chest, rows, goals) -> BoundSet:
    c = BoundConstraint(
        "hand",
        1,
        hand,
        np.array([1.0, -2.0, 0.5]),
        tuple(sk.chain(hand)) + tuple(sk.chain(head)),
        rows,
        True,
        goals,
    )
    return BoundSet((c,), preserve_joint_angles=True, limits={}, set_to_clip=1.0)


@pytest.mark.parametrize("constrain", ["point", "line", "plane"])
def test_task_jacobian_point_line_plane_and_mobile_frame(constrain):
    clip, sk = _load("cmu_05_11_dance_pirouette.bvh")
    hand, head, chest = sk.index("lHand"), sk.index("head"), sk.index("chest")
    direction = {"point": None, "line": (0.3, 1.0, -0.2), "plane": (0.5, 0.2, 1.0)}[constrain]
    rows = constraint_rows(constrain, direction)
    always = (0.0, 0.0, clip.duration, clip.duration)
    # A goal mixing the world, the head's frame and the chest's frame (mobile frames whose
    # joints the hand's chain shares: the relative Jacobian matters), all active at once.
    goals = (
        BoundGoal("position", np.array([10.0, 5.0, -20.0]), always, -1),
        BoundGoal("offset", np.array([3.0, -4.0, 8.0]), always, head),
        BoundGoal("position", np.array([-6.0, 2.0, 9.0]), always, chest),
    )
    problem = build_problem(clip, _goal_set(sk, hand, head, chest, rows, goals))
    world_only = build_problem(clip, _goal_set(sk, hand, head, chest, rows, goals[:1]))
    cols = problem.plan.columns
    for f in (10, 300, 500):
        values = problem.base_values[problem.row(f)]
        _, J = task_error_jacobian(problem, f, values)
        assert J.shape == (rows.shape[0], cols.size)
        J_fd = np.zeros_like(J)
        for i in range(cols.size):
            ep, _ = task_error_jacobian(problem, f, *_shifted(problem.plan, values, i, H))
            em, _ = task_error_jacobian(problem, f, *_shifted(problem.plan, values, i, -H))
            J_fd[:, i] = -(ep - em) / (2 * H)  # the Jacobian of x - g is minus de/dθ
        np.testing.assert_allclose(J, J_fd, atol=1e-5, rtol=1e-6)
        # The mobile terms contribute: without them the Jacobian differs.
        _, J_plain = task_error_jacobian(world_only, f, world_only.base_values[world_only.row(f)])
        assert np.abs(J - J_plain).max() > 1.0


@pytest.mark.parametrize("frame_joint", ["chest", "hip"])
def test_a_goal_wholly_in_one_moving_frame_has_its_error_in_that_frames_axes(frame_joint):
    """A point goal whose whole weight is in one moving frame: error R_Fᵀ (g - x) and its
    Jacobian against central differences; the unknowns that turn the frame, the goal and the
    effector together (the root's rotation) do not move that error at all."""
    clip, sk = _load("cmu_05_11_dance_pirouette.bvh")
    hand, head, F = sk.index("lHand"), sk.index("head"), sk.index(frame_joint)
    always = (0.0, 0.0, clip.duration, clip.duration)
    goals = (BoundGoal("position", np.array([-6.0, 2.0, 9.0]), always, F),)
    problem = build_problem(clip, _goal_set(sk, hand, head, F, np.eye(3), goals))
    plan = problem.plan
    root_turns = [
        i for i in range(plan.columns.size) if plan.dof_row[i] == 0 and plan.dof_slot[i] >= 6
    ]
    assert len(root_turns) == 3  # the hips turn by a free rotation increment
    for f in (10, 300, 500):
        values = problem.base_values[problem.row(f)]
        e, J = task_error_jacobian(problem, f, values)
        pose = forward_kinematics(sk, clip.channels[f : f + 1])
        x = point_in_joint(pose, hand, np.array([1.0, -2.0, 0.5]))[0]
        g = pose.p_world[0, F] + pose.R_world[0, F] @ goals[0].value
        np.testing.assert_allclose(e, pose.R_world[0, F].T @ (g - x), atol=1e-9)
        J_fd = np.zeros_like(J)
        for i in range(plan.columns.size):
            ep, _ = task_error_jacobian(problem, f, *_shifted(plan, values, i, H))
            em, _ = task_error_jacobian(problem, f, *_shifted(plan, values, i, -H))
            J_fd[:, i] = -(ep - em) / (2 * H)
        np.testing.assert_allclose(J, J_fd, atol=1e-5, rtol=1e-6)
        assert np.abs(J[:, root_turns]).max() < 1e-9
        assert np.abs(e).max() > 1.0  # an error the world's axes would have turned
