"""The v2 solver tasks (constraint-set-v2.md): orientation, aim and centre of mass.

Their Jacobians against central finite differences of the kernels' own errors (every
dependence: the effector, a mobile goal frame, the aim's goal points, a blend of partly active
aim goals); the orientation blend against the spec's vectors; and solves on a real clip: a
reachable level-1 goal met (orientation and aim within 0.01°, centre of mass within 6e-5 of the
figure's size, computed here from the test's own FK and masses), a lower level giving way to
the optimum a higher one leaves, the higher level kept through joints it does not recruit,
idle frames bit-identical.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from solver.files.bvh import read_bvh
from solver.files.units import skeleton_size
from solver.ik import kernels
from solver.ik.edit import edit_clip
from solver.ik.problem import build_problem, task_error_jacobian
from solver.kinematics import forward_kinematics, point_in_joint
from solver.sets.goals import activity, orientation_blend
from solver.sets.model import BoundConstraint, BoundGoal, BoundSet
from tests.conftest import REPO, SHARED_BVH, SHARED_SPECS
from tests.solver.test_jacobians import H, _shifted

DANCE = "cmu_05_11_dance_pirouette.bvh"


def _clip(name=DANCE, frames=240):
    clip = read_bvh(SHARED_BVH / name)
    return clip.with_channels(clip.channels[:frames])


def _set(*constraints) -> BoundSet:
    return BoundSet(tuple(constraints), preserve_joint_angles=True, limits={}, set_to_clip=1.0)


def _orientation(sk, joint, goals, priority=1, recruit=None, hold=False):
    return BoundConstraint(
        f"turn {sk.names[joint]}",
        priority,
        joint,
        np.zeros(3),
        tuple(sk.chain(joint)) if recruit is None else tuple(recruit),
        np.eye(3),
        hold,
        tuple(goals),
        task="orientation",
    )


def _aim(sk, joint, axis, goals, priority=1, recruit=None, offset=(0.0, 0.0, 0.0), hold=False):
    return BoundConstraint(
        f"aim {sk.names[joint]}",
        priority,
        joint,
        np.asarray(offset, dtype=float),
        tuple(sk.chain(joint)) if recruit is None else tuple(recruit),
        np.zeros((2, 3)),
        hold,
        tuple(goals),
        task="aim",
        aim_axis=np.asarray(axis, dtype=float),
    )


def _segments(sk):
    """The test's own masses: each joint with children carries a segment from its origin to the
    mean of its children's offsets, mass ∝ the segment's length, at its midpoint."""
    joints, points, masses = [], [], []
    for j in range(sk.n_joints):
        kids = sk.children(j)
        if not kids:
            continue
        end = np.mean([sk.offsets[c] for c in kids], axis=0)
        if np.linalg.norm(end) == 0:
            continue
        joints.append(j)
        points.append(end / 2)
        masses.append(np.linalg.norm(end))
    masses = np.array(masses)
    return tuple(joints), np.array(points), masses / masses.sum()


def _com(sk, goals, rows=None, priority=1, hold=False):
    joints, points, weights = _segments(sk)
    movable = tuple(j for j in range(sk.n_joints) if sk.rotation_columns[j] or j == 0)
    return BoundConstraint(
        "balance",
        priority,
        0,
        np.zeros(3),
        movable,
        np.eye(3) if rows is None else rows,
        hold,
        tuple(goals),
        task="com",
        com_joints=joints,
        com_points=points,
        com_weights=weights,
    )


def _com_of(sk, channels, c):
    pose = forward_kinematics(sk, channels)
    x = np.zeros((channels.shape[0], 3))
    for j, pt, w in zip(c.com_joints, c.com_points, c.com_weights, strict=True):
        x += w * point_in_joint(pose, j, pt)
    return x


def _fd_check(problem, frames):
    """The kernels' task Jacobian equals minus the central difference of their error."""
    n = problem.plan.columns.size
    for f in frames:
        values = problem.base_values[problem.row(f)]
        e, J = task_error_jacobian(problem, f, values)
        assert np.abs(e).max() > 1e-3  # the check is not at a trivial zero
        J_fd = np.zeros_like(J)
        for i in range(n):
            ep, _ = task_error_jacobian(problem, f, *_shifted(problem.plan, values, i, H))
            em, _ = task_error_jacobian(problem, f, *_shifted(problem.plan, values, i, -H))
            J_fd[:, i] = -(ep - em) / (2 * H)
        scale = max(1.0, np.abs(J).max())
        np.testing.assert_allclose(J, J_fd, atol=2e-5 * scale, rtol=1e-5)


