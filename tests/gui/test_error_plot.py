"""The error plot tells the truth at a glance (issue 8, item 6), its legend beside the curves,
not on them; the timeline marks the edit's jumps and says a row's activity on hover (items 6
and 8)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyqtgraph as pg
import pytest
from PySide6.QtCore import QPoint, QPointF, QRect, Qt
from PySide6.QtWidgets import QApplication

from defmove_gui.widgets.error_plot import FLOOR_FRACTION, shown_errors, unit_words, y_range
from solver.files.units import skeleton_size
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import edit_smoothness
from tests.gui.conftest import mouse, wait_solved


def figure_size(w) -> float:
    return skeleton_size(w.doc.clip.skeleton) / w.doc.set_to_clip


def curve_y(curve) -> np.ndarray:
    return np.asarray(curve.getData()[1])


def test_a_zero_curve_gets_the_floor_not_an_axis_blown_up_from_nothing(window):
    w, ep = window, window.error_plot
    w.doc.errors[:] = 0.0
    ep.refresh_data()
    QApplication.processEvents()
    lo, hi = ep.y_view_range()
    assert lo == pytest.approx(0.0, abs=1e-12)
    assert hi == pytest.approx(FLOOR_FRACTION * figure_size(w), rel=1e-6)
    assert all((curve_y(c) == 0.0).all() for c in ep.curves)


def test_noise_below_the_tolerance_is_drawn_as_zero_and_the_floor_holds(window):
    w, ep = window, window.error_plot
    size = figure_size(w)
    tol = SolverSettings().tolerance * size
    rng = np.random.default_rng(3)
    noise = rng.uniform(0.0, 0.9 * tol, w.doc.errors.shape)
    noise[::7, 0] = 4e-5 * size / 170  # residuals of 4e-5 on a 170 cm figure, above tolerance
    w.doc.errors[:] = noise
    ep.refresh_data()
    QApplication.processEvents()
    y0 = curve_y(ep.curves[0])
    assert (y0[1::7] == 0.0).all()  # below tolerance: exactly 0
    _lo, hi = ep.y_view_range()
    assert hi == pytest.approx(0.01 * size, rel=1e-6)  # the floor, not 0-40 spikes of noise
    assert noise.max() < 0.01 * hi
    # no SI multiplier ("x1e-06") on the axis
    assert ep.plot.getPlotItem().getAxis("left").autoSIPrefixScale == 1.0


def test_a_real_error_sets_the_range_above_the_floor(window):
    w, ep = window, window.error_plot
    big = 0.2 * figure_size(w)
    w.doc.errors[:] = 0.0
    w.doc.errors[10, 1] = big
    ep.refresh_data()
    QApplication.processEvents()
    _lo, hi = ep.y_view_range()
    assert big < hi < 1.3 * big


def window_rect(w, widget) -> QRect:
    return QRect(widget.mapTo(w, QPoint(0, 0)), widget.size())


def view_box_rect(w, plot) -> QRect:
    """The plot's view box (where the curves are) in window pixels."""
    vb = plot.getPlotItem().getViewBox()
    r = plot.mapFromScene(vb.sceneBoundingRect()).boundingRect()
    return r.translated(plot.mapTo(w, QPoint(0, 0)))


def time_x(w, plot, t: float) -> float:
    """Window x of time `t` in `plot`."""
    vb = plot.getPlotItem().getViewBox()
    return plot.mapTo(w, plot.mapFromScene(vb.mapViewToScene(QPointF(t, 0.0)))).x()


def test_the_legend_is_beside_the_curves_and_the_time_axes_line_up(window, qtbot):
    """The legend is a list left of the plot, in the column of the timeline's row labels, one
    entry per constraint; nothing of it is drawn over the curves; a time is at the same x in
    the timeline and in the error plot."""
    w = window
    ep = w.error_plot
    cs = w.doc.cset.constraints
    assert ep.legend_labels() == [f"{c.name} · P{c.priority}" for c in cs]
    legend, curves = window_rect(w, ep.legend), view_box_rect(w, ep.plot)
    assert ep.legend.isVisible() and legend.width() > 60 and curves.width() > 200
    assert legend.right() < curves.left() and not legend.intersects(curves)
    for i in range(ep.legend.count()):  # every entry shown, inside the legend
        r = ep.legend.visualItemRect(ep.legend.item(i))
        assert ep.legend.viewport().rect().contains(r), i
    assert not [i for i in ep.plot.scene().items() if isinstance(i, pg.LegendItem)]
    # The legend and the left axis take the timeline's label column: the curves start where
    # the timeline's rows do, and both show the same times at the same place.
    rows = view_box_rect(w, w.timeline.plot)
    assert abs(curves.left() - rows.left()) <= 1
    T = w.doc.clip.duration
    for t in (0.1 * T, 0.5 * T, 0.9 * T):
        assert time_x(w, ep.plot, t) == pytest.approx(time_x(w, w.timeline.plot, t), abs=1.0)
    # A set with more constraints than the plot's height shows: the legend scrolls, the
    # curves keep their width and times.
    more = tuple(
        replace(cs[0], name=f"extra {n}", priority=cs[0].priority + n) for n in range(1, 13)
    )
    w.actions.live(replace(w.doc.cset, constraints=(*cs, *more)))
    qtbot.wait(20)
    assert ep.legend.count() == len(cs) + 12
    now = view_box_rect(w, ep.plot)  # lower: the timeline has more rows above it
    assert (now.left(), now.width()) == (curves.left(), curves.width())
    assert ep.legend.verticalScrollBar().maximum() > 0
    mid = time_x(w, w.timeline.plot, 0.5 * T)
    assert time_x(w, ep.plot, 0.5 * T) == pytest.approx(mid, abs=1.0)
    w.actions.cancel_live()
    assert ep.legend.count() == len(cs)
    wait_solved(qtbot, w)


