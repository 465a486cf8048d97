"""Where a constraint stops or starts acting within a run (`SolverSettings.switch_seconds`,
docs/solver.md): the final pass eases the pose the constraint held into its target after it
stops, and towards the pose it will hold before it starts, instead of changing it within a
frame. The foot plant's releases (a heel lifting off with no ramp while its toe stays planted:
foot-contacts.md's steps) popped the hips and the leg by 10-12° in one frame at 120 fps, and
its goals switching on (their targets blended from the effector's original position) by 4-8°.
On such a run the passes between the first and the final one (`SolverSettings.switch_passes`)
low-pass what is left: the correction the constraints make within a frame or two."""

from __future__ import annotations

import numpy as np
import pytest

from solver.contacts.detect import detect_contacts
from solver.contacts.plant import drift
from solver.files.units import skeleton_size
from solver.ik.edit import edit_clip, prepare_edit
from solver.ik.problem import SolverSettings, recruited_columns
from solver.ik.smoothness import edit_smoothness
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from tests.conftest import set_document
from tests.solver.reach_cases import edits_with_and_without, named_case

# Neither the easing nor the passes between: a switch as the solver first made it.
DROPPED = SolverSettings(switch_seconds=0.0, switch_passes=0)
ONE_SMOOTHING = SolverSettings(switch_passes=0)  # eased, the final pass alone


@pytest.fixture(scope="module")
def pymo_plant():
    return edits_with_and_without(*named_case("plant feet pymo_av_8walk_xyz.bvh"), DROPPED)


def test_the_releases_are_where_a_constraint_stops_acting(pymo_plant):
    clip, bound, _, _ = pymo_plant
    prepared = prepare_edit(clip, bound)
    releases, engages = prepared._switches
    pb = prepared.problem
    constrained = pb.task_args[12]
    assert releases and engages, "the plant set lets go and takes hold somewhere"
    for switches, stops in ((releases, True), (engages, False)):
        for t, mask in switches.items():
            before, at = constrained[pb.row(t - 1)], constrained[pb.row(t)]
            assert (before & ~at).any() if stops else (~before & at).any()
            assert mask.any() and mask.shape == (pb.n,)
    # The right heel's goal that ends at frame 228 with no ramp (t2 = t3): free from 229 on.
    assert 229 in releases
    # A plant recruits up to the root: its switches ease the root too (its rotation and
    # position unknowns), except an engage on the frame of a release (one heel landing as the
    # other lifts: the two offsets would add up on the hips).
    root = np.isin(clip.skeleton.channel_joint[pb.plan.columns], clip.skeleton.roots)
    assert root.any()
    assert all(mask[root].all() for mask in releases.values())
    both = set(releases) & set(engages)
    assert 229 in both and 815 in both
    for t, mask in engages.items():
        assert not mask[root].any() if t in both else mask[root].all()


def test_a_heel_letting_go_no_longer_pops_the_hips(pymo_plant):
    clip, _, eased, dropped = pymo_plant
    eased_s, dropped_s = edit_smoothness(clip, eased.clip), edit_smoothness(clip, dropped.clip)
    hips = clip.skeleton.names.index("Hips")
    near = slice(224, 234)  # the steps around the right heel's release at frame 229
    before = dropped_s.rotation_deg[near, hips].max()
    after = eased_s.rotation_deg[near, hips].max()
    assert before > 10.0  # 12.3° dropped within a frame
    assert after < 0.5 * before  # 4.8°
    assert len(eased_s.excess_jumps()) < 0.5 * len(dropped_s.excess_jumps())  # 73 vs 228


def test_a_goal_switching_on_no_longer_pulls_the_knee_within_a_frame():
    # CMU hop: the left heel's goal switches on at frame 836, its target the heel's original
    # position, where the other plants had moved it: 5.8° and 8.3° on the left knee in two steps
    # with the pose changed within a frame; eased, 0.8° and 3.7°.
    clip, bound = named_case("plant feet cmu_131_03_hop_meters.bvh")
    assert 836 in prepare_edit(clip, bound)._switches[1]
    knee = clip.skeleton.names.index("LeftKnee")
    near = slice(830, 840)
    dropped = edit_smoothness(clip, edit_clip(clip, bound, settings=DROPPED).clip)
    eased = edit_smoothness(clip, edit_clip(clip, bound).clip)
    assert dropped.rotation_deg[near, knee].max() > 7.0
    assert eased.rotation_deg[near, knee].max() < 0.6 * dropped.rotation_deg[near, knee].max()
    assert len(eased.excess_jumps()) < 0.5 * len(dropped.excess_jumps())  # 21 vs 101


