"""Goals over time: smoothstep activity, the blend, mobile frames, hold_when_inactive."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.clip import Clip
from solver.kinematics import Pose, forward_kinematics, point_in_joint, to_joint_frame
from solver.sets.binding import bind_constraint_set
from solver.sets.goals import (
    activity,
    activity_span,
    goal_track,
    goal_tracks,
    instantaneous_goal,
)
from solver.sets.io import constraint_set_from_dict
from solver.sets.model import BoundConstraint
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_SPECS, set_document
from tests.solver.skeletons import POS, right_arm_skeleton

VECTORS = SHARED_SPECS / "vectors"
TOL = 1e-9
SKEL = right_arm_skeleton()
J = {name: i for i, name in enumerate(SKEL.names)}


def _moving_clip(frames: int = 121, frame_time: float = 1 / 60, seed: int = 1) -> Clip:
    """Smooth motion on every channel, root translation included."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None] * frame_time
    amp = rng.uniform(5.0, 40.0, SKEL.n_channels)
    freq = rng.uniform(0.3, 1.5, SKEL.n_channels)
    phase = rng.uniform(0, 2 * np.pi, SKEL.n_channels)
    channels = amp * np.sin(2 * np.pi * freq * t + phase)
    return Clip(SKEL, channels, frame_time)


def _edited(clip: Clip, seed: int = 7) -> Pose:
    """An edited pose: every channel perturbed, so every mobile frame moves differently."""
    rng = np.random.default_rng(seed)
    bump = rng.normal(0.0, 15.0, clip.channels.shape[1])
    wobble = np.sin(np.linspace(0, 3, clip.n_frames))[:, None] * rng.normal(0, 10, bump.shape)
    return forward_kinematics(SKEL, clip.channels + bump + wobble)


def _bind(constraint: dict, clip: Clip) -> BoundConstraint:
    doc = set_document(constraints=[{"name": "c", "priority": 1, **constraint}])
    return bind_constraint_set(constraint_set_from_dict(doc), clip).constraints[0]


def _goal_doc(kind: str, value, frame: str, timing) -> dict:
    """A goal as a set file writes it: a position's `target` or an offset's `offset`."""
    key = "target" if kind == "position" else "offset"
    return {"kind": kind, key: value, "frame": frame, "timing": timing}


def _weights(track) -> np.ndarray:
    return np.stack([term.weight for term in track.terms])


# ------------------------------------------------------------------------ activity
def test_activity_matches_the_spec_vectors():
    vectors = json.loads((VECTORS / "activity.json").read_text(encoding="utf-8"))
    assert vectors["cases"]
    for case in vectors["cases"]:
        samples = np.array(case["samples"], dtype=float)
        got = activity(samples[:, 0], case["timing"])
        np.testing.assert_allclose(got, samples[:, 1], atol=TOL, rtol=0, err_msg=case["timing"])


def test_activity_is_the_smoothstep_on_the_ramps():
    t = np.linspace(1.0, 3.0, 201)
    a = activity(t, (1.0, 3.0, 4.0, 6.0))
    s = (t - 1.0) / 2.0
    np.testing.assert_allclose(a, 3 * s**2 - 2 * s**3, atol=1e-15)
    t = np.linspace(4.0, 6.0, 201)
    s = (6.0 - t) / 2.0
    np.testing.assert_allclose(activity(t, (1.0, 3.0, 4.0, 6.0)), 3 * s**2 - 2 * s**3, atol=1e-15)


def test_full_clip_timing_covers_the_last_frame_despite_rounding():
    times = np.arange(4) * 0.1  # times[3] is 0.30000000000000004
    assert times[-1] > 0.3
    np.testing.assert_array_equal(activity(times, (0.0, 0.0, 0.3, 0.3)), np.ones(4))
    # A zero-length window is active only at its instant.
    np.testing.assert_array_equal(
        activity(np.array([0.9, 1.0, 1.1]), (1.0, 1.0, 1.0, 1.0)), [0.0, 1.0, 0.0]
    )