ALWAYS = (0.0, 0.0, 1e9, 1e9)


class TestJacobians:
    def test_orientation_world_goal(self):
        clip = _clip()
        sk = clip.skeleton
        hand = sk.index("lHand")
        q = Rotation.from_euler("xyz", [80, -20, 30], degrees=True).as_quat()
        c = _orientation(sk, hand, [BoundGoal("orientation", q, ALWAYS)])
        problem = build_problem(clip, _set(c))
        _fd_check(problem, (10, 120, 200))

    def test_orientation_in_a_mobile_frame_that_shares_joints(self):
        clip = _clip()
        sk = clip.skeleton
        hand, chest = sk.index("lHand"), sk.index("chest")
        q = Rotation.from_euler("zyx", [40, 10, -60], degrees=True).as_quat()
        goals = [BoundGoal("turn", q, ALWAYS, chest)]
        problem = build_problem(clip, _set(_orientation(sk, hand, goals)))
        _fd_check(problem, (10, 200))

    def test_aim_at_one_world_goal(self):
        clip = _clip()
        sk = clip.skeleton
        head = sk.index("head")
        goal = BoundGoal("position", np.array([40.0, 70.0, 30.0]), ALWAYS)
        c = _aim(sk, head, (0.0, 0.2, 1.0), [goal], offset=(0.0, 3.0, 1.0))
        _fd_check(build_problem(clip, _set(c)), (10, 120, 200))

    def test_aim_blend_of_partly_active_goals_one_in_a_mobile_frame(self):
        clip = _clip()
        sk = clip.skeleton
        head, hand = sk.index("head"), sk.index("lHand")
        T = clip.duration
        goals = [
            BoundGoal("position", np.array([40.0, 70.0, 30.0]), (0.0, 0.5 * T, T, T)),
            BoundGoal("position", np.array([0.0, -3.0, 2.0]), (0.0, T, T, T), hand),
        ]
        recruit = sorted({*sk.chain(head), *sk.chain(hand)})
        c = _aim(sk, head, (0.0, 0.0, 1.0), goals, recruit=recruit)
        problem = build_problem(clip, _set(c))
        # Activities below 1 on these frames: the blend's own derivative is exercised.
        assert activity(clip.times[[30, 60]], goals[0].timing).max() < 1
        _fd_check(problem, (30, 60))

    def test_centre_of_mass(self):
        clip = _clip()
        sk = clip.skeleton
        c = _com(sk, [BoundGoal("offset", np.array([5.0, 0.0, 0.0]), ALWAYS)])
        _fd_check(build_problem(clip, _set(c)), (10, 200))


def test_left_jacobian_inverse_turns_a_rate_into_the_rate_of_the_rotation_vector():
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = rng.normal(size=3)
        phi = u / np.linalg.norm(u) * rng.uniform(0, 3.0)  # |φ| < π: no wrap-around
        omega = rng.normal(size=3)
        h = 1e-6
        plus = Rotation.from_rotvec(h * omega) * Rotation.from_rotvec(phi)
        minus = Rotation.from_rotvec(-h * omega) * Rotation.from_rotvec(phi)
        rate = (plus.as_rotvec() - minus.as_rotvec()) / (2 * h)
        Jinv = np.empty((3, 3))
        kernels.left_jacobian_inverse(phi, Jinv)
        np.testing.assert_allclose(Jinv @ omega, rate, atol=1e-6)


