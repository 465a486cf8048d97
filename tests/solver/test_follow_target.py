"""The final pass's continuation follows the smoothed target (`SolverSettings.follow_target`,
kernels.solve_span's `follow`, docs/solver.md "Runs, continuation and the two passes").

A frame of the final pass starts from its preservation target (the original plus the first
pass's smoothed edit) plus what the frame before added to its own target, instead of from its
original pose plus the frame before's edit: the start moves with the smoothed edit, so the
iteration does not have to catch up with it on every frame. The first pass, whose target is
the original pose, is unchanged.
"""

from __future__ import annotations

import numpy as np

from solver.ik.edit import PreparedEdit, edit_clip, prepare_edit
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import edit_smoothness
from tests.solver.reach_cases import reach_case, smoothness_off_and_on


def _span_start(still: PreparedEdit, frames, carry, target, follow):
    """Where each frame of a span starts: the span solved by `still`, a preparation with no
    iteration at all (no step, no polish)."""
    pb = still.problem
    lm, hold = np.zeros(pb.n_levels), np.zeros(pb.n)
    theta, _, _ = still._span(frames, carry.copy(), lm, hold, target, follow=follow)
    return theta


def test_a_frame_starts_from_its_target_plus_the_carried_offset_from_the_frame_befores():
    clip, bound = reach_case("mixamo")
    still = prepare_edit(clip, bound, SolverSettings(max_iterations=0, polish_iterations=0))
    pb = still.problem
    s, _ = still.runs[0]
    fr = np.arange(s + 10, s + 13)
    rows = pb.rows(fr)
    rng = np.random.default_rng(3)
    target = pb.theta0[rows] + rng.normal(scale=0.01, size=(fr.size, pb.n))
    carry = rng.normal(scale=0.01, size=pb.n)
    lo, hi = pb.lower, pb.upper
    start = _span_start(still, fr, carry, target, 1.0)
    np.testing.assert_allclose(start[0], np.clip(target[0] + carry, lo, hi), atol=1e-12)
    # No iteration: the next frame carries the same offset from its own target.
    np.testing.assert_allclose(start[1], np.clip(target[1] + carry, lo, hi), atol=1e-12)
    old = _span_start(still, fr, carry, target, 0.0)
    np.testing.assert_allclose(old[1], np.clip(pb.theta0[rows[1]] + carry, lo, hi), atol=1e-12)


def test_the_first_pass_is_the_same_with_or_without_it():
    # The first pass's target is the original pose: following it changes nothing, bit for bit.
    clip, bound = reach_case("mixamo")
    prepared = prepare_edit(clip, bound)
    pb = prepared.problem
    s, e = prepared.runs[0]
    fr = np.arange(s, e)
    out = []
    for follow in (0.0, 1.0):
        carry, lm, hold = np.zeros(pb.n), np.zeros(pb.n_levels), np.zeros(pb.n)
        target = pb.theta0[pb.rows(fr)]
        out.append(prepared._span(fr, carry, lm, hold, target, True, follow=follow))
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_mixamo_reach_holds_the_rule_only_with_the_target_followed():
    # Without it, 20.4° on Spine / LeftForeArm at frames 48-49 of the 14-frame ease-out (bound
    # 16.7° at 30 fps; 15.1° with it): there the first pass's own edit jumps (Spine's first
    # component -27° -> +1° between frames 48 and 49), the smoothed target eases across, and a
    # start carried from the original pose stays nearer the first pass's values than a start
    # that moves with the target (Spine at frame 47: -40° against -34°, the target -37°).
    # Measured with the pull at the first pass's pops off (SolverSettings.pop_pull) and the
    # iteration cap of 40 this was built under: with the pull off and the cap at 200 a frame of
    # the pop converges on to the other branch (115 iterations) and the reach breaks the rule
    # whether the target is followed or not (23.4° / 23.8°); with the defaults, the pull on, it
    # holds (5.7°).
    no_pull = {"pop_pull": 0.0, "max_iterations": 40}
    off, on = smoothness_off_and_on(*reach_case("mixamo"), no_pull, follow_target=0.0)
    assert not off.holds_beyond_original and off.worst_rotation().value > 19.0
    assert on.holds_beyond_original and on.worst_rotation().value < on.rotation_bound_deg
    clip, bound = reach_case("mixamo")
    defaults = edit_smoothness(clip, edit_clip(clip, bound).clip)
    assert defaults.holds_beyond_original and defaults.worst_rotation().value < 10.0
