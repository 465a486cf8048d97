"""The smoothness metric (solver.ik.smoothness) and issue 7's rule on real clips.

Part 1 checks the metric on synthetic clips whose answer is known. Part 2,
`TestSmoothnessRuleOnRealClips`, applies the rule to the edits of benchmarks/smoothness_cases.py
through `edit_clip`; run it alone with
`pytest tests/solver/test_smoothness.py::TestSmoothnessRuleOnRealClips`.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from benchmarks.smoothness_cases import ALL_CASES, SmoothnessCase
from solver.cli.report import dump_report, edit_report
from solver.clip import Clip
from solver.files.units import skeleton_size
from solver.ik.edit import edit_clip
from solver.ik.smoothness import Smoothness, edit_smoothness, log_map, rate_scale
from solver.kinematics import local_rotations
from solver.rotations import euler_to_matrix, matrix_to_euler
from solver.sets.model import BoundSet
from tests.solver.skeletons import right_arm_skeleton

# Hips (pos + ZXY) -> Spine (ZXY) -> RArm (XYZ) -> RForeArm (ZXY) -> RHand (ZXY); Hips -> RThigh.
SKELETON = right_arm_skeleton()
ROTATION_COLUMNS = np.flatnonzero(SKELETON.channel_is_rotation)
FPS = 120.0


def original_channels(frames: int = 120) -> np.ndarray:
    """(F, C) a smooth motion: every rotation channel a 1 Hz sine of 30°, the root drifting."""
    t = np.arange(frames) / FPS
    ch = np.zeros((frames, SKELETON.n_channels))
    for n, c in enumerate(ROTATION_COLUMNS):
        ch[:, c] = 30.0 * np.sin(2 * np.pi * t + 0.7 * n)
    ch[:, :3] = np.stack([10 * t, 90 + np.sin(3 * t), 5 * t**2], axis=1)
    return ch


def clip_of(channels: np.ndarray, fps: float = FPS) -> Clip:
    return Clip(SKELETON, channels, 1.0 / fps)


def rotate_in_parent(channels: np.ndarray, joint: str, turns: np.ndarray) -> np.ndarray:
    """Channels with `joint`'s local rotation premultiplied by `turns` (F, 3, 3) (a rotation in
    its parent's frame), written back as the joint's own Euler angles."""
    j = SKELETON.index(joint)
    cols = list(SKELETON.rotation_columns[j])
    R = turns @ local_rotations(SKELETON, channels)[:, j]
    out = channels.copy()
    ref = np.radians(channels[:, cols])
    out[:, cols] = np.degrees(matrix_to_euler(R, SKELETON.rotation_order[j], reference=ref))
    return out


def turn(axis: np.ndarray, angles_deg: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by `angles_deg` (F,) about the unit `axis` (3,) (Rodrigues)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    th = np.radians(np.asarray(angles_deg, float))[:, None, None]
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


AXIS = np.array([1.0, 2.0, -0.5])


# --------------------------------------------------------------------------- the metric
def test_a_clip_against_itself_measures_zero():
    clip = clip_of(original_channels())
    s = edit_smoothness(clip, clip)
    assert s.rotation_deg.shape == (clip.n_frames - 2, SKELETON.n_joints)
    assert not s.rotation_deg.any() and not s.translation.any()
    assert s.holds and s.rotation_jumps() == [] and s.translation_jumps() == []


@pytest.mark.parametrize("joint", ["Hips", "RArm", "RForeArm"])
def test_a_constant_rotation_in_the_parent_frame_adds_nothing(joint: str):
    ch = original_channels()
    edited = rotate_in_parent(ch, joint, turn(AXIS, np.full(len(ch), 40.0)))
    assert np.abs(edited - ch).max() > 10  # the channels do change, a lot
    s = edit_smoothness(clip_of(ch), clip_of(edited))
    assert s.rotation_deg.max() < 1e-9


def test_a_smoothstep_ramp_adds_its_second_difference():
    # The example: 90° over 0.5 s at 120 fps changes u by about 0.15° per frame.
    ch = original_channels()
    spine = SKELETON.index("Spine")
    ch[:, list(SKELETON.rotation_columns[spine])] = [10.0, -20.0, 5.0]  # the spine holds still
    s_ramp = np.clip((np.arange(len(ch)) - 20) / 60.0, 0.0, 1.0)
    theta = 90.0 * s_ramp * s_ramp * (3 - 2 * s_ramp)  # (F,) degrees
    edited = rotate_in_parent(ch, "Spine", turn(AXIS, theta))
    s = edit_smoothness(clip_of(ch), clip_of(edited))
    expected = np.abs(theta[2:] - 2 * theta[1:-1] + theta[:-2])
    np.testing.assert_allclose(s.rotation_deg[:, spine], expected, atol=1e-9)
    assert s.joint_max_deg()["Spine"] == pytest.approx(0.15, rel=0.05)
    assert s.holds


def test_a_step_pop_measures_its_size_on_its_joint_at_its_frame():
    ch = original_channels()
    k = 50  # from frame 50 on the forearm is turned 5° more
    angles = np.where(np.arange(len(ch)) >= k, 5.0, 0.0)
    edited = rotate_in_parent(ch, "RForeArm", turn(AXIS, angles))
    s = edit_smoothness(clip_of(ch), clip_of(edited))
    peaks = s.joint_max_deg()
    # Exact for a still joint; the forearm moves 1.5° a frame, which bends the log a little.
    assert peaks["RForeArm"] == pytest.approx(5.0, rel=0.03)
    assert all(v == 0 for name, v in peaks.items() if name != "RForeArm")
    worst = s.worst_rotation()
    assert worst.joint == "RForeArm" and worst.frame in (k - 1, k)
    jumps = s.rotation_jumps()
    assert [(j.frame, j.joint) for j in jumps] == [(k - 1, "RForeArm"), (k, "RForeArm")]
    assert not s.holds


def test_compensating_the_originals_own_glitch_is_allowed_but_a_new_pop_is_not():
    # The original's spine glitches for one frame (6°); an edit that holds the arm still in
    # the world adds the opposite turn to the arm (a jerk the goal demands): over the bound as
    # stated, within it beyond the original's own jerk. The same pop where the original is
    # smooth is not excused.
    ch = original_channels()
    k = 60
    glitch = np.where(np.arange(len(ch)) == k, 6.0, 0.0)
    glitched = rotate_in_parent(ch, "Spine", turn(AXIS, glitch))
    compensated = rotate_in_parent(glitched, "RArm", turn(AXIS, -glitch))
    s = edit_smoothness(clip_of(glitched), clip_of(compensated))
    arm = SKELETON.index("RArm")
    assert s.rotation_deg[:, arm].max() > 2 * s.rotation_bound_deg  # the raw rule fails
    assert not s.holds
    assert s.original_jerk_deg[k - 1, arm] == pytest.approx(12.0, rel=0.05)  # Spine's 2 x 6°
    assert s.excess_jumps() == [] and s.holds_beyond_original
    k2 = 100  # a pop of the same size where the original is smooth
    popped = rotate_in_parent(
        glitched, "RArm", turn(AXIS, np.where(np.arange(len(ch)) == k2, 6.0, 0.0))
    )
    s2 = edit_smoothness(clip_of(glitched), clip_of(popped))
    assert {j.frame for j in s2.excess_jumps()} >= {k2} and not s2.holds_beyond_original


def test_the_originals_own_root_translation_jerk_is_allowed():
    ch = original_channels()
    glitched = ch.copy()
    glitched[60, 1] += 5.0  # the original's root jumps 5 units up for one frame
    edited = ch.copy()  # an edit that removes it adds the opposite second difference
    s = edit_smoothness(clip_of(glitched), clip_of(edited))
    assert not s.holds and s.holds_beyond_original
    edited[100, 1] += 5.0  # the same jump where the original is smooth
    assert not edit_smoothness(clip_of(glitched), clip_of(edited)).holds_beyond_original


def test_a_one_frame_spike_measures_twice_its_size_at_its_frame():
    ch = original_channels()
    k = 70
    angles = np.where(np.arange(len(ch)) == k, 4.0, 0.0)
    edited = rotate_in_parent(ch, "RArm", turn(AXIS, angles))
    s = edit_smoothness(clip_of(ch), clip_of(edited))
    arm = s.rotation_deg[:, SKELETON.index("RArm")]
    assert s.worst_rotation().frame == k and s.worst_rotation().joint == "RArm"
    assert arm[k - 1] == pytest.approx(8.0, rel=0.03)  # row t is centred on frame t + 1
    assert arm[k - 2] == pytest.approx(4.0, rel=0.03) and arm[k] == pytest.approx(4.0, rel=0.03)


def test_an_euler_angle_crossing_180_degrees_is_no_jump():
    ch = original_channels()
    z, x, y = SKELETON.rotation_columns[SKELETON.index("Spine")]  # ZXY: Z is in the parent frame
    ch[:, [x, y]] = [15.0, -25.0]  # only Z moves: turns about one axis add up
    ch[:, z] = np.linspace(170.0, 190.0, len(ch))  # the original crosses 180° unwrapped
    wrapped = ch.copy()
    wrapped[:, z] = (ch[:, z] + 180.0) % 360.0 - 180.0  # the same rotations, -180..180
    assert np.abs(np.diff(wrapped[:, z])).max() > 350  # a 360° jump in the channel
    s = edit_smoothness(clip_of(ch), clip_of(wrapped))
    assert s.rotation_deg.max() < 1e-9
    # An added smoothstep turn about that axis, written wrapped, measures only the ramp.
    s_ramp = np.clip((np.arange(len(ch)) - 30) / 50.0, 0.0, 1.0)
    theta = 12.0 * s_ramp * s_ramp * (3 - 2 * s_ramp)
    ramped = wrapped.copy()
    ramped[:, z] = (ch[:, z] + theta + 180.0) % 360.0 - 180.0
    s = edit_smoothness(clip_of(ch), clip_of(ramped))
    expected = np.abs(theta[2:] - 2 * theta[1:-1] + theta[:-2])
    np.testing.assert_allclose(s.rotation_deg[:, SKELETON.index("Spine")], expected, atol=1e-9)


def test_the_root_translation_measures_its_added_second_difference():
    ch = original_channels()
    size = skeleton_size(SKELETON)
    k, c = 40, 4e-4 * size  # from frame 40 on, x gains c (t - 40)²: 2c per frame² after 40
    edited = ch.copy()
    edited[:, 0] += c * np.maximum(np.arange(len(ch)) - k, 0) ** 2
    s = edit_smoothness(clip_of(ch), clip_of(edited))
    assert s.size == size
    assert s.translation_joints == (SKELETON.index("Hips"),)
    assert s.worst_translation().value == pytest.approx(8e-4)
    assert s.translation[k - 1, 0] == pytest.approx(4e-4)  # frames k-1, k, k+1: 0, 0, c
    jumps = s.translation_jumps()
    assert jumps[0].frame == k + 1 and jumps[0].joint == "Hips" and len(jumps) == len(ch) - k - 2
    assert not s.rotation_deg.any() and not s.holds


def test_the_bounds_grow_with_the_square_of_the_frame_time_below_100_fps():
    ch = original_channels(40)
    for fps, scale in [(240.0, 1.0), (120.0, 1.0), (100.0, 1.0), (50.0, 4.0), (30.0, 100 / 9)]:
        s = edit_smoothness(clip_of(ch, fps), clip_of(ch, fps))
        assert rate_scale(fps) == pytest.approx(scale)
        assert s.rotation_bound_deg == pytest.approx(1.5 * scale)
        assert s.translation_bound == pytest.approx(5e-4 * scale)
    # So a 5° step is a pop at 120 fps but within the rule at 30 fps (bound 16.7°).
    angles = np.where(np.arange(len(ch)) >= 20, 5.0, 0.0)
    edited = rotate_in_parent(ch, "Spine", turn(AXIS, angles))
    assert not edit_smoothness(clip_of(ch, 120.0), clip_of(edited, 120.0)).holds
    assert edit_smoothness(clip_of(ch, 30.0), clip_of(edited, 30.0)).holds


def test_clips_of_another_skeleton_or_length_are_refused():
    ch = original_channels(10)
    with pytest.raises(ValueError, match="frames"):
        edit_smoothness(clip_of(ch), clip_of(ch[:9]))
    other = right_arm_skeleton(shin=True)
    with pytest.raises(ValueError, match="skeleton"):
        edit_smoothness(clip_of(ch), Clip(other, np.zeros((10, other.n_channels)), 1 / FPS))


def test_a_clip_of_two_frames_has_nothing_to_measure():
    ch = original_channels(2)
    s = edit_smoothness(clip_of(ch), clip_of(ch + 1.0))
    assert s.rotation_deg.shape == (0, SKELETON.n_joints)
    assert set(s.joint_max_deg().values()) == {0.0}
    assert s.worst_rotation().frame == -1 and s.worst_translation().frame == -1 and s.holds


def test_the_report_carries_the_metric():
    ch = original_channels()
    angles = np.where(np.arange(len(ch)) >= 50, 5.0, 0.0)
    original, edited = clip_of(ch), clip_of(rotate_in_parent(ch, "RForeArm", turn(AXIS, angles)))
    no_set = BoundSet(constraints=(), preserve_joint_angles=True, limits={}, set_to_clip=1.0)
    doc = json.loads(dump_report(edit_report(original, edited, no_set, np.zeros((120, 0)), 0.5)))
    s = edit_smoothness(original, edited)
    assert doc["smoothness"] == pytest.approx(s.joint_max_deg())
    assert list(doc["smoothness"]) == list(SKELETON.names)
    assert doc["smoothness"]["RForeArm"] == pytest.approx(5.0, rel=0.03)
    summary = doc["smoothness_summary"]
    assert summary["rotation_max_joint"] == "RForeArm" and summary["rotation_max_frame"] in (49, 50)
    assert summary["rotation_bound_deg"] == 1.5 and summary["rotation_values_over_bound"] == 2
    assert summary["translation_bound"] == 5e-4 and summary["translation_max"] == 0.0
    assert summary["figure_size"] == pytest.approx(skeleton_size(SKELETON))


@pytest.mark.parametrize("angle_deg", [1e-7, 0.3, 45.0, 149.0, 151.0, 179.9999, 180.0])
def test_the_log_map_recovers_angle_and_axis_from_zero_to_180_degrees(angle_deg: float):
    axes = np.array([[1.0, 0, 0], [0, 0, 1], AXIS / np.linalg.norm(AXIS)])
    R = np.concatenate([turn(a, [angle_deg]) for a in axes])
    expected = np.radians(angle_deg) * axes
    got = log_map(R)
    got *= np.sign((got * expected).sum(axis=1))[:, None]  # at 180° either sign is right
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(3, 30).flatmap(
        lambda f: st.tuples(
            hnp.arrays(float, (f, ROTATION_COLUMNS.size), elements=st.floats(-10, 10)),
            hnp.arrays(np.int64, (f, ROTATION_COLUMNS.size), elements=st.integers(-2, 2)),
        )
    )
)
def test_whole_turns_and_the_other_euler_triple_change_nothing(drawn):
    steps, turns = drawn  # per-frame angle steps (≤ 10° each), whole turns to add
    ch = np.zeros((len(steps), SKELETON.n_channels))
    ch[:, ROTATION_COLUMNS] = 40.0 * np.sin(np.arange(ROTATION_COLUMNS.size)) + steps.cumsum(0)
    same = ch.copy()
    same[:, ROTATION_COLUMNS] += 360.0 * turns
    # The other triple of a Tait-Bryan decomposition on the forearm: (a + 180, 180 - b, c + 180).
    a, b, c = SKELETON.rotation_columns[SKELETON.index("RForeArm")]
    same[:, [a, b, c]] = np.stack([ch[:, a] + 180, 180 - ch[:, b], ch[:, c] + 180], axis=1)
    assert np.allclose(
        euler_to_matrix(np.radians(same[:, [a, b, c]]), "ZXY"),
        euler_to_matrix(np.radians(ch[:, [a, b, c]]), "ZXY"),
    )
    assert edit_smoothness(clip_of(ch), clip_of(ch)).rotation_deg.max(initial=0) == 0
    assert edit_smoothness(clip_of(ch), clip_of(same)).rotation_deg.max(initial=0) < 1e-8


# --------------------------------------------------------------------------- the rule
def describe(s: Smoothness) -> str:
    """What a failing rule test prints: the worst values and how many exceed the bounds."""
    w, t = s.worst_rotation(), s.worst_translation()
    jumps = s.rotation_jumps()
    return (
        f"largest |u_t+1 - u_t| {w.value:.2f}° on {w.joint} at frame {w.frame}; "
        f"{len(jumps)} joint-frames on {len({j.frame for j in jumps})} frames over "
        f"{s.rotation_bound_deg:.2f}°; root translation {t.value:.2e} of the size per frame² "
        f"(bound {s.translation_bound:.2e}, {len(s.translation_jumps())} over)"
    )


# Cases the rule does not hold on yet, with what was measured (the default settings).
KNOWN_FAILURES = {
    "reach fair1_jumping_zup.bvh": "1.66° on LeftShoulder at frame 472, 2 joint-frames beyond "
    "(1.64-1.66° at 472-473, bound 1.5°; 3 at pop_pull 30). Without the pull at the first "
    "pass's pops (SolverSettings.pop_pull, test_pop_pull.py) 8.6° on LeftForeArm at frame 299 "
    "and 56 joint-frames (24.5° and 99 with the preservation hold unblended): there the first pass "
    "switches branch (the forearm's edit turns by about 40° over frames 292-295, LeftArm's by "
    "about 30° over 468-470) and the conflicting elbow level (P3) followed its optimum across; "
    "pulled towards the low-passed edit, what is left is the clavicle taking up the second "
    "switch a little faster than the rule allows",
    # Foot contacts (issue 11, docs/contacts.md): at 120 fps what is left is where one heel
    # lands as the other lifts, and where a goal switches on while the other plants move the
    # hips (its target blends from the effector's original position, constraint-set-v1.md).
    # The final pass eases the pose where a constraint stops or starts acting, on the whole
    # foot's unknowns (SolverSettings.switch_seconds; 228 / 28 / 101 joint-frames before), and
    # starts a run from the original pose (the low-pass's odd extension: 73 / 8 / 21 before);
    # an engage eases the root too (60 / 4 / 4 before; the pirouette holds since); and such a
    # run gets two passes between the first and the final (switch_passes; 49 / 0 / 3 before).
    "plant feet pymo_av_8walk_xyz.bvh": "18 joint-frames beyond the bound and the original's "
    "jerk, 1.6-2.4° on Hips and an upper leg at releases and engages (bound 1.5° at 120 fps), "
    "the worst at frame 814, where the right heel lifts off as the left one lands",
    "plant feet cmu_131_03_hop_meters.bvh": "3 joint-frames, worst 3.0° on RightKnee at frame 792 "
    "(2.4-3.0° on the knees where a heel's goal switches on)",
}


class TestSmoothnessRuleOnRealClips:
    """Issue 7: the edit adds no pop and no jitter on the demo edits, the benchmark's reference
    set on both reference clips and conflicting reach edits on other families' clips (whole
    clips; the cases are benchmarks/smoothness_cases.py, also run by
    benchmarks/smoothness_report.py).

    The per-frame solver of commit ef1f1ed failed every one but the 30 fps Biovision reach, as
    the issue measured: 16.5-17.5° at frame 243 on the demo edits, a 128° branch flip on the
    jump clip (LeftArm, frame 1579), 8.3° on the hop clip, 85-326° on six of the seven reach
    edits. The rule is checked beyond the original's own jerk (solver.ik.smoothness): the demo
    dance's hips and CMU jump's left arm glitch in the original, and holding a goal there
    demands the opposite jerk. The cases in KNOWN_FAILURES do not hold yet (issue 7 stays open
    for them); strict xfails, so that one starting to pass is noticed.
    """

    @pytest.mark.parametrize(
        "case",
        [
            pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[c.name]))
            if c.name in KNOWN_FAILURES
            else c
            for c in ALL_CASES
        ],
        ids=lambda c: c.name.replace(" ", "-"),
    )
    def test_the_edit_adds_no_pop_and_no_jitter(self, case: SmoothnessCase):
        clip, bound = case.load()
        result = edit_clip(clip, bound)
        assert result.solved.sum() >= 20  # the rule is not met by solving nothing
        assert np.abs(result.clip.channels - clip.channels).max() > 1.0  # nor by editing nothing
        s = edit_smoothness(clip, result.clip)
        assert s.holds_beyond_original, describe(s)