def test_orientation_blend_matches_the_spec_vectors():
    spec = json.loads((SHARED_SPECS / "vectors" / "orientation_blend.json").read_text())
    q0 = Rotation.from_quat(spec["q0"]).as_matrix()
    kinds = [g["kind"] for g in spec["goals"]]
    rotations = np.array([g["rotation"] for g in spec["goals"]])
    for case in spec["expected"]:
        t = np.array([case["t"]])
        a = np.stack([activity(t, g["timing"]) for g in spec["goals"]])
        np.testing.assert_allclose(a[:, 0], case["activities"], atol=1e-12)
        got = Rotation.from_matrix(orientation_blend(q0[None], kinds, rotations, a)[0]).as_quat()
        want = np.asarray(case["orientation"])
        assert abs(abs(got @ want) - 1.0) < 1e-9, (case["t"], got, want)


@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(0.0, 1.0),
)
def test_aim_blend_is_the_slerp_of_directions(d0, D, w):
    d0, D = np.array(d0), np.array(D)
    if np.linalg.norm(d0) < 0.1 or np.linalg.norm(D) < 0.1:
        return
    d0 /= np.linalg.norm(d0)
    out = np.empty(3)
    kernels.aim_blend(d0, D[None], np.array([w]), out)
    Dn = D / np.linalg.norm(D)
    angle = np.arccos(np.clip(d0 @ Dn, -1, 1))
    if angle > np.pi - 1e-3:
        return  # opposite: any arc
    assert abs(np.linalg.norm(out) - 1) < 1e-12
    # On the great circle from d0 to D, at w of the way.
    np.testing.assert_allclose(np.arccos(np.clip(out @ d0, -1, 1)), w * angle, atol=1e-7)
    np.testing.assert_allclose(np.arccos(np.clip(out @ Dn, -1, 1)), (1 - w) * angle, atol=1e-7)


def _angle_between(u, v):
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1, 1)))