# ------------------------------------------------------------------------ the blend (world)
def test_blend_matches_the_spec_vector():
    vec = json.loads((VECTORS / "blend.json").read_text(encoding="utf-8"))
    times = np.array([e["t"] for e in vec["expected"]])
    # One root joint whose origin stays at p0 on every frame: the effector.
    skel = Skeleton([Joint("root", -1, (0.0, 0.0, 0.0), POS)])
    clip = Clip(skel, np.tile(vec["p0"], (len(times), 1)), 0.25)
    pose = forward_kinematics(skel, clip.channels)
    goals = []
    for g in vec["goals"]:
        key = "target" if g["kind"] == "position" else "offset"
        goals.append(_goal_doc(g["kind"], g[key], "world", g["timing"]))
    constraint = {"name": "e", "effector": "root", "priority": 1, "goals": goals}
    c = bind_constraint_set(
        constraint_set_from_dict(set_document(constraints=[constraint])), clip
    ).constraints[0]
    track = goal_track(c, times, pose)
    want_a = np.array([e["activities"] for e in vec["expected"]])
    got_a = np.stack([activity(times, g.timing) for g in c.goals], axis=1)
    np.testing.assert_allclose(got_a, want_a, atol=TOL, rtol=0)
    want_g = np.array([e["goal"] for e in vec["expected"]])
    np.testing.assert_allclose(instantaneous_goal(track, pose), want_g, atol=TOL, rtol=0)
    assert (want_a.sum(axis=1) > 1).any(), "the vector must exercise sum(a) > 1"


def test_world_goals_follow_the_spec_formula_on_a_moving_effector():
    clip = _moving_clip()
    pose = forward_kinematics(SKEL, clip.channels)
    goals = [
        {"kind": "position", "target": [10.0, 100.0, -5.0], "timing": [0.1, 0.4, 0.8, 1.2]},
        {"kind": "offset", "offset": [0.0, 7.0, 3.0], "timing": [0.5, 0.7, 1.0, 1.9]},
        {"kind": "position", "target": [-20.0, 80.0, 0.0], "timing": [0.6, 0.6, 0.9, 1.4]},
    ]
    c = _bind({"effector": "RHand", "offset": [-4.0, 1.0, 0.5], "goals": goals}, clip)
    times = clip.times
    track = goal_track(c, times, pose)
    p0 = point_in_joint(pose, J["RHand"], [-4.0, 1.0, 0.5])
    a = np.stack([activity(times, g["timing"]) for g in goals])
    G = np.stack(
        [np.broadcast_to(g["target"], p0.shape) for g in goals[:1]]
        + [
            p0 + goals[1]["offset"],
            np.broadcast_to(goals[2]["target"], p0.shape),
        ]
    )
    S = a.sum(axis=0)
    expected = p0 + np.einsum("if,ifk->fk", a, G - p0) / np.maximum(1.0, S)[:, None]
    # With world goals the edited pose does not matter.
    for current in (pose, _edited(clip)):
        np.testing.assert_allclose(instantaneous_goal(track, current), expected, atol=TOL)
    assert (S > 1).any() and (S == 0).any()


def test_overlapping_position_goals_average_when_both_are_full():
    clip = _moving_clip(frames=61)
    pose = forward_kinematics(SKEL, clip.channels)
    A, B = np.array([1.0, 2.0, 3.0]), np.array([5.0, -2.0, 9.0])
    goals = [
        {"kind": "position", "target": A.tolist(), "timing": [0.0, 0.2, 0.6, 0.8]},
        {"kind": "position", "target": B.tolist(), "timing": [0.1, 0.3, 0.5, 0.9]},
    ]
    track = goal_track(_bind({"effector": "RHand", "goals": goals}, clip), clip.times, pose)
    both = (clip.times >= 0.3) & (clip.times <= 0.5)
    assert both.sum() > 5
    np.testing.assert_allclose(
        instantaneous_goal(track, pose)[both], np.tile((A + B) / 2, (both.sum(), 1)), atol=TOL
    )


