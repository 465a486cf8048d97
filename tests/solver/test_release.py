"""Where a constraint lets go within a run (`SolverSettings.release_seconds`, docs/solver.md):
the final pass eases the pose the constraint held into its target instead of dropping it within
a frame. The foot plant's releases (a heel lifting off with no ramp while its toe stays planted:
foot-contacts.md's steps) popped the hips and the leg by 10-12° in one frame at 120 fps."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.smoothness_cases import ALL_CASES
from solver.contacts.detect import detect_contacts
from solver.contacts.plant import drift
from solver.files.units import skeleton_size
from solver.ik.edit import edit_clip, prepare_edit
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import edit_smoothness

DROPPED = SolverSettings(release_seconds=0.0)


def _case(name: str):
    return next(c for c in ALL_CASES if c.name == name).load()


@pytest.fixture(scope="module")
def pymo_plant():
    clip, bound = _case("plant feet pymo_av_8walk_xyz.bvh")
    return clip, bound, edit_clip(clip, bound), edit_clip(clip, bound, settings=DROPPED)


def test_the_releases_are_where_a_constraint_stops_acting(pymo_plant):
    clip, bound, _, _ = pymo_plant
    releases = prepare_edit(clip, bound)._releases
    constrained = prepare_edit(clip, bound).problem.task_args[12]
    assert releases, "the plant set lets go somewhere"
    pb = prepare_edit(clip, bound).problem
    for t, mask in releases.items():
        before, at = constrained[pb.row(t - 1)], constrained[pb.row(t)]
        assert (before & ~at).any()  # some constraint acts on t - 1 and not on t
        assert mask.any() and mask.shape == (pb.n,)
    # The right heel's goal that ends at frame 228 with no ramp (t2 = t3): free from 229 on.
    assert 229 in releases


def test_a_heel_letting_go_no_longer_pops_the_hips(pymo_plant):
    clip, _, eased, dropped = pymo_plant
    names = list(edit_smoothness(clip, eased.clip).joint_names)
    hips = names.index("Hips")
    near = slice(224, 234)  # the steps around the right heel's release at frame 229
    before = edit_smoothness(clip, dropped.clip).rotation_deg[near, hips].max()
    after = edit_smoothness(clip, eased.clip).rotation_deg[near, hips].max()
    assert before > 10.0  # 12.3° dropped within a frame
    assert after < 0.5 * before  # 4.9°
    whole = len(edit_smoothness(clip, eased.clip).excess_jumps())
    assert whole < 0.6 * len(edit_smoothness(clip, dropped.clip).excess_jumps())  # 104 vs 228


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
    clip, bound = _case("plant feet cmu_05_11_dance_pirouette.bvh")
    whole = edit_clip(clip, bound)
    for chunk, threads in ((17, 1), (64, 2)):
        again = edit_clip(clip, bound, chunk=chunk, threads=threads)
        np.testing.assert_array_equal(again.clip.channels, whole.clip.channels)
        np.testing.assert_array_equal(again.errors, whole.errors)


def test_an_edit_that_never_lets_go_is_unchanged_bit_for_bit():
    # The demo's goals are held when they end (hold_when_inactive): nothing lets go.
    clip, bound = _case("demo elbow_first")
    assert not prepare_edit(clip, bound)._releases
    eased, dropped = edit_clip(clip, bound), edit_clip(clip, bound, settings=DROPPED)
    np.testing.assert_array_equal(eased.clip.channels, dropped.clip.channels)
