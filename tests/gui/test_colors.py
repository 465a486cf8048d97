"""The activity ramp (green -> yellow -> red by hue) and the priority palette, plain functions."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest

from defmove_gui.colors import activity_rgb, activity_rgba, priority_color


def test_ramp_ends_and_middle():
    assert activity_rgb(0.0) == pytest.approx((0.0, 1.0, 0.0))
    assert activity_rgb(0.5) == pytest.approx((1.0, 1.0, 0.0))  # yellow, not olive
    assert activity_rgb(1.0) == pytest.approx((1.0, 0.0, 0.0))


def test_ramp_is_the_hsv_hue_walk_from_120_to_0_degrees():
    a = np.linspace(0.0, 1.0, 101)
    expected = np.array([colorsys.hsv_to_rgb((1.0 - x) * 120.0 / 360.0, 1.0, 1.0) for x in a])
    got = activity_rgba(a)
    assert got.shape == (101, 4)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got[:, :3], expected, atol=1e-6)
    np.testing.assert_array_equal(got[:, 3], 1.0)


def test_every_step_is_fully_bright_and_hue_falls_monotonically():
    rgb = activity_rgba(np.linspace(0.0, 1.0, 57))[:, :3]
    hsv = np.array([colorsys.rgb_to_hsv(*c) for c in rgb])
    np.testing.assert_allclose(hsv[:, 1:], 1.0, atol=1e-6)  # saturation and value
    assert np.all(np.diff(hsv[:, 0]) < 0)


def test_scalar_matches_batch_and_alpha_is_passed_through():
    a = np.array([0.1, 0.37, 0.8])
    batch = activity_rgba(a, alpha=0.25)
    for x, row in zip(a, batch, strict=True):
        assert activity_rgb(x) == pytest.approx(tuple(row[:3]), abs=1e-6)
    np.testing.assert_array_equal(batch[:, 3], np.float32(0.25))


def test_out_of_range_is_clipped_and_nan_refused():
    np.testing.assert_allclose(activity_rgba(np.array([-0.5, 1.5])), activity_rgba([0.0, 1.0]))
    with pytest.raises(ValueError, match="NaN"):
        activity_rgba(np.array([0.2, np.nan]))
    with pytest.raises(ValueError, match="shape"):
        activity_rgba(np.zeros((2, 2)))


def test_priority_palette_is_distinct_and_cycles():
    first = [priority_color(i) for i in range(6)]
    assert len(set(first)) == 6
    for c in first:
        assert all(0.0 <= v <= 1.0 for v in c)
    # distinct means visibly distinct, not one rounding step apart
    d = [np.linalg.norm(np.subtract(p, q)) for i, p in enumerate(first) for q in first[i + 1 :]]
    assert min(d) > 0.2
    assert priority_color(6) == priority_color(0)
    with pytest.raises(ValueError):
        priority_color(-1)