# ------------------------------------------------------------------------ mobile frames
@pytest.mark.parametrize("frame", ["Spine", "RArm", "Hips"])
def test_position_goal_in_a_mobile_frame_sits_on_the_target_in_the_edited_frame(frame):
    clip = _moving_clip()
    original, edited = forward_kinematics(SKEL, clip.channels), _edited(clip)
    target = np.array([5.0, 20.0, -3.0])
    timing = [0.3, 0.6, 1.2, 1.6]
    goal = {"kind": "position", "target": target.tolist(), "frame": frame, "timing": timing}
    c = _bind({"effector": "RHand", "offset": [-3.0, 1.0, 0.0], "goals": [goal]}, clip)
    track = goal_track(c, clip.times, original)
    g = instantaneous_goal(track, edited)
    f = J[frame]
    # The edit really moves the frame, so this is not the trivial case.
    assert np.abs(edited.p_world[:, f] - original.p_world[:, f]).max() > 1.0
    plateau = (clip.times >= timing[1]) & (clip.times <= timing[2])
    local = to_joint_frame(edited, f, g)
    np.testing.assert_allclose(local[plateau], np.tile(target, (plateau.sum(), 1)), atol=TOL)
    # On the ramps: the blend of the original relative position and the target, in the
    # edited frame.
    p0 = point_in_joint(original, J["RHand"], [-3.0, 1.0, 0.0])
    p0_local = to_joint_frame(original, f, p0)
    a = activity(clip.times, timing)[:, None]
    ramp = (a[:, 0] > 0) & (a[:, 0] < 1)
    assert ramp.sum() > 10
    np.testing.assert_allclose(local[ramp], ((1 - a) * p0_local + a * target)[ramp], atol=TOL)
    # Outside the goal's window (hold_when_inactive): the original world trajectory.
    idle = a[:, 0] == 0
    np.testing.assert_allclose(g[idle], p0[idle], atol=TOL)


def test_offset_goal_in_a_mobile_frame_keeps_the_relative_position_plus_offset():
    clip = _moving_clip()
    original, edited = forward_kinematics(SKEL, clip.channels), _edited(clip, seed=3)
    offset = np.array([0.0, 4.0, -2.0])
    timing = [0.2, 0.5, 1.5, 1.8]
    goal = {"kind": "offset", "offset": offset.tolist(), "frame": "RArm", "timing": timing}
    c = _bind({"effector": "RHand", "goals": [goal]}, clip)
    g = instantaneous_goal(goal_track(c, clip.times, original), edited)
    p0 = original.p_world[:, J["RHand"]]
    relative = to_joint_frame(original, J["RArm"], p0)
    plateau = (clip.times >= timing[1]) & (clip.times <= timing[2])
    local = to_joint_frame(edited, J["RArm"], g)
    np.testing.assert_allclose(local[plateau], (relative + offset)[plateau], atol=TOL)
    # ...and not where the original world trajectory plus offset would be.
    assert np.abs(g[plateau] - (p0 + offset)[plateau]).max() > 1.0