def test_pure_helpers():
    assert (shown_errors(np.array([1e-7, 2e-6, -1e-9]), 1e-6) == [0.0, 2e-6, 0.0]).all()
    assert y_range(np.zeros((5, 2)), 0.3) == (0.0, 0.3)
    assert y_range(np.zeros((0, 0)), 0.3) == (0.0, 0.3)
    assert y_range(np.array([[1.0, 2.0]]), 0.3)[1] == pytest.approx(2.24)
    assert unit_words("cmu") == "CMU units (≈ 5.6 cm)"
    assert unit_words("cm") == "cm" and unit_words("in") == "inches"


def test_the_axis_says_its_unit_in_words(window):
    ep = window.error_plot
    label = ep.plot.getPlotItem().getAxis("left").labelText
    unit = window.view_link.units.name
    assert label == f"error ({unit_words(unit)})"
    ep.set_unit("cmu")
    assert ep.plot.getPlotItem().getAxis("left").labelText == "error (CMU units (≈ 5.6 cm))"


def test_hover_shows_the_exact_error_at_the_frame(window, qtbot):
    w, ep = window, window.error_plot
    f = w.doc.n_frames // 2
    w.doc.errors[f, 1] = 1.23456
    text = ep.show_hover(f * w.doc.frame_time)
    assert f"frame {f}" in text and "right wrist · P2: 1.235" in text
    # and under a real mouse over the plot
    vb = ep.plot.getPlotItem().getViewBox()
    from PySide6.QtCore import QPointF

    scene = vb.mapViewToScene(QPointF(f * w.doc.frame_time, 0.5 * sum(ep.y_view_range())))
    xy = ep.plot.mapFromScene(scene)
    ep.hover_text = ""
    mouse(ep.plot.viewport(), "move", (xy.x(), xy.y()), buttons=Qt.MouseButton.NoButton)
    qtbot.waitUntil(lambda: ep.hover.isVisible(), timeout=2000)
    assert (
        f"frame {f}" in ep.hover_text
        or f"frame {f - 1}" in ep.hover_text
        or (f"frame {f + 1}" in ep.hover_text)
    )


def test_jumps_of_the_edit_are_marked_on_the_timeline(window, qtbot):
    w, tl = window, window.timeline
    doc = w.doc
    # an abrupt goal: fully on from one frame to the next, far from the wrist -> pops
    t = doc.clip.duration
    mid = round(0.5 * t / doc.frame_time) * doc.frame_time
    w.actions.set_goal_timing(1, 0, (mid, mid, t, t))
    wait_solved(qtbot, w)
    qtbot.waitUntil(lambda: bool(tl.jumps), timeout=5000)
    expected = sorted(
        {j.frame for j in edit_smoothness(doc.clip, doc.edited_clip()).excess_jumps()}
    )
    assert sorted(tl.jumps) == expected
    xs = np.asarray(tl.jump_marks.getData()[0])
    np.testing.assert_allclose(np.sort(xs), np.array(expected) * doc.frame_time)
    f_mid = round(mid / doc.frame_time)
    assert any(abs(f - f_mid) <= 2 for f in expected)
    tips = [p.data() for p in tl.jump_marks.points()]
    assert all(tip.startswith("Jump at frame") and "°" in tip for tip in tips)


def test_a_goal_row_says_its_activity_under_the_mouse(window, qtbot):
    w, tl = window, window.timeline
    from tests.gui.test_timeline import to_pixels

    goal = w.doc.cset.constraints[1].goals[0]
    r = tl.rows.index((1, 0))
    t_on = 0.5 * (goal.timing[1] + goal.timing[2])
    xy = to_pixels(tl, t_on, r + 0.5)
    mouse(tl.plot.viewport(), "move", xy, buttons=Qt.MouseButton.NoButton)
    qtbot.waitUntil(lambda: tl._row_items[r].toolTip().startswith("activity"), timeout=2000)
    assert tl._row_items[r].toolTip().startswith("activity 1.00 at frame")
    t_ramp = 0.5 * (goal.timing[0] + goal.timing[1])
    f, a = tl.row_activity_at(r, t_ramp)
    assert 0.0 < a < 1.0
    assert tl.row_hover_tip(r, t_ramp).startswith(f"activity {a:.2f} at frame {f}")


@pytest.mark.parametrize("dx, dy", [(3, 0), (-3, 5), (2, -6)])
def test_a_handle_is_grabbed_anywhere_on_its_drawn_box(window, dx, dy):
    """Qt's hit test finds a transform-ignoring handle only within a pixel or two of its
    centre; a press elsewhere on its 7 x 16 px box must still retime, not shift the bar."""
    from tests.gui.conftest import drag
    from tests.gui.test_timeline import to_pixels

    tl, doc = window.timeline, window.doc
    t0, t1, t2, t3 = doc.cset.constraints[1].goals[0].timing
    r = tl.rows.index((1, 0))
    start = to_pixels(tl, t1, r + 0.5) + np.array([dx, dy], dtype=float)
    shift = to_pixels(tl, t1 - 4 * doc.frame_time, r + 0.5) - to_pixels(tl, t1, r + 0.5)
    drag(tl.plot.viewport(), start, start + shift)
    timing = doc.cset.constraints[1].goals[0].timing
    assert (timing[0], timing[2], timing[3]) == (t0, t2, t3)
    assert timing[1] < t1