class TestSolves:
    """On the CMU pirouette: goals eased in over 0.2 s, held, eased out."""

    def test_level_one_orientation_is_met_and_idle_frames_are_untouched(self):
        clip = _clip()
        sk = clip.skeleton
        hand = sk.index("lHand")
        timing = (0.3, 0.5, 1.2, 1.4)
        q = Rotation.from_euler("xyz", [90, 0, 30], degrees=True)
        c = _orientation(sk, hand, [BoundGoal("orientation", q.as_quat(), timing)])
        res = edit_clip(clip, _set(c))
        plateau = (clip.times >= 0.5) & (clip.times <= 1.2)
        R = forward_kinematics(sk, res.clip.channels).R_world[:, hand]
        angle = np.degrees(np.linalg.norm((q * Rotation.from_matrix(R).inv()).as_rotvec(), axis=1))
        assert angle[plateau].max() < 0.01
        np.testing.assert_allclose(res.errors[plateau, 0], angle[plateau], atol=1e-4)
        idle = (clip.times < 0.3) | (clip.times > 1.4)
        assert np.array_equal(res.clip.channels[idle], clip.channels[idle])

    def test_level_one_aim_is_met(self):
        clip = _clip()
        sk = clip.skeleton
        head = sk.index("head")
        target = np.array([40.0, 70.0, 30.0])
        c = _aim(sk, head, (0.0, 0.0, 1.0), [BoundGoal("position", target, (0.3, 0.5, 1.2, 1.4))])
        res = edit_clip(clip, _set(c))
        pose = forward_kinematics(sk, res.clip.channels)
        axis = pose.R_world[:, head] @ np.array([0.0, 0.0, 1.0])
        plateau = (clip.times >= 0.5) & (clip.times <= 1.2)
        angle = _angle_between(axis, target - pose.p_world[:, head])
        assert angle[plateau].max() < 0.01
        original = forward_kinematics(sk, clip.channels)
        axis0 = original.R_world[:, head] @ np.array([0.0, 0.0, 1.0])
        assert _angle_between(axis0, target - original.p_world[:, head])[plateau].min() > 10

    def test_centre_of_mass_goal_is_met_within_6e_5_of_the_size(self):
        clip = _clip()
        sk = clip.skeleton
        size = skeleton_size(sk)
        line = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Y up: the ground coordinates
        goal = BoundGoal("offset", np.array([0.05 * size, 0.0, 0.0]), (0.3, 0.5, 1.2, 1.4))
        c = _com(sk, [goal], rows=line)
        res = edit_clip(clip, _set(c))
        x, x0 = _com_of(sk, res.clip.channels, c), _com_of(sk, clip.channels, c)
        plateau = (clip.times >= 0.5) & (clip.times <= 1.2)
        miss = np.abs((x - x0 - goal.value)[:, [0, 2]])[plateau]
        assert miss.max() < 6e-5 * size

    def test_an_aim_gives_way_to_a_held_orientation_of_the_same_joints(self):
        """Both recruit the head's own rotation only (which does not move the effector point,
        its origin): with the head's orientation held at level 1 the aim cannot turn the axis,
        and its error is the original angle to the target (the optimum level 1 leaves). (With
        the chain recruited the body would carry the head to where the held axis points at the
        target: that optimum has no closed form.)"""
        clip = _clip(frames=120)
        sk = clip.skeleton
        head = sk.index("head")
        chain = (head,)
        hold = _orientation(sk, head, [], priority=1, recruit=chain, hold=True)
        target = np.array([40.0, 70.0, 30.0])
        timing = (0.2, 0.4, 0.7, 0.9)
        aim = _aim(sk, head, (0.0, 0.0, 1.0), [BoundGoal("position", target, timing)], 2, chain)
        res = edit_clip(clip, _set(hold, aim))
        plateau = (clip.times >= 0.4) & (clip.times <= 0.7)
        assert res.errors[plateau, 0].max() < 0.01
        original = forward_kinematics(sk, clip.channels)
        axis0 = original.R_world[:, head] @ np.array([0.0, 0.0, 1.0])
        want = _angle_between(axis0, target - original.p_world[:, head])
        np.testing.assert_allclose(res.errors[plateau, 1], want[plateau], atol=0.05)

    def test_a_held_hand_orientation_survives_an_aim_through_joints_it_does_not_recruit(self):
        """Level 1 turns the left hand with the arm only; level 2 aims the head with the spine,
        which carries the arm: level 1 stays met while level 2 moves the spine."""
        clip = _clip()
        sk = clip.skeleton
        hand, head = sk.index("lHand"), sk.index("head")
        arm = [j for j in sk.chain(hand) if j not in sk.chain(head)]
        spine = list(sk.chain(head))
        timing = (0.3, 0.5, 1.2, 1.4)
        q = Rotation.from_euler("xyz", [60, 20, -30], degrees=True).as_quat()
        turn = _orientation(sk, hand, [BoundGoal("orientation", q, timing)], 1, arm)
        target = np.array([-60.0, 40.0, 60.0])
        aim = _aim(sk, head, (0.0, 0.0, 1.0), [BoundGoal("position", target, timing)], 2, spine)
        res = edit_clip(clip, _set(turn, aim))
        plateau = (clip.times >= 0.5) & (clip.times <= 1.2)
        assert res.errors[plateau, 0].max() < 0.01
        spine_cols = [c for j in spine for c in sk.rotation_columns[j]]
        moved = np.abs(res.clip.channels[:, spine_cols] - clip.channels[:, spine_cols]).max()
        assert moved > 5.0  # the spine did turn