def test_mixed_frames_follow_the_goals_api_formula():
    clip = _moving_clip()
    original, edited = forward_kinematics(SKEL, clip.channels), _edited(clip)
    goals = [
        _goal_doc("position", [3.0, 2.0, 1.0], "Spine", [0.1, 0.5, 1.0, 1.5]),
        _goal_doc("offset", [1.0, 0.0, 2.0], "world", [0.3, 0.6, 1.1, 1.4]),
        _goal_doc("offset", [0.0, -3.0, 0.0], "Spine", [0.9, 1.0, 1.8, 1.9]),
        _goal_doc("position", [0.0, 5.0, 0.0], "RThigh", [0.4, 0.4, 0.7, 0.9]),
    ]
    offset = np.array([1.0, 2.0, 0.0])
    c = _bind({"effector": "RHand", "offset": offset.tolist(), "goals": goals}, clip)
    track = goal_track(c, clip.times, original)
    assert len(track.terms) == 3  # one term per distinct frame: world, Spine, RThigh
    got = instantaneous_goal(track, edited)
    for k, t in enumerate(clip.times):
        p0 = original.p_world[k, J["RHand"]] + original.R_world[k, J["RHand"]] @ offset
        a = np.array([activity(np.array([t]), g["timing"])[0] for g in goals])
        S = a.sum()
        if S == 0:
            np.testing.assert_allclose(got[k], p0, atol=TOL)
            continue
        an = a / max(1.0, S)
        g = np.zeros(3)
        for i, goal in enumerate(goals):
            if goal["frame"] == "world":
                R0, o0, R1, o1 = np.eye(3), np.zeros(3), np.eye(3), np.zeros(3)
            else:
                f = J[goal["frame"]]
                R0, o0 = original.R_world[k, f], original.p_world[k, f]
                R1, o1 = edited.R_world[k, f], edited.p_world[k, f]
            p0_local = R0.T @ (p0 - o0)
            if goal["kind"] == "position":
                G_local = np.array(goal["target"])
            else:
                G_local = p0_local + goal["offset"]
            local = (1 - an.sum()) * a[i] / S * p0_local + an[i] * G_local
            g += R1 @ local + (1 - an.sum()) * a[i] / S * o1 + an[i] * o1
        np.testing.assert_allclose(got[k], g, atol=1e-8, err_msg=f"frame {k}")


# ------------------------------------------------------------------------ holding
@pytest.mark.parametrize("hold", [True, False])
def test_hold_when_inactive(hold):
    clip = _moving_clip()
    pose = forward_kinematics(SKEL, clip.channels)
    timing = [0.5, 0.7, 1.0, 1.2]
    goal = {"kind": "offset", "offset": [0.0, 5.0, 0.0], "timing": timing}
    c = _bind({"effector": "RHand", "hold_when_inactive": hold, "goals": [goal]}, clip)
    track = goal_track(c, clip.times, pose)
    inside = (clip.times > timing[0]) & (clip.times < timing[3])
    np.testing.assert_array_equal(track.goal_active, inside)
    np.testing.assert_array_equal(track.constrained, np.ones_like(inside) if hold else inside)
    g = instantaneous_goal(track, _edited(clip))
    p0 = pose.p_world[:, J["RHand"]]
    # The hold goal is the original world trajectory, whatever the edit does.
    np.testing.assert_allclose(g[~inside], p0[~inside], atol=TOL)
    np.testing.assert_allclose(_weights(track).sum(axis=0), 1.0, atol=1e-12)


@pytest.mark.parametrize("hold", [True, False])
def test_constraint_without_goals_holds_its_original_trajectory_everywhere(hold):
    clip = _moving_clip()
    pose = forward_kinematics(SKEL, clip.channels)
    c = _bind({"effector": "RForeArm", "offset": [0, 1, 0], "hold_when_inactive": hold}, clip)
    track = goal_track(c, clip.times, pose)
    assert track.constrained.all() and not track.goal_active.any()
    want = point_in_joint(pose, J["RForeArm"], [0, 1, 0])
    np.testing.assert_allclose(instantaneous_goal(track, _edited(clip)), want, atol=TOL)


def test_tracks_of_a_bound_set_and_a_subset_of_frames():
    clip = _moving_clip()
    goal = _goal_doc("position", [1, 2, 3], "Spine", [0, 1, 1, 2])
    doc = set_document(
        constraints=[
            {"name": "a", "effector": "RHand", "priority": 1, "goals": [goal]},
            {"name": "b", "effector": "RThigh", "priority": 2},
        ]
    )
    bound = bind_constraint_set(constraint_set_from_dict(doc), clip)
    original, edited = forward_kinematics(SKEL, clip.channels), _edited(clip)
    tracks = goal_tracks(bound, clip.times, original)
    assert len(tracks) == 2
    full = instantaneous_goal(tracks[0], edited)
    idx = np.array([3, 50, 51, 100])
    part = tracks[0].frames(idx)
    sub = Pose(edited.R_world[idx], edited.p_world[idx])
    np.testing.assert_allclose(instantaneous_goal(part, sub), full[idx], atol=1e-12)
    with pytest.raises(ValueError, match="frames"):
        instantaneous_goal(part, edited)


