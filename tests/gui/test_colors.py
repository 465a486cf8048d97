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


def cie_lab(rgb) -> np.ndarray:
    """sRGB in [0, 1] -> CIE L*a*b* (D65), to measure how different two colours look."""
    c = np.asarray(rgb, dtype=float)
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    to_xyz = np.array(
        [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]
    )
    xyz = to_xyz @ linear / np.array([0.95047, 1.0, 1.08883])
    e = 6 / 29
    f = np.where(xyz > e**3, np.cbrt(xyz), xyz / (3 * e**2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def delta_e(p, q) -> float:
    return float(np.linalg.norm(cie_lab(p) - cie_lab(q)))


def test_the_first_priority_levels_look_clearly_different_on_the_dark_plots():
    # ~2.3 is a just-noticeable difference; 30 is "another colour" at a glance in thin lines
    levels = [priority_color(i) for i in range(4)]
    for i, p in enumerate(levels):
        for q in levels[i + 1 :]:
            assert delta_e(p, q) > 30.0, (p, q)
    assert delta_e(priority_color(0), priority_color(2)) > 45.0  # P1 vs P3 (they were close)
    dark = (30 / 255, 31 / 255, 34 / 255)  # the timeline and error plot background
    for c in levels:
        assert delta_e(c, dark) > 45.0
