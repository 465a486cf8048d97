"""The iterative solver: analytic two-bone conflicts and the spec's guarantees on real clips."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize

from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.units import detect_up_axis, standing_height
from solver.ik.edit import edit_clip
from solver.ik.problem import SolverSettings
from solver.kinematics import forward_kinematics, point_in_joint, to_joint_frame
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from solver.sets.model import BoundConstraint, BoundGoal, BoundSet
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH

L1, L2 = 3.0, 2.0
# Halting on error variation stops a conflicting level near, not at, its optimum (its error is
# flat there); the analytic optima are checked with the halting made strict.
STRICT = SolverSettings(variation_tolerance=1e-12, preservation_tolerance=1e-12, max_iterations=300)


def _arm_clip() -> Clip:
    """A planar two-link arm: shoulder (root, Zrotation) -> elbow (Zrotation) -> wrist."""
    sk = Skeleton(
        [
            Joint("shoulder", -1, (0.0, 0.0, 0.0), ("Zrotation",)),
            Joint("elbow", 0, (L1, 0.0, 0.0), ("Zrotation",)),
            Joint("wrist", 1, (L2, 0.0, 0.0), ()),
        ]
    )
    angles = np.array([[30.0, 40.0], [10.0, 70.0], [-20.0, 100.0], [60.0, 20.0]])
    return Clip(sk, angles, frame_time=0.1)


def _arm_set(clip, elbow_goal, wrist_goal, p_elbow, p_wrist) -> BoundSet:
    T = clip.duration
    always = (0.0, 0.0, T, T)

    def c(name, priority, effector, recruit, goal):
        return BoundConstraint(
            name,
            priority,
            effector,
            np.zeros(3),
            recruit,
            np.eye(3),
            True,
            (BoundGoal("position", np.asarray(goal, float), always),),
        )

    return BoundSet(
        (c("elbow", p_elbow, 1, (0,), elbow_goal), c("wrist", p_wrist, 2, (0, 1), wrist_goal)),
        preserve_joint_angles=True,
        limits={},
        set_to_clip=1.0,
    )


def _arm_points(angles_deg):
    a = np.radians(angles_deg)
    e = L1 * np.stack([np.cos(a[:, 0]), np.sin(a[:, 0]), 0 * a[:, 0]], axis=1)
    s = a[:, 0] + a[:, 1]
    w = e + L2 * np.stack([np.cos(s), np.sin(s), 0 * s], axis=1)
    return e, w


PHI = np.radians(50.0)
G_ELBOW = L1 * np.array([np.cos(PHI), np.sin(PHI), 0.0])  # reachable by the elbow
# 1.6 forearm lengths from the elbow goal (too far for the wrist when the elbow is met), and
# reachable by the wrist alone.
G_WRIST = G_ELBOW + 1.6 * L2 * np.array([np.cos(PHI + 2.0), np.sin(PHI + 2.0), 0.0])


def test_elbow_first_meets_the_elbow_and_the_wrist_gets_the_known_minimum():
    clip = _arm_clip()
    res = edit_clip(clip, _arm_set(clip, G_ELBOW, G_WRIST, 1, 2), settings=STRICT)
    e, w = _arm_points(res.clip.channels)
    np.testing.assert_allclose(e, np.broadcast_to(G_ELBOW, e.shape), atol=1e-6)
    # Given the elbow, the wrist is on a circle of radius L2 about it: the closest it can come
    # to the goal is | |G_w - G_e| - L2 |, along the line from the elbow to the goal.
    d = np.linalg.norm(G_WRIST - G_ELBOW)
    np.testing.assert_allclose(np.linalg.norm(w - G_WRIST, axis=1), abs(d - L2), atol=1e-6)
    np.testing.assert_allclose(res.errors[:, 1], abs(d - L2), atol=1e-6)
    assert np.all(res.errors[:, 0] < 1e-6)
    # With the default halting: the higher level still exact, the lower one close.
    default = edit_clip(clip, _arm_set(clip, G_ELBOW, G_WRIST, 1, 2))
    assert np.all(default.errors[:, 0] < 1e-6 * (L1 + L2))
    np.testing.assert_allclose(default.errors[:, 1], abs(d - L2), atol=1e-4 * (L1 + L2))


def test_wrist_first_meets_the_wrist_and_the_elbow_sits_at_a_closest_admissible_point():
    clip = _arm_clip()
    res = edit_clip(clip, _arm_set(clip, G_ELBOW, G_WRIST, 2, 1), settings=STRICT)
    e, w = _arm_points(res.clip.channels)
    assert np.linalg.norm(G_WRIST) < L1 + L2  # reachable
    np.testing.assert_allclose(w, np.broadcast_to(G_WRIST, w.shape), atol=1e-6)
    # With the wrist held, the elbow is one of the two intersections of the circles |E| = L1
    # and |G_w - E| = L2: its error is the distance from G_e to the one it reached.
    r = np.linalg.norm(G_WRIST)
    a = (L1**2 - L2**2 + r**2) / (2 * r)
    h = np.sqrt(L1**2 - a**2)
    u = G_WRIST / r
    v = np.array([-u[1], u[0], 0.0])
    candidates = [a * u + h * v, a * u - h * v]
    for frame_elbow, err in zip(e, res.errors[:, 0], strict=True):
        dist = [np.linalg.norm(frame_elbow - c) for c in candidates]
        k = int(np.argmin(dist))
        assert dist[k] < 1e-6
        assert err == pytest.approx(np.linalg.norm(candidates[k] - G_ELBOW), abs=1e-6)
    assert np.all(res.errors[:, 1] < 1e-6)


def test_same_level_gives_the_least_squares_compromise():
    clip = _arm_clip()
    res = edit_clip(clip, _arm_set(clip, G_ELBOW, G_WRIST, 1, 1), settings=STRICT)

    def cost(angles_deg):
        e, w = _arm_points(angles_deg[None])
        return float(np.sum((e - G_ELBOW) ** 2) + np.sum((w - G_WRIST) ** 2))

    for f in range(clip.n_frames):
        solved = res.clip.channels[f]
        best = minimize(cost, clip.channels[f], method="BFGS", options={"gtol": 1e-10})
        assert cost(solved) == pytest.approx(best.fun, rel=1e-8, abs=1e-10)
        # Neither goal is met: a compromise, not a priority.
        assert res.errors[f, 0] > 1e-2 and res.errors[f, 1] > 1e-2
        np.testing.assert_allclose(res.errors[f] ** 2 @ np.ones(2), best.fun, rtol=1e-6)


# ----------------------------------------------------------------------------- real clips
def _bind(doc, clip):
    return bind_constraint_set(constraint_set_from_dict(doc), clip)


def _doc(constraints, limits=None, preserve=True):
    doc = {
        "format": "defmove.constraints",
        "version": 1,
        "preserve_joint_angles": preserve,
        "constraints": constraints,
    }
    if limits:
        doc["joint_limits"] = limits
    return doc


def _height(clip):
    return standing_height(clip.skeleton, detect_up_axis(clip.skeleton))


def _short(name, step):
    """Every `step`-th frame of a shared clip (frame time scaled: same duration)."""
    clip = read_bvh(SHARED_BVH / name)
    return replace(clip, channels=clip.channels[::step], frame_time=clip.frame_time * step)


def test_reachable_level_one_is_met_whatever_lower_levels_ask():
    clip = _short("cmu_01_01_jump.bvh", 40)
    T = clip.duration
    always = [0.0, 0.0, T, T]
    doc = _doc(
        [
            {"name": "left foot", "effector": "LeftFoot", "priority": 1},
            {
                "name": "right hand",
                "effector": "RightHand",
                "priority": 1,
                "goals": [{"kind": "offset", "offset": [2.0, 3.0, 1.0], "timing": always}],
            },
            # Lower levels asking for the impossible, and things that fight level 1.
            {
                "name": "head",
                "effector": "Head",
                "priority": 2,
                "goals": [{"kind": "offset", "offset": [40.0, -30.0, 25.0], "timing": always}],
            },
            {
                "name": "left foot away",
                "effector": "LeftToeBase",
                "priority": 3,
                "goals": [{"kind": "offset", "offset": [0.0, 30.0, 0.0], "timing": always}],
            },
            {
                "name": "left hand",
                "effector": "LeftHand",
                "priority": 4,
                "goals": [{"kind": "position", "target": [500.0, 0.0, 0.0], "timing": always}],
            },
        ]
    )
    bound = _bind(doc, clip)
    res = edit_clip(clip, bound)
    assert res.solved.all()
    sk = clip.skeleton
    tol = 6e-5 * _height(clip)
    orig, edited = forward_kinematics(sk, clip.channels), forward_kinematics(sk, res.clip.channels)
    foot, hand = sk.index("LeftFoot"), sk.index("RightHand")
    foot_err = np.linalg.norm(edited.p_world[:, foot] - orig.p_world[:, foot], axis=1)
    hand_goal = orig.p_world[:, hand] + np.array([2.0, 3.0, 1.0])
    hand_err = np.linalg.norm(edited.p_world[:, hand] - hand_goal, axis=1)
    assert foot_err.max() <= tol
    assert hand_err.max() <= tol
    np.testing.assert_allclose(res.errors[:, 0], foot_err, atol=1e-9)
    # The lower levels did get something: the head moved toward its goal.
    head = sk.index("Head")
    moved = np.linalg.norm(edited.p_world[:, head] - orig.p_world[:, head], axis=1)
    assert np.median(moved) > 0.5


def test_lower_level_never_degrades_a_higher_one_through_joints_it_does_not_recruit():
    """The spec's example: a wrist recruiting only the arm keeps its trajectory while a
    lower-priority foot constraint swings the hips."""
    clip = _short("cmu_05_11_dance_pirouette.bvh", 25)
    T = clip.duration
    doc = _doc(
        [
            {
                "name": "wrist",
                "effector": "lHand",
                "priority": 1,
                "recruit": ["lCollar", "lShldr", "lForeArm"],
            },
            {
                "name": "foot",
                "effector": "rFoot",
                "priority": 2,
                "recruit": "root",
                "goals": [
                    {"kind": "offset", "offset": [25.0, 20.0, 15.0], "timing": [0.0, 0.0, T, T]}
                ],
            },
        ]
    )
    res = edit_clip(clip, _bind(doc, clip))
    sk = clip.skeleton
    orig, edited = forward_kinematics(sk, clip.channels), forward_kinematics(sk, res.clip.channels)
    wrist, hip, foot = sk.index("lHand"), sk.index("hip"), sk.index("rFoot")
    wrist_err = np.linalg.norm(edited.p_world[:, wrist] - orig.p_world[:, wrist], axis=1)
    assert wrist_err.max() <= 6e-5 * _height(clip)
    # The hips really moved (translation and rotation), and the foot went toward its goal.
    hip_cols = list(sk.columns(hip))
    assert np.abs(res.clip.channels[:, hip_cols] - clip.channels[:, hip_cols]).max() > 2.0
    foot_move = np.linalg.norm(edited.p_world[:, foot] - orig.p_world[:, foot], axis=1)
    assert np.median(foot_move) > 10.0


def test_joint_limits_are_never_exceeded_and_win_over_constraints():
    clip = _short("cmu_05_11_dance_pirouette.bvh", 12)
    sk = clip.skeleton
    T = clip.duration
    ch = clip.channels
    names = sk.names
    limits: dict[str, dict[str, list[float]]] = {}
    limited_cols = []
    for joint in ("lShldr", "lForeArm", "chest", "abdomen"):
        j = sk.index(joint)
        limits[joint] = {}
        for c in sk.rotation_columns[j]:
            lo, hi = np.percentile(ch[:, c], [20, 80])  # tighter than the original motion
            limits[joint][sk.joints[j].channels[c - sk.channel_start[j]]] = [lo, hi]
            limited_cols.append((c, lo, hi))
    doc = _doc(
        [
            {
                "name": "hand",
                "effector": "lHand",
                "priority": 1,
                # Only limited joints: the goal is out of reach within the limits (with the
                # root recruited it could be reached by moving the whole figure).
                "recruit": ["abdomen", "chest", "lShldr", "lForeArm"],
                "goals": [
                    {
                        "kind": "offset",
                        "offset": [0.0, 40.0, 20.0],
                        "timing": [0.5, 1.0, T - 1.0, T - 0.5],
                    }
                ],
            },
        ],
        limits=limits,
    )
    res = edit_clip(clip, _bind(doc, clip))
    assert res.solved.any() and not res.solved.all()
    out = res.clip.channels
    for c, lo, hi in limited_cols:
        col = out[res.solved, c]
        assert col.min() >= lo and col.max() <= hi, names[sk.channel_joint[c]]
        # Unsolved frames keep the original value, even outside the range.
        np.testing.assert_array_equal(out[~res.solved, c], ch[~res.solved, c])
    # The goal is not reachable within the limits: the limits won.
    assert np.median(res.errors[res.solved, 0]) > 1.0


def test_mobile_frame_goal_holds_while_the_frame_moves():
    """A hand goal in the head's frame, while the head moves in the original motion and because
    a higher-priority constraint pushes it."""
    clip = _short("cmu_05_11_dance_pirouette.bvh", 8)
    sk = clip.skeleton
    T = clip.duration
    target = [12.0, -8.0, 18.0]  # in the head's frame: in front of the face
    doc = _doc(
        [
            {
                "name": "head",
                "effector": "head",
                "priority": 1,
                "goals": [
                    {"kind": "offset", "offset": [8.0, -6.0, 5.0], "timing": [0.0, 1.0, T - 1.0, T]}
                ],
            },
            {
                "name": "hand",
                "effector": "rHand",
                "priority": 2,
                "goals": [
                    {
                        "kind": "position",
                        "target": target,
                        "frame": "head",
                        "timing": [0.0, 1.0, T - 1.0, T],
                    }
                ],
            },
        ]
    )
    res = edit_clip(clip, _bind(doc, clip))
    head, hand = sk.index("head"), sk.index("rHand")
    orig, edited = forward_kinematics(sk, clip.channels), forward_kinematics(sk, res.clip.channels)
    plateau = (clip.times >= 1.0) & (clip.times <= T - 1.0)
    local = to_joint_frame(edited, head, edited.p_world[:, hand])
    np.testing.assert_allclose(
        local[plateau], np.broadcast_to(target, local[plateau].shape), atol=6e-5 * _height(clip)
    )
    # The head frame moved, in the original motion and because of the edit.
    assert np.ptp(orig.p_world[plateau, head], axis=0).max() > 20.0
    head_shift = np.linalg.norm(edited.p_world[:, head] - orig.p_world[:, head], axis=1)
    assert head_shift[plateau].min() > 5.0
    # In the world the hand follows the edited head, not the original one.
    in_orig_head = point_in_joint(orig, head, np.broadcast_to(target, (clip.n_frames, 3)))
    assert np.linalg.norm(edited.p_world[plateau, hand] - in_orig_head[plateau], axis=1).min() > 1


def test_an_unreachable_goal_in_the_roots_frame_leaves_the_root_as_it_was():
    """The benchmark's reference set on CMU jump: the feet held (P1), the elbow (P2) and the
    wrist (P3, out of reach) at points in the root's frame. Turning or moving the root carries
    those goals and effectors along, so nothing asks the edit to move it and preservation keeps
    it original. (With the error in world axes the unmet wrist claimed the root's turn as a task
    direction: the hips turned by up to 9.9°, median 7.3°, over these frames.)"""
    from benchmarks.bench_solver import reference_set
    from solver.kinematics import local_rotations

    clip = read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh")
    clip = clip.with_channels(clip.channels[900:1000])
    res = edit_clip(clip, _bind(reference_set(clip), clip))
    assert res.solved.all() and res.errors[:, 3].min() > 0.3  # the wrist is out of reach
    sk = clip.skeleton
    R0, R1 = (local_rotations(sk, c.channels)[:, 0] for c in (clip, res.clip))
    cos = (np.trace(np.swapaxes(R0, 1, 2) @ R1, axis1=1, axis2=2) - 1) / 2
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-4
    np.testing.assert_allclose(res.clip.channels[:, :3], clip.channels[:, :3], atol=1e-9)
    assert np.abs(res.clip.channels - clip.channels).max() > 10  # the arm did move