# ------------------------------------------------------------------------ properties
_frames = st.sampled_from(["world", "Hips", "Spine", "RArm", "RForeArm", "RHand", "RThigh"])
_coord = st.floats(-50, 50, allow_nan=False)


@st.composite
def _timing(draw, min_ramp: float = 0.0):
    t0 = draw(st.floats(-0.5, 2.0))
    r1 = draw(st.floats(min_ramp, 1.0) | (st.just(0.0) if min_ramp == 0 else st.nothing()))
    flat = draw(st.floats(0.0, 1.0))
    r2 = draw(st.floats(min_ramp, 1.0) | (st.just(0.0) if min_ramp == 0 else st.nothing()))
    return [t0, t0 + r1, t0 + r1 + flat, t0 + r1 + flat + r2]


@st.composite
def _goal(draw, frames=_frames, min_ramp: float = 0.0):
    kind = draw(st.sampled_from(["position", "offset"]))
    value = draw(st.lists(_coord, min_size=3, max_size=3))
    return _goal_doc(kind, value, draw(frames), draw(_timing(min_ramp)))


CLIP = _moving_clip(frames=40, frame_time=0.1)
ORIGINAL = forward_kinematics(SKEL, CLIP.channels)


@settings(max_examples=60, deadline=None)
@given(
    goals=st.lists(_goal(), min_size=0, max_size=4),
    hold=st.booleans(),
    effector=st.sampled_from(["Hips", "RHand", "RThigh", "RArm"]),
)
def test_weights_are_a_partition_of_unity(goals, hold, effector):
    c = _bind({"effector": effector, "hold_when_inactive": hold, "goals": goals}, CLIP)
    track = goal_track(c, CLIP.times, ORIGINAL)
    w = _weights(track)
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(axis=0)[track.constrained], 1.0, atol=1e-12)
    S = sum((activity(CLIP.times, g["timing"]) for g in goals), np.zeros(CLIP.n_frames))
    np.testing.assert_array_equal(track.goal_active, S > 0)
    np.testing.assert_array_equal(track.constrained, (S > 0) | hold | (not goals))
    assert all(np.isfinite(term.local_point).all() for term in track.terms)
    assert len({term.frame for term in track.terms}) == len(track.terms)
    assert np.isfinite(instantaneous_goal(track, ORIGINAL)).all()


@settings(max_examples=80, deadline=None)
@given(timing=_timing(), frame_time=st.sampled_from([0.1, 1 / 30, 1 / 120, 0.0083333]))
def test_a_goal_is_inactive_outside_its_span(timing, frame_time):
    times = np.arange(400) * frame_time
    span = activity_span(times, timing)
    outside = np.ones(times.size, dtype=bool)
    outside[span] = False
    assert (activity(times, timing)[outside] == 0.0).all()


@settings(max_examples=40, deadline=None)
@given(goals=st.lists(_goal(), min_size=1, max_size=4), hold=st.booleans())
def test_the_track_on_its_goals_spans_equals_the_track_on_every_frame(goals, hold):
    # Times in descending order have no spans: the track is then computed on every frame, and
    # reversed it equals the ascending track (computed on the goals' spans) bit for bit.
    c = _bind({"effector": "RHand", "hold_when_inactive": hold, "goals": goals}, CLIP)
    track = goal_track(c, CLIP.times, ORIGINAL)
    rev = goal_track(
        c, CLIP.times[::-1], Pose(ORIGINAL.R_world[::-1].copy(), ORIGINAL.p_world[::-1].copy())
    )
    np.testing.assert_array_equal(rev.constrained[::-1], track.constrained)
    assert [t.frame for t in rev.terms] == [t.frame for t in track.terms]
    for a, b in zip(rev.terms, track.terms, strict=True):
        np.testing.assert_array_equal(a.weight[::-1], b.weight)
        np.testing.assert_array_equal(a.local_point[::-1], b.local_point)