@pytest.mark.parametrize("task", ["orientation", "aim", "com"])
def test_a_goal_value_change_rebuilds_or_retargets_to_the_same_problem(task):
    """The editor's drag path (prepare_edit with reuse) on the new tasks gives the arrays of a
    fresh build."""
    from solver.ik.edit import prepare_edit

    clip = _clip(frames=60)
    sk = clip.skeleton
    head = sk.index("head")
    make = {
        "orientation": lambda v: _orientation(
            sk, head, [BoundGoal("orientation", Rotation.from_rotvec(v).as_quat(), ALWAYS)]
        ),
        "aim": lambda v: _aim(sk, head, (0, 0, 1), [BoundGoal("position", 50 * v, ALWAYS)]),
        "com": lambda v: _com(sk, [BoundGoal("offset", v, ALWAYS)]),
    }[task]
    first = prepare_edit(clip, _set(make(np.array([0.1, 0.2, 0.3]))))
    bound = _set(make(np.array([0.3, -0.2, 0.1])))
    again, fresh = prepare_edit(clip, bound, reuse=first), prepare_edit(clip, bound)
    for a, b in zip(again.problem.task_args, fresh.problem.task_args, strict=True):
        np.testing.assert_array_equal(a, b)


def _demo_v2_edit(look_at_hand: bool):
    """The demo dance (120 fps) with a v2 edit eased in and out over 0.25 s on three levels:
    the centre of mass moved 4 % of the size over the ground, the left palm turned 60° about
    the vertical, the head looking at the left hand or at a fixed point 25° off its axis at
    2.4 s."""
    clip = read_bvh(REPO / "resources" / "demo_dance.bvh")
    sk = clip.skeleton
    size = skeleton_size(sk)
    hand, head = sk.index("lHand"), sk.index("head")
    timing = (1.5, 1.75, 3.0, 3.25)
    line = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    com = _com(sk, [BoundGoal("offset", np.array([0.04 * size, 0.0, 0.0]), timing)], line, 1)
    turn = Rotation.from_euler("y", 60, degrees=True).as_quat()
    palm = _orientation(sk, hand, [BoundGoal("turn", turn, timing)], 2)
    axis = np.array([0.0, 0.0, 1.0])
    if look_at_hand:
        goal = BoundGoal("position", np.zeros(3), timing, hand)
    else:
        pose = forward_kinematics(sk, clip.channels)
        mid = round(2.4 / clip.frame_time)
        d = Rotation.from_euler("y", 25, degrees=True).apply(pose.R_world[mid, head] @ axis)
        goal = BoundGoal("position", pose.p_world[mid, head] + 100 * d, timing)
    look = _aim(sk, head, axis, [goal], 3)
    return clip, edit_clip(clip, _set(com, palm, look))


def test_the_v2_demo_edit_meets_every_level_and_adds_no_pop_and_no_jitter():
    """Issue 7's smoothness rule on the v2 demo edit: balance, palm, head looking at the hand."""
    from solver.ik.smoothness import edit_smoothness
    from tests.solver.test_smoothness import describe

    clip, res = _demo_v2_edit(look_at_hand=True)
    plateau = (clip.times >= 1.75) & (clip.times <= 3.0)
    assert res.errors[plateau].max() < 0.01  # 6e-5 of the size for the centre of mass, 0.01°
    s = edit_smoothness(clip, res.clip)
    assert s.holds_beyond_original, describe(s)


@pytest.mark.xfail(
    strict=True,
    reason="a fold of the redundancy resolution (issue 7): the head aimed at a fixed point "
    "while the dancer turns: the spine's twist branch the continuation follows ends near 2.1 s "
    "(iterations 5 -> 42) and the spine and head jump ~60° to the other branch",
)
def test_a_fixed_aim_target_on_a_turning_dancer_adds_no_pop():
    from solver.ik.smoothness import edit_smoothness
    from tests.solver.test_smoothness import describe

    clip, res = _demo_v2_edit(look_at_hand=False)
    s = edit_smoothness(clip, res.clip)
    assert s.holds_beyond_original, describe(s)