def test_a_heel_landing_on_its_planted_toe_turns_the_ankle_with_it():
    # CMU hop: the left heel lets go at frame 606 and lands at 630 with no ramp while the left
    # toe stays planted (foot-contacts.md's steps). The heel is the ankle joint, so only the
    # toe recruits the ankle's rotation; the two points pin the foot together, so the ankle
    # turns at both switches. Eased on the heel's own unknowns it turned within a frame (4.9°
    # at the release, 5.2° at the landing); on the foot's, 1.1° and 1.5°.
    clip, bound = named_case("plant feet cmu_131_03_hop_meters.bvh")
    prepared = prepare_edit(clip, bound)
    releases, engages = prepared._switches
    sk, pb = clip.skeleton, prepared.problem
    joint = sk.names.index("LeftAnkle")
    ankle = sk.channel_joint[pb.plan.columns] == joint  # (n,) its unknowns
    heel = next(c for c in bound.constraints if c.name == "left heel")
    assert not np.isin(pb.plan.columns[ankle], recruited_columns(sk, heel)).any()
    assert (releases[606] & ankle).any() and (engages[630] & ankle).any()
    steps = edit_smoothness(clip, edit_clip(clip, bound).clip).rotation_deg[:, joint]
    assert steps[602:610].max() < 1.5 and steps[626:634].max() < 1.5


def test_a_switch_takes_in_the_unknowns_of_its_level_staying_on_only():
    # An elbow goal switching on at P3 under a P2 hand goal (on frames 100-399): the hand's own
    # unknowns (the forearm's and the wrist's rotations) stay out of the elbow's switch mask;
    # the hand goal at P3, on across the switch and sharing the arm's unknowns, brings them in;
    # a P3 hand goal that itself switches on 8 frames later does not (it pins nothing at 200:
    # with its unknowns in, the forearm turned by 5.0° in a frame, 1.9° without).
    clip, _ = named_case("demo elbow_first")
    ft = clip.frame_time

    def step(a, b):  # a goal on frames a .. b - 1
        t0, t1 = round((a - 0.5) * ft, 6), round((b - 0.5) * ft, 6)
        return [t0, t0, t1, t1]

    hand = {
        "name": "hand",
        "effector": "l_radiocarpal",
        "priority": 2,
        "goals": [
            {
                "kind": "offset",
                "offset": [10.0, 15.0, 5.0],
                "frame": "world",
                "timing": step(100, 400),
            }
        ],
    }
    elbow = {
        "name": "elbow",
        "effector": "l_elbow",
        "priority": 3,
        "hold_when_inactive": False,
        "goals": [
            {
                "kind": "offset",
                "offset": [0.0, -6.0, 3.0],
                "frame": "world",
                "timing": step(200, 300),
            }
        ],
    }

    def engage_at_200(*constraints):
        doc = set_document(constraints=[*constraints], units="clip")
        prepared = prepare_edit(clip, bind_constraint_set(constraint_set_from_dict(doc), clip))
        return prepared, prepared._switches[1][200]

    prepared, mask = engage_at_200(hand, elbow)
    sk, columns = clip.skeleton, prepared.problem.plan.columns
    forearm = sk.channel_joint[columns] == sk.names.index("lForeArm")
    assert forearm.any() and not (mask & forearm).any()
    _, mask = engage_at_200({**hand, "priority": 3}, elbow)
    assert mask[forearm].all()
    later = {**hand, "name": "hand later", "priority": 3, "hold_when_inactive": False}
    later["goals"] = [{**hand["goals"][0], "timing": step(208, 300)}]
    feet = [{"name": f, "effector": f, "priority": 1} for f in ("l_talocrural", "r_talocrural")]
    prepared, mask = engage_at_200(*feet, hand, elbow, later)
    forearm = sk.channel_joint[prepared.problem.plan.columns] == sk.names.index("lForeArm")
    assert not (mask & forearm).any() and prepared._switches[1][208][forearm].all()
    steps = edit_smoothness(clip, prepared.solve().clip).rotation_deg[185:230]
    assert steps[:, sk.names.index("lForeArm")].max() < 2.5  # 1.9°; 5.0° with the hand's in