STILL = Clip(SKEL, np.tile(CLIP.channels[0], (2, 1)), 0.1)
STILL_POSE = forward_kinematics(SKEL, STILL.channels)


@settings(max_examples=40, deadline=None)
@given(goals=st.lists(_goal(frames=st.just("world"), min_ramp=0.05), min_size=1, max_size=4))
def test_world_goal_is_continuous_in_time(goals):
    dt = 1e-3
    times = np.arange(-0.6, 5.0, dt)
    pose = Pose(
        np.broadcast_to(STILL_POSE.R_world[0], (len(times), *STILL_POSE.R_world.shape[1:])),
        np.broadcast_to(STILL_POSE.p_world[0], (len(times), *STILL_POSE.p_world.shape[1:])),
    )
    c = _bind({"effector": "RHand", "goals": goals}, STILL)
    g = instantaneous_goal(goal_track(c, times, pose), pose)
    # |dg/dt| <= sum_i |G_i - p0| (|a_i'| + sum_j |a_j'|) with |a'| <= 1.5 / ramp length.
    p0 = STILL_POSE.p_world[0, J["RHand"]]
    reach = [
        np.linalg.norm(np.array(goal["target"]) - p0)
        if goal["kind"] == "position"
        else np.linalg.norm(goal["offset"])
        for goal in goals
    ]
    slope = 1.5 / min(min(t[1] - t[0], t[3] - t[2]) for t in (g_["timing"] for g_ in goals))
    bound = sum(reach) * (len(goals) + 1) * slope * dt
    jumps = np.linalg.norm(np.diff(g, axis=0), axis=1)
    assert jumps.max() <= bound * (1 + 1e-6) + 1e-12


def test_a_ramp_shorter_than_a_nanosecond_is_a_step_without_overflow():
    # t1 - t0 subnormal: dividing by it would overflow (and warnings are errors here).
    t = np.array([0.0, 1e-309, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(activity(t, [0.0, 2.2e-309, 1.0, 1.0]), [1, 1, 1, 1, 0])


def test_active_frames_on_times_in_any_order():
    # The goals' spans need ascending times; other times are judged on every frame.
    from solver.ik.problem import active_frames

    goals = [_goal_doc("offset", [1, 0, 0], "world", t) for t in ([0, 0, 0.3, 0.3], [1, 2, 2, 3])]
    c = {"name": "c", "effector": "RHand", "priority": 1, "goals": goals}
    doc = set_document(constraints=[c])
    bound = bind_constraint_set(constraint_set_from_dict(doc), CLIP)
    ascending = active_frames(bound, CLIP.times)
    assert 0 < ascending.sum() < CLIP.n_frames
    np.testing.assert_array_equal(active_frames(bound, CLIP.times[::-1]), ascending[::-1])
    order = np.random.default_rng(3).permutation(CLIP.n_frames)
    np.testing.assert_array_equal(active_frames(bound, CLIP.times[order]), ascending[order])


def test_the_clips_cached_pose_is_read_only_and_its_consecutive_frames_a_view():
    from solver.ik.problem import original_pose

    clip = _moving_clip(frames=30)
    pose = original_pose(clip)
    assert not pose.R_world.flags.writeable and not pose.p_world.flags.writeable
    part = original_pose(clip, np.arange(5, 12))
    assert np.shares_memory(part.R_world, pose.R_world) and not part.R_world.flags.writeable
    np.testing.assert_array_equal(part.p_world, pose.p_world[5:12])
    picked = original_pose(clip, np.array([-3, -2, -1]))  # negative indices: a copy, 3 frames
    np.testing.assert_array_equal(picked.p_world, pose.p_world[-3:])
