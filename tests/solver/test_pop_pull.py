"""The pull at the first pass's pops (`SolverSettings.pop_pull`, solver.ik.pops, docs/solver.md
"Pops of the first pass"): where the first pass's edit breaks the smoothness rule beyond the
original's own jerk, the final pass pulls the levels the first pass left unmet towards its
low-passed edit, so that a conflicting level's optimum jumping between branches does not jump
the motion; elsewhere, and for every level the first pass met, nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.units import skeleton_size
from solver.ik.edit import edit_clip
from solver.ik.pops import original_steps, pop_excess
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import edit_smoothness
from tests.conftest import SHARED_BVH
from tests.solver.reach_cases import edits_with_and_without, named_case, reach_case

NO_PULL = SolverSettings(pop_pull=0.0)


def test_the_compiled_excess_is_the_smoothness_metrics():
    # A real clip against a copy with a pop and a slow drift added to some joints: per frame,
    # the kernel's largest excess over joints is the metric's where the metric counts one, and
    # not positive where it does not.
    clip = read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")
    window = np.ascontiguousarray(clip.channels[200:320])
    edited = window.copy()
    rng = np.random.default_rng(5)
    rot = np.flatnonzero(clip.skeleton.channel_is_rotation)
    cols = rng.choice(rot, size=12, replace=False)
    edited[60:, cols[:4]] += 9.0  # a pop of 9° on four channels
    edited[:, cols[4:]] += np.linspace(0.0, 20.0, len(edited))[:, None]  # a drift: no jerk
    sk = clip.skeleton
    slot_cols, slot_axes = sk.rotation_slots
    J, m = sk.n_joints, len(window)
    wo, chain = np.zeros((J, m - 1, 3)), np.zeros((J, m - 2))
    everything = np.ones(J, dtype=bool)
    original_steps(window, slot_cols, slot_axes, sk.parents, everything, wo, chain)
    bound = np.radians(1.5)
    got = np.empty(m - 2)
    pop_excess(edited, wo, chain, slot_cols, slot_axes, everything, bound, got)

    s = edit_smoothness(Clip(sk, window, clip.frame_time), Clip(sk, edited, clip.frame_time))
    over = s.rotation_deg > s.rotation_bound_deg
    excess = np.where(over, s.rotation_deg - s.rotation_bound_deg - s.original_jerk_deg, -np.inf)
    want = np.radians(excess.max(axis=1))
    counted = want > 0
    assert counted.sum() >= 2  # the pop's two rows
    np.testing.assert_allclose(got[counted], want[counted], rtol=1e-9, atol=1e-12)
    assert np.all(got[~counted] <= 1e-12)


def test_where_the_first_pass_does_not_pop_the_pull_changes_nothing():
    clip, bound = named_case("demo elbow_first")
    pulled, plain = edit_clip(clip, bound), edit_clip(clip, bound, settings=NO_PULL)
    np.testing.assert_array_equal(pulled.clip.channels, plain.clip.channels)
    np.testing.assert_array_equal(pulled.errors, plain.errors)


@pytest.fixture(scope="module")
def fair1():
    return edits_with_and_without(*reach_case("fair1"), NO_PULL)


def test_the_fair1_reachs_branch_jumps_are_pulled_smooth(fair1):
    # Without the pull, the conflicting elbow level's optimum jumps where the arm nears full
    # extension (8.6° on LeftForeArm at frame 299, 56 joint-frames beyond the bound and the
    # original's jerk; 24.5° and 99 with the preservation hold unblended, hold_blend 1); with
    # it, 2 joint-frames of 1.64-1.66° are left (bound 1.5°).
    clip, _, pulled, plain = fair1
    without, with_ = edit_smoothness(clip, plain.clip), edit_smoothness(clip, pulled.clip)
    assert len(without.excess_jumps()) > 30 and without.worst_rotation().value > 5.0
    assert len(with_.excess_jumps()) <= 5 and with_.worst_rotation().value < 3.0


def test_the_pull_keeps_the_met_levels_met_and_costs_the_unmet_one_little(fair1):
    clip, bound, pulled, plain = fair1
    size = skeleton_size(clip.skeleton)
    met = [k for k, c in enumerate(bound.constraints) if c.priority < 3]  # feet, hand
    solved = pulled.solved
    assert np.all(pulled.errors[solved][:, met] <= 1e-6 * size)
    # The conflicting elbow level (P3) gives up a little of its optimum, near the pops only
    # (measured: its error 3.6 % larger on average).
    p3 = [k for k, c in enumerate(bound.constraints) if c.priority == 3]
    lost = pulled.errors[solved][:, p3] - plain.errors[solved][:, p3]
    assert lost.mean() < 0.05 * plain.errors[solved][:, p3].mean()
    assert (np.abs(lost) > 1e-6 * size).mean() < 0.5  # most frames keep their optimum


def test_with_the_pull_the_result_is_still_independent_of_chunks_and_threads(fair1):
    clip, bound, pulled, _ = fair1
    for chunk, threads in ((17, 1), (64, 2)):
        again = edit_clip(clip, bound, chunk=chunk, threads=threads)
        np.testing.assert_array_equal(again.clip.channels, pulled.clip.channels)
        np.testing.assert_array_equal(again.errors, pulled.errors)