def test_engages_closer_than_the_fade_ease_towards_their_offsets_mean():
    # Two constraints switching on 2 frames apart on the same unknowns (a heel and its toe
    # landing), the fade 12 frames: at the second both weights are near 1 (1 and 0.93).
    # Summed, the offsets made 0.029 there where the first pass's own is 0.02; their weighted
    # mean stays between the two.
    clip, bound = named_case("demo elbow_first")
    prepared = prepare_edit(clip, bound)
    s, e = max(prepared.runs, key=lambda r: r[1] - r[0])
    n = prepared.problem.n
    prepared._smoothed_target = lambda s, e, a, b, first, mode="constant": np.zeros((b - a, n))
    t1, t2 = s + 20, s + 22
    first = np.zeros((e - s, n))
    first[t1 - s], first[t2 - s] = 0.01, 0.02  # the first pass's offsets at the two engages
    mask = np.ones(n, dtype=bool)
    frames = np.arange(s, e)

    def eased(engages):
        return prepared._eased(s, e, np.zeros((e - s, n)), frames, first, [], engages, 12)

    lower, upper = prepared.problem.lower, prepared.problem.upper
    np.testing.assert_allclose(eased({t1: mask})[t1 - s], np.clip(0.01, lower, upper))
    both = eased({t1: mask, t2: mask})
    free = np.isinf(lower) & np.isinf(upper)
    assert free.any()
    assert (both[:, free] <= 0.02 + 1e-15).all() and (both[:, free] >= 0.0).all()
    at_second = both[t2 - s, free]
    assert (at_second > 0.01).all() and (at_second < 0.02).all()  # a mean, nearer the second


def test_the_planted_points_still_stand_still(pymo_plant):
    # The eased offset is preservation's target: every constraint still meets its goals.
    clip, bound, eased, _ = pymo_plant
    size = skeleton_size(clip.skeleton)
    solved = eased.solved
    assert np.all(eased.errors[solved] <= 1e-6 * size / bound.set_to_clip)
    d = detect_contacts(clip)
    for f in drift(d, clip, eased.clip):
        assert max(f.after, default=0.0) <= 6e-5 * d.size, f.point


def test_the_eased_solve_is_still_independent_of_chunks_and_threads():
    clip, bound = named_case("plant feet cmu_05_11_dance_pirouette.bvh")
    whole = edit_clip(clip, bound)
    for chunk, threads in ((17, 1), (64, 2)):
        again = edit_clip(clip, bound, chunk=chunk, threads=threads)
        np.testing.assert_array_equal(again.clip.channels, whole.clip.channels)
        np.testing.assert_array_equal(again.errors, whole.errors)


def test_an_edit_that_never_lets_go_is_unchanged_bit_for_bit():
    # The demo's goals are held when they end (hold_when_inactive) and its effectors before they
    # start: no constraint starts or stops within a run.
    clip, bound = named_case("demo elbow_first")
    assert prepare_edit(clip, bound)._switches == ({}, {})
    eased, dropped = edit_clip(clip, bound), edit_clip(clip, bound, settings=DROPPED)
    np.testing.assert_array_equal(eased.clip.channels, dropped.clip.channels)


def test_the_passes_between_low_pass_what_the_easing_leaves(pymo_plant):
    # PyMO walk's plants, eased: 49 joint-frames beyond the rule with the final pass alone, 18
    # with two passes between (each preserving the one before's low-passed edit); the worst, the
    # hips where one heel lands as the other lifts (5.7° at 814), 2.4°.
    clip, bound, eased, _ = pymo_plant
    one = edit_clip(clip, bound, settings=ONE_SMOOTHING)
    more, single = edit_smoothness(clip, eased.clip), edit_smoothness(clip, one.clip)
    hips = clip.skeleton.names.index("Hips")
    assert len(single.excess_jumps()) > 40
    assert len(more.excess_jumps()) < 0.5 * len(single.excess_jumps())
    near = slice(808, 820)  # the steps around frame 814
    assert single.rotation_deg[near, hips].max() > 5.0
    assert more.rotation_deg[near, hips].max() < 0.5 * single.rotation_deg[near, hips].max()
    size = skeleton_size(clip.skeleton)
    assert np.all(eased.errors[eased.solved] <= 1e-6 * size / bound.set_to_clip)