def test_an_aim_goal_at_the_effector_point_has_no_direction_and_no_error():
    """A goal on the effector point itself (here: the head's origin, in the head's frame)
    leaves that frame's aim unconstrained: nothing moves, and the error is NaN (the report's
    null), on the whole solve and on the editor's one-frame solve."""
    from solver.ik.edit import prepare_edit

    clip = _clip(frames=60)
    sk = clip.skeleton
    head = sk.index("head")
    c = _aim(sk, head, (0, 0, 1), [BoundGoal("position", np.zeros(3), ALWAYS, head)])
    prepared = prepare_edit(clip, _set(c))
    res = prepared.solve()
    assert res.solved.all() and np.isnan(res.errors[:, 0]).all()
    np.testing.assert_allclose(res.clip.channels, clip.channels, atol=1e-9)
    channels, err = prepared.solve_frame(10)
    assert np.isnan(err[0])
    np.testing.assert_allclose(channels, clip.channels[10], atol=1e-9)


def test_the_bundled_v2_demo_meets_every_level_smoothly():
    """resources/demo_v2.json on the demo dance: feet and the centre of mass's ground path held
    at level 1, the left palm turned flat at a wrist height at level 2, the head looking at the
    left hand at level 3, all met and no pop."""
    from solver.ik.smoothness import edit_smoothness
    from solver.sets.binding import bind_constraint_set
    from solver.sets.io import load_constraint_set
    from tests.solver.test_smoothness import describe

    clip = read_bvh(REPO / "resources" / "demo_dance.bvh")
    bound = bind_constraint_set(load_constraint_set(REPO / "resources" / "demo_v2.json"), clip)
    assert {c.task for c in bound.constraints} == {"point", "com", "orientation", "aim"}
    res = edit_clip(clip, bound)
    solved = res.solved
    assert solved.sum() > 100
    size = skeleton_size(clip.skeleton)
    for k, c in enumerate(bound.constraints):
        worst = np.nanmax(res.errors[solved, k])
        assert worst < (0.01 if c.task in ("orientation", "aim") else 6e-5 * size), c.name
    s = edit_smoothness(clip, res.clip)
    assert s.holds_beyond_original, describe(s)


def test_a_balance_goal_with_the_masses_override_is_met_by_the_tests_own_centre_of_mass():
    """A v2 file with `masses` on the pirouette: only the listed joints carry mass, each at the
    midpoint of its segment (constraint-set-v2.md). The test computes that centre of mass with
    its own FK and segment ends (the mean of a joint's children's offsets) and finds the goal
    met within 6e-5 of the figure's size."""
    from solver.sets.binding import bind_constraint_set
    from solver.sets.io import constraint_set_from_dict

    clip = _clip()
    sk = clip.skeleton
    size = skeleton_size(sk)
    masses = {"abdomen": 20.0, "chest": 25.0, "lThigh": 10.0, "rThigh": 10.0, "lShin": 4.0}
    doc = {
        "format": "defmove.constraints",
        "version": 2,
        "units": "clip",
        "masses": masses,
        "constraints": [
            {
                "name": "balance",
                "effector": "centre_of_mass",
                "priority": 1,
                "constrain": {"line": [0, 1, 0]},
                "goals": [
                    {
                        "kind": "offset",
                        "offset": [0.04 * size, 0, 0],
                        "timing": [0.3, 0.5, 1.2, 1.4],
                    }
                ],
            }
        ],
    }
    bound = bind_constraint_set(constraint_set_from_dict(doc), clip)
    res = edit_clip(clip, bound)

    def com(channels):
        pose = forward_kinematics(sk, channels)
        total, x = 0.0, np.zeros((channels.shape[0], 3))
        for name, m in masses.items():
            j = sk.index(name)
            end = np.mean([sk.offsets[c] for c in sk.children(j)], axis=0)
            x += m * point_in_joint(pose, j, end / 2)
            total += m
        return x / total

    x, x0 = com(res.clip.channels), com(clip.channels)
    plateau = (clip.times >= 0.5) & (clip.times <= 1.2)
    miss = (x - x0)[plateau][:, [0, 2]] - [0.04 * size, 0.0]
    assert np.abs(miss).max() < 6e-5 * size
    assert np.abs(res.errors[plateau, 0]).max() < 6e-5 * size
