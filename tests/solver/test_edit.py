"""edit_clip: idle frames, frame ranges, base clips, progress/cancel, units, and the demo sets."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from defmove_resources import resource_path
from solver.errors import SolveCancelledError
from solver.files.bvh import read_bvh
from solver.ik.edit import edit_clip, prepare_edit, runs
from solver.kinematics import forward_kinematics, point_in_joint
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from solver.skeleton import Skeleton
from tests.conftest import SHARED_BVH


@pytest.fixture(scope="module")
def dance():
    clip = read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")
    return replace(clip, channels=clip.channels[::4], frame_time=clip.frame_time * 4)


def _set(clip, *, units="clip", hold=True, window=(1.0, 1.5, 2.5, 3.0)):
    f = 0.01 if units == "m" else 1.0  # the same offset in metres (the clip is in cm)
    doc = {
        "format": "defmove.constraints",
        "version": 1,
        "units": units,
        "constraints": [
            {"name": "feet", "effector": "lFoot", "priority": 1, "hold_when_inactive": True},
            {
                "name": "hand",
                "effector": "rHand",
                "priority": 2,
                "hold_when_inactive": hold,
                "goals": [
                    {"kind": "offset", "offset": [0.0, 20.0 * f, 10.0 * f], "timing": list(window)}
                ],
            },
        ],
    }
    return bind_constraint_set(constraint_set_from_dict(doc), clip, clip_units="cm")


def test_frames_without_an_active_goal_are_bit_identical_and_unsolved(dance):
    res = edit_clip(dance, _set(dance))
    t = dance.times
    active = (t > 1.0) & (t < 3.0)
    np.testing.assert_array_equal(res.solved, active)
    np.testing.assert_array_equal(res.clip.channels[~active], dance.channels[~active])
    assert np.all(res.iterations[~active] == 0) and np.median(res.iterations[active]) > 0
    assert np.all(res.errors[~active] == 0)
    assert np.abs(res.clip.channels[active] - dance.channels[active]).max() > 1.0
    assert res.clip.skeleton is dance.skeleton
    assert res.clip.frame_time_text == dance.frame_time_text
    assert res.solve_seconds > 0


def test_errors_are_in_set_units_and_zero_where_not_constrained(dance):
    in_m = edit_clip(dance, _set(dance, units="m", hold=False))
    in_clip = edit_clip(dance, _set(dance, hold=False))
    np.testing.assert_allclose(in_m.errors * 100.0, in_clip.errors, rtol=1e-6, atol=1e-9)
    # Measured independently: the hand's distance to its instantaneous goal (cm -> m).
    sk = dance.skeleton
    hand = sk.index("rHand")
    orig = forward_kinematics(sk, dance.channels)
    edited = forward_kinematics(sk, in_clip.clip.channels)
    t = dance.times
    plateau = (t >= 1.5) & (t <= 2.5)
    goal = orig.p_world[:, hand] + np.array([0.0, 20.0, 10.0])
    dist = np.linalg.norm(edited.p_world[:, hand] - goal, axis=1)
    np.testing.assert_allclose(in_clip.errors[plateau, 1], dist[plateau], atol=1e-9)
    # hold_when_inactive false: outside the goal's activity the hand is not constrained.
    assert np.all(in_clip.errors[~in_clip.solved, 1] == 0)


def test_range_resolve_equals_whole_solve_and_other_frames_come_from_base(dance):
    bound = _set(dance)
    whole = edit_clip(dance, bound)
    frames = np.arange(20, 45)
    base = dance.with_channels(dance.channels + 1.0)  # a previously edited clip, say
    part = edit_clip(dance, bound, frames=frames, base=base, chunk=7)
    np.testing.assert_allclose(part.clip.channels[frames], whole.clip.channels[frames], atol=1e-9)
    np.testing.assert_allclose(part.errors[frames], whole.errors[frames], atol=1e-9)
    others = np.setdiff1d(np.arange(dance.n_frames), frames)
    np.testing.assert_array_equal(part.clip.channels[others], base.channels[others])
    assert not part.solved[others].any()
    # Chunking does not change anything either.
    small = edit_clip(dance, bound, chunk=5)
    np.testing.assert_allclose(small.clip.channels, whole.clip.channels, atol=1e-9)
    # Selected frames with nothing active reproduce the input, not the base.
    idle = edit_clip(dance, bound, frames=range(0, 5), base=base)
    np.testing.assert_array_equal(idle.clip.channels[:5], dance.channels[:5])


def test_progress_is_reported_per_piece_and_cancel_stops_between_pieces(dance):
    bound = _set(dance)
    calls = []
    res = edit_clip(dance, bound, chunk=8, threads=2, progress=lambda d, t: calls.append((d, t)))
    total = int(res.solved.sum())
    assert calls[-1] == (total, total)
    sizes = np.diff([0] + [d for d, _ in calls])  # frames per piece
    # Each run is solved in pieces of at most 8 frames, progress reported after each piece (the
    # final pass takes what the first pass has made available: a piece may be shorter).
    lengths = [e - s for s, e in runs(res.solved)]
    assert sizes.min() >= 1 and sizes.max() <= 8
    assert len(calls) >= sum(-(-n // 8) for n in lengths)

    seen = []

    def cancel():
        return len(seen) >= 2

    with pytest.raises(SolveCancelledError):
        edit_clip(
            dance, bound, chunk=8, threads=2, progress=lambda d, t: seen.append(d), cancel=cancel
        )
    assert len(seen) == 2
    with pytest.raises(SolveCancelledError):
        edit_clip(dance, bound, cancel=lambda: True)


def test_bad_arguments_are_refused(dance):
    bound = _set(dance)
    with pytest.raises(IndexError):
        edit_clip(dance, bound, frames=[dance.n_frames])
    with pytest.raises(ValueError):
        edit_clip(dance, bound, base=dance.with_channels(dance.channels[:3]))
    with pytest.raises(ValueError):
        edit_clip(dance, bound, chunk=0)


# ------------------------------------------------------------------------- the demo sets
DEMO_WINDOW = (2.0, 2.5)  # the plateau of every demo goal


@pytest.fixture(scope="module")
def demo_clip():
    return read_bvh(resource_path("demo_dance.bvh"))


def _demo(clip, key):
    cset = load_constraint_set(resource_path(f"demo_arm_{key}.json"))
    frames = np.flatnonzero((clip.times >= 1.4) & (clip.times <= 3.1))[::6]
    return edit_clip(clip, bind_constraint_set(cset, clip), frames=frames), frames


def test_default_demo_set_is_the_elbow_first_one():
    a = resource_path("demo_constraints.json").read_text()
    assert a == resource_path("demo_arm_elbow_first.json").read_text()


@pytest.mark.parametrize("key", ["elbow_first", "wrist_first", "same_level"])
def test_demo_sets_edit_the_arm_with_the_priority_set_three_ways(demo_clip, key):
    res, frames = _demo(demo_clip, key)
    t = demo_clip.times[frames]
    plateau = (t >= DEMO_WINDOW[0]) & (t <= DEMO_WINDOW[1])
    err = res.errors[frames]
    tol = 6e-5 * 170.0
    assert err[:, :2].max() < tol  # feet hold their trajectories (level 1)
    elbow, wrist = err[plateau, 2], err[plateau, 3]
    # Elbow and wrist targets are farther apart than the forearm is long: a real conflict.
    if key == "elbow_first":
        assert elbow.max() < tol and wrist.min() > 1.0
    elif key == "wrist_first":
        assert wrist.max() < tol and elbow.min() > 1.0
    else:
        assert elbow.min() > 0.5 and wrist.min() > 0.5
        np.testing.assert_allclose(elbow, wrist, rtol=0.2)
    # The arm visibly moved. (That the edit adds no jump is the smoothness rule, checked on
    # the rotations by tests/solver/test_smoothness.py: near the hip's gimbal lock its Euler
    # channels swing whatever the rotation does, so channel jumps prove nothing.)
    sk = demo_clip.skeleton
    hand = sk.index("lHand")
    before = point_in_joint(forward_kinematics(sk, demo_clip.channels[frames]), hand, np.zeros(3))
    after = point_in_joint(forward_kinematics(sk, res.clip.channels[frames]), hand, np.zeros(3))
    assert np.linalg.norm(after - before, axis=1)[plateau].min() > 10.0


# ------------------------------------------------------------ determinism and length units
def _two_runs(clip):
    """The hand goal twice, in two separate windows: two runs of active frames."""
    first = _set(clip, hold=False, window=(0.5, 0.7, 0.9, 1.1))
    second = _set(clip, hold=False, window=(2.0, 2.2, 2.4, 2.6))
    hand = first.constraints[1]
    both = replace(hand, goals=hand.goals + second.constraints[1].goals)
    return replace(first, constraints=(first.constraints[0], both))


@pytest.mark.parametrize("make", [_set, _two_runs], ids=["one run", "two runs"])
def test_results_do_not_depend_on_thread_count_or_chunk_size(dance, make):
    bound = make(dance)
    serial = edit_clip(dance, bound, threads=1)  # one piece per pass: in the calling thread
    if make is _two_runs:
        assert len(runs(serial.solved)) == 2
    for kwargs in ({"threads": 2}, {"threads": 2, "chunk": 7}, {"threads": 1, "chunk": 5}):
        other = edit_clip(dance, bound, **kwargs)
        np.testing.assert_array_equal(other.clip.channels, serial.clip.channels, str(kwargs))
        np.testing.assert_array_equal(other.errors, serial.errors, str(kwargs))
        np.testing.assert_array_equal(other.iterations, serial.iterations, str(kwargs))
    with pytest.raises(ValueError):
        edit_clip(dance, bound, threads=0)


def _scaled(clip, factor):
    """The same motion with every length (offsets, End Sites, position channels) scaled."""
    sk = clip.skeleton
    joints = [
        replace(
            j,
            offset=tuple(float(v) * factor for v in j.offset),
            end_sites=tuple(tuple(float(v) * factor for v in e) for e in j.end_sites),
        )
        for j in sk.joints
    ]
    channels = np.array(clip.channels, copy=True)
    positions = ~sk.channel_is_rotation
    channels[:, positions] *= factor
    return replace(clip, skeleton=Skeleton(joints), channels=channels)


def test_the_solve_does_not_depend_on_the_clips_length_unit(dance):
    """The same clip in centimetres and in metres, the same set in metres: the same edit (the
    joint-space metric, tolerances, clamps and damping all scale with the figure)."""
    in_m = _scaled(dance, 0.01)
    set_cm = _set(dance, units="m")  # offsets in metres, bound to the clip in cm
    set_m = bind_constraint_set(constraint_set_from_dict(_doc_m()), in_m, clip_units="m")
    cm = edit_clip(dance, set_cm)
    m = edit_clip(in_m, set_m)
    rot = dance.skeleton.channel_is_rotation
    np.testing.assert_allclose(m.clip.channels[:, rot], cm.clip.channels[:, rot], atol=1e-6)
    np.testing.assert_allclose(
        m.clip.channels[:, ~rot] * 100.0, cm.clip.channels[:, ~rot], atol=1e-6
    )
    np.testing.assert_allclose(m.errors, cm.errors, atol=1e-9)
    np.testing.assert_array_equal(m.iterations, cm.iterations)
    assert np.abs(cm.clip.channels - dance.channels).max() > 1.0  # it did edit


def _doc_m():
    return {
        "format": "defmove.constraints",
        "version": 1,
        "units": "m",
        "constraints": [
            {"name": "feet", "effector": "lFoot", "priority": 1, "hold_when_inactive": True},
            {
                "name": "hand",
                "effector": "rHand",
                "priority": 2,
                "hold_when_inactive": True,
                "goals": [
                    {"kind": "offset", "offset": [0.0, 0.2, 0.1], "timing": [1.0, 1.5, 2.5, 3.0]}
                ],
            },
        ],
    }


@pytest.mark.parametrize("recruit", [[], 0])
def test_a_set_that_recruits_nothing_moves_nothing_and_reports_its_errors(recruit):
    clip = read_bvh(resource_path("demo_dance.bvh"))
    doc = json.loads(resource_path("demo_constraints.json").read_text())
    for c in doc["constraints"]:
        c["recruit"] = recruit
    bound = bind_constraint_set(constraint_set_from_dict(doc), clip)
    result = edit_clip(clip, bound)
    assert np.array_equal(result.clip.channels, clip.channels)
    assert result.solved.any()
    assert (result.errors[result.solved, 2:] > 0).any()  # the arm goals are simply not met


def test_a_preview_started_from_the_runs_solution_stays_on_it(demo_clip):
    """`solve_frame` from a frame's own solved pose (what the editor shows when a drag starts)
    returns that pose to a hundredth of a degree: the start's edit is read back, rotation
    increments included (they were once taken as channel differences), and the iteration only
    settles within the halting tolerance."""
    cset = load_constraint_set(resource_path("demo_constraints.json"))
    bound = bind_constraint_set(cset, demo_clip)
    prepared = prepare_edit(demo_clip, bound)
    solved = prepared.solve()
    assert prepared.problem.plan.free_rot.any()
    for f in (200, 250, 300):
        channels, errors = prepared.solve_frame(f, start=solved.clip.channels[f])
        assert np.abs(channels - solved.clip.channels[f]).max() < 0.01  # degrees / cm
        np.testing.assert_allclose(errors, solved.errors[f], atol=1e-3)
    # From the original pose instead, the preview still meets the goals.
    channels, errors = prepared.solve_frame(250)
    assert errors[:3].max() < 1e-3


def _hand_only(clip, first: int, last: int):
    """The hand's offset goal active on frames first..last only (a run of just those)."""
    t0, t1 = float(clip.times[first]), float(clip.times[last])
    doc = {
        "format": "defmove.constraints",
        "version": 1,
        "constraints": [
            {
                "name": "hand",
                "effector": "rHand",
                "priority": 1,
                "goals": [
                    {"kind": "offset", "offset": [0.0, 20.0, 10.0], "timing": [t0, t0, t1, t1]}
                ],
            }
        ],
    }
    return bind_constraint_set(constraint_set_from_dict(doc), clip, clip_units="cm")


def test_a_run_of_one_frame_is_solved_in_one_pass(dance):
    # Nothing to low-pass along a single frame: its one pass preserves the original pose, as
    # with smoothing off, bit for bit; a run of two frames takes the two passes.
    from solver.ik.problem import SolverSettings

    one_pass = SolverSettings(smoothing_seconds=0.0)
    single = _hand_only(dance, 20, 20)
    assert [e - s for s, e in prepare_edit(dance, single).runs] == [1]
    a, b = edit_clip(dance, single), edit_clip(dance, single, settings=one_pass)
    np.testing.assert_array_equal(a.clip.channels, b.clip.channels)
    np.testing.assert_array_equal(a.errors, b.errors)
    pair = _hand_only(dance, 20, 21)
    assert [e - s for s, e in prepare_edit(dance, pair).runs] == [2]
    a, b = edit_clip(dance, pair), edit_clip(dance, pair, settings=one_pass)
    assert not np.array_equal(a.clip.channels, b.clip.channels)