def two_runs_one_switching(clip):
    """A set on `clip` with two runs, frames 100-199 and 300-399 (a hand goal ramped in and
    out on each), an elbow goal stepping in at 140 and out at 160 in the first only."""
    ft = clip.frame_time

    def at(*frames):  # a timing from frame numbers, half a frame early (no rounding onto one)
        return [round((f - 0.5) * ft, 6) for f in frames]

    def goal(offset, timing):
        return {"kind": "offset", "offset": offset, "frame": "world", "timing": timing}

    hand = {
        "name": "hand",
        "effector": "l_radiocarpal",
        "priority": 2,
        "hold_when_inactive": False,
        "goals": [
            goal([10.0, 15.0, 5.0], at(100, 130, 170, 200)),
            goal([10.0, 15.0, 5.0], at(300, 330, 370, 400)),
        ],
    }
    elbow = {
        "name": "elbow",
        "effector": "l_elbow",
        "priority": 3,
        "hold_when_inactive": False,
        "goals": [goal([0.0, -6.0, 3.0], at(140, 140, 160, 160))],
    }
    doc = set_document(constraints=[hand, elbow], units="clip")
    return bind_constraint_set(constraint_set_from_dict(doc), clip)


def test_the_passes_between_are_only_where_a_constraint_switches():
    clip, _ = named_case("demo elbow_first")
    bound = two_runs_one_switching(clip)
    prepared = prepare_edit(clip, bound)
    (s1, e1), (s2, e2) = prepared.runs
    assert s1 < 140 < 160 < e1 <= s2 and set(prepared._switches[1]) == {140}
    assert prepared._switch_passes(s1, e1) == 2 and prepared._switch_passes(s2, e2) == 0
    between = prepared.solve().clip.channels
    final_only = edit_clip(clip, bound, settings=ONE_SMOOTHING).clip.channels
    np.testing.assert_array_equal(between[s2:e2], final_only[s2:e2])
    assert np.abs(between[s1:e1] - final_only[s1:e1]).max() > 1e-3


def _recorder(calls: list):
    return lambda done, total: calls.append((done, total))


def test_progress_counts_the_passes_between():
    # A run's final pass can start only once its passes between have begun (with two threads
    # and four passes, once its first pass has ended): progress tells their pieces too. In one
    # piece a pass (chunk above the frames), the passes go one after the other: the first run's
    # two passes between, its final pass, the second run's final pass; each pass after the
    # first starts a piece at the elbow's release (160).
    clip, _ = named_case("demo elbow_first")
    bound = two_runs_one_switching(clip)
    prepared = prepare_edit(clip, bound)
    (s1, e1), (s2, e2) = prepared.runs
    assert set(prepared._switches[0]) == {160}
    pieces = [160 - s1, e1 - 160]  # a pass of the first run
    total = (e1 - s1) + (e2 - s2)
    for settings, passes in ((SolverSettings(), 3), (ONE_SMOOTHING, 1)):
        work = np.cumsum(pieces * passes + [e2 - s2])  # the frames of every pass after the first
        calls: list = []
        edit_clip(clip, bound, settings=settings, chunk=10_000, progress=_recorder(calls))
        assert calls == [(total * int(w) // int(work[-1]), total) for w in work]
    calls = []
    edit_clip(clip, bound, chunk=16, threads=2, progress=_recorder(calls))
    done = [d for d, _ in calls]
    assert done == sorted(done) and calls[-1] == (total, total)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2", 2.0, 9])
def test_switch_passes_other_than_a_whole_number_from_0_to_8_is_refused(bad):
    with pytest.raises(ValueError, match="switch_passes"):
        SolverSettings(switch_passes=bad)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_switch_seconds_below_zero_or_not_finite_is_refused(bad):
    # Below 0 the easing would run over one frame, worse than none (the hop 101 -> 130).
    with pytest.raises(ValueError, match="switch_seconds"):
        SolverSettings(switch_seconds=bad)
