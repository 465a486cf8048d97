"""A run's edges (docs/solver.md): the final pass's target is the first pass's edit low-passed
along time, and beyond an edge of the run next to an original frame that edit continues as its
odd reflection about that frame (`solver.ik.edit._odd_extended`), so that the low-passed edit is
0 where the clip is original. Padded with zeros, the low-pass carried the edit of the frames
after a run's first frame back onto it: a plant ramping in at the run's first frame started the
final pass 3.6° away from the original pose, a step of 3.7° in one frame at 120 fps."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.ndimage import gaussian_filter1d

from solver.ik.edit import _odd_extended, edit_clip, prepare_edit
from solver.ik.smoothness import edit_smoothness
from tests.solver.reach_cases import named_case


@settings(max_examples=80, deadline=None)
@given(
    r=st.integers(1, 12),
    k=st.integers(1, 40),
    n=st.integers(1, 4),
    data=st.data(),
    left=st.booleans(),
    right=st.booleans(),
)
def test_the_low_passed_extension_is_zero_on_the_original_frames(r, k, n, data, left, right):
    # Runs shorter than the radius too: with both edges the reflections continue one another
    # (zero-padded beyond k rows, the low-passed edit was -0.06 to -0.12 of the edit there).
    edit = data.draw(arrays(float, (k, n), elements=st.floats(-3.0, 3.0)))
    ext, at = _odd_extended(edit, r, left, right)
    assert ext.shape == (k + (r + 1) * (left + right), n)
    np.testing.assert_array_equal(ext[at : at + k], edit)
    low = gaussian_filter1d(ext, r / 4.0, axis=0, mode="constant", truncate=4.0)
    m = min(r, k)
    if left:
        assert at == r + 1
        np.testing.assert_array_equal(ext[at - 1], 0.0)
        np.testing.assert_array_equal(ext[at - 1 - m : at - 1], -edit[:m][::-1])
        np.testing.assert_allclose(low[at - 1], 0.0, atol=1e-12)
    if right:
        np.testing.assert_array_equal(ext[at + k], 0.0)
        np.testing.assert_array_equal(ext[at + k + 1 : at + k + 1 + m], -edit[::-1][:m])
        np.testing.assert_allclose(low[at + k], 0.0, atol=1e-12)


def test_a_plant_ramping_in_at_a_run_start_starts_from_the_original_pose():
    # CMU hop: the run [816, 1248) starts with the left toe's goal ramping in (frame 816, its
    # activity near 0): the first pass leaves the left knee there within 0.01°; zero-padded, the
    # final pass turned it by 3.6° at that frame (a 3.7° step from the original frame before).
    clip, bound = named_case("plant feet cmu_131_03_hop_meters.bvh")
    assert (816, 1248) in prepare_edit(clip, bound).runs
    result = edit_clip(clip, bound)
    sk = clip.skeleton
    knee = sk.names.index("LeftKnee")
    cols = sk.channel_joint == knee
    edit_at_start = np.abs(result.clip.channels[816, cols] - clip.channels[816, cols]).max()
    assert edit_at_start < 1.5  # 1.1° (3.6° zero-padded)
    steps = edit_smoothness(clip, result.clip).rotation_deg[812:818, knee]
    assert steps.max() < 1.5  # 1.1° (3.7° zero-padded)
