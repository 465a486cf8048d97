"""The normal offset carried from frame to frame by preservation (kernels._held_offset,
docs/solver.md "Preservation's normal offset").

A frame's preservation error, target - theta, has a part in the span of the task rows that no
preservation step can reduce (the target is off the constraint manifold). On a curved manifold a
far normal offset turns into a tangential pull (the target lies beyond the manifold's focal
distance: the nearest point stops being a minimum) and the iteration drifts to another branch.
The next frame of a run subtracts that normal part, so its target is where the frame before
left it in the normal directions. The offset carried is a blend of the one just measured and
the one carried so far (`SolverSettings.hold_blend`): where an unmet level's rows let
preservation through, the pose follows the held offset, and a whole hold oscillates.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_solver import reference_set
from solver.files.bvh import read_bvh
from solver.ik import kernels as kn
from solver.ik.edit import prepare_edit
from solver.ik.problem import SolverSettings
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from tests.conftest import SHARED_BVH
from tests.solver.reach_cases import reach_case, smoothness_off_and_on


def _held(
    J: np.ndarray,
    theta: np.ndarray,
    target: np.ndarray,
    vs: np.ndarray,
    gain: float,
    blend: float = 1.0,
    carried: np.ndarray | None = None,
):
    n = theta.size
    st = np.zeros(kn.N_SETTINGS)
    st[kn.S_ATOL], st[kn.S_RTOL], st[kn.S_HOLD] = 1e-12, 1e-6, gain
    st[kn.S_HOLD_BLEND] = blend
    hold = np.zeros(n) if carried is None else carried.copy()
    kn._held_offset(
        theta,
        target,
        vs,
        np.zeros(0, dtype=np.bool_),
        np.zeros((0, 3), dtype=np.int64),
        np.zeros((0, 3, 3)),
        np.zeros((0, 3, 3)),
        J.copy(),
        np.empty_like(J),
        st,
        hold,
        np.empty((3, 3)),
        np.empty(3),
    )
    return hold


@pytest.mark.parametrize("dependent", [False, True])
@pytest.mark.parametrize("gain", [1.0, 0.5])
def test_the_held_offset_is_the_row_space_part_of_the_preservation_error(dependent, gain):
    rng = np.random.default_rng(7)
    m, n = 6, 11
    J = rng.normal(size=(m, n))
    if dependent:  # dependent rows: the Gram matrix is singular, Gram-Schmidt decides the rank
        J[4] = J[1] - 2.0 * J[2]
        J[5] = 0.0
    vs = rng.uniform(0.5, 2.0, n)
    theta, target = rng.normal(size=n), rng.normal(size=n)
    hold = _held(J, theta, target, vs, gain)
    Js = J * vs  # the solver's scaled unknowns: theta / vs
    v = (target - theta) / vs
    row_part = np.linalg.pinv(Js) @ (Js @ v)
    np.testing.assert_allclose(hold, -gain * row_part, atol=1e-12)
    # In the row space (a combination of the rows), and v + hold / gain has no row-space part.
    y = np.linalg.lstsq(Js.T, hold, rcond=None)[0]
    np.testing.assert_allclose(Js.T @ y, hold, atol=1e-12)
    np.testing.assert_allclose(Js @ (v + hold / gain), 0.0, atol=1e-11)


@pytest.mark.parametrize("blend", [1.0, 0.8, 0.5])
def test_the_offset_carried_blends_the_one_measured_into_the_one_carried_so_far(blend):
    rng = np.random.default_rng(11)
    m, n = 5, 9
    J = rng.normal(size=(m, n))
    vs = rng.uniform(0.5, 2.0, n)
    theta, target, carried = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    measured = _held(J, theta, target, vs, 1.0)
    blended = _held(J, theta, target, vs, 1.0, blend, carried)
    np.testing.assert_allclose(blended, (1.0 - blend) * carried + blend * measured, atol=1e-12)
    if blend == 1.0:  # the offset measured alone, bit for bit: the hold as before its blend
        np.testing.assert_array_equal(blended, measured)


@pytest.mark.parametrize("blend", [0.0, -0.5, 1.5])
def test_a_blend_outside_zero_to_one_is_refused(blend):
    with pytest.raises(ValueError, match="hold_blend"):
        SolverSettings(hold_blend=blend)


def _first_pass_lower_back(hold_blend: float) -> np.ndarray:
    """The first pass's LowerBack channels (140, 3) on CMU jump's frames 0-139 under the
    benchmark's reference set (feet, the elbow and a conflicting wrist, never met)."""
    clip = read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh")
    bound = bind_constraint_set(constraint_set_from_dict(reference_set(clip)), clip)
    prepared = prepare_edit(clip, bound, SolverSettings(hold_blend=hold_blend))
    pb = prepared.problem
    frames = np.arange(140)
    theta, _, _ = prepared._span(
        frames,
        np.zeros(pb.n),
        np.zeros(pb.n_levels),
        np.zeros(pb.n),
        pb.theta0[pb.rows(frames)],
        True,
    )
    sk = clip.skeleton
    columns = np.flatnonzero(sk.channel_joint == sk.names.index("LowerBack"))
    return pb.channels(frames, theta)[:, columns]


def _largest_second_difference(channels: np.ndarray) -> float:
    return float(np.abs(np.diff(channels, n=2, axis=0)).max())


def test_a_whole_hold_oscillates_along_an_unmet_levels_rows_and_the_blend_damps_it():
    # Held whole (blend 1), the conflicting wrist level's rows let preservation through: the
    # pose follows the held offset, whose measured value flips sign every frame (the lower
    # back alternates by about 20° between frames 60 and 140). Blended, it settles.
    whole, blended = _first_pass_lower_back(1.0), _first_pass_lower_back(0.8)
    assert _largest_second_difference(whole[60:]) > 20.0
    assert _largest_second_difference(blended[60:]) < 1.0


def test_the_bandai_reach_holds_the_rule_only_with_the_normal_offset_carried():
    # Without it, 24.9° on Spine at frame 75 (bound 16.7° at 30 fps; 37° on LowerArm_L at
    # frame 140 before the final pass's start followed its target, test_follow_target.py): the
    # smoothed target is far off the constraint manifold there, and its normal offset pulls the
    # arm across.
    # With the pull at the first pass's pops off (SolverSettings.pop_pull): the hold alone.
    no_pull = {"pop_pull": 0.0}
    off, on = smoothness_off_and_on(*reach_case("bandai_walk"), no_pull, preservation_hold=0.0)
    assert not off.holds_beyond_original and off.worst_rotation().value > 20.0
    assert on.holds_beyond_original and on.worst_rotation().value < off.rotation_bound_deg


def test_a_frame_solved_alone_does_not_see_it():
    # The drag preview (one frame, its own start) and a run's first frame carry no offset.
    clip, bound = reach_case("bandai_walk")
    with_hold = prepare_edit(clip, bound)
    without = prepare_edit(clip, bound, SolverSettings(preservation_hold=0.0))
    f = int(with_hold.runs[0][0]) + 40
    for start in (None, clip.channels[f] + 0.5):
        a = with_hold.solve_frame(f, start)
        b = without.solve_frame(f, start)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
