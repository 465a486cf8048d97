"""The timeline: rows coloured by activity, handles that retime in one step, scrub, transport."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF
from PySide6.QtWidgets import QApplication

from defmove_gui.colors import activity_rgba
from solver.goals import activity
from tests.gui.conftest import drag, mouse


def to_pixels(tl, t: float, y: float) -> np.ndarray:
    """Timeline data point (seconds, row units) -> pixel in the plot's viewport."""
    p = tl.plot.mapFromScene(tl.view_box.mapViewToScene(QPointF(t, y)))
    return np.array([p.x(), p.y()], dtype=float)


def test_one_row_per_goal_coloured_green_to_red_by_activity(window):
    tl = window.timeline
    doc = window.doc
    assert tl.rows == [(0, 0), (1, 0)]
    ticks = [label for _, label in tl.plot.getPlotItem().getAxis("left")._tickLevels[0]]
    assert ticks == ["right elbow · P1 · position", "right wrist · P2 · position"]
    goal = doc.cset.constraints[1].goals[0]
    img = tl._row_items[1].image  # (F, 1, 4) uint8
    a = activity(doc.clip.times, goal.timing)
    expected = (activity_rgba(a)[:, :3] * 255).astype(np.uint8)
    np.testing.assert_array_equal(img[:, 0, :3], expected)
    assert img[0, 0, 1] == 255 and img[0, 0, 0] == 0  # off: green
    mid = doc.n_frames // 2
    assert img[mid, 0, 0] == 255 and img[mid, 0, 1] == 0  # fully on: red


def test_dragging_a_handle_retimes_the_goal_in_one_undoable_step(window, qtbot):
    w = window
    tl = w.timeline
    doc = w.doc
    before = doc.cset
    t0, t1, t2, t3 = doc.cset.constraints[1].goals[0].timing
    start = to_pixels(tl, t1, 1.5)
    target = t1 - 5 * doc.frame_time
    drag(tl.plot.viewport(), start, to_pixels(tl, target, 1.5))
    timing = doc.cset.constraints[1].goals[0].timing
    assert abs(timing[1] - target) <= doc.frame_time  # snapped to a frame near the mouse
    assert timing[1] < t1 and (timing[0], timing[2], timing[3]) == (t0, t2, t3)
    assert w.undo_stack.count() == 1 and w.undo_stack.text(0).startswith("Retime goal 1")
    assert doc.selection.constraint == 1 and doc.selection.goal == 0
    # handles cannot cross: dragging t1 far past t2 stops at t2
    drag(tl.plot.viewport(), to_pixels(tl, timing[1], 1.5), to_pixels(tl, t3 + 0.5, 1.5))
    crossed = doc.cset.constraints[1].goals[0].timing
    assert crossed[1] == crossed[2] == t2
    assert list(crossed) == sorted(crossed)
    w.undo_action.trigger()
    w.undo_action.trigger()
    assert doc.cset == before


def test_double_click_selects_the_row_and_a_click_scrubs(window, qtbot):
    w = window
    tl = w.timeline
    doc = w.doc
    doc.select(constraint=-1)
    t = 0.2 * doc.clip.duration
    xy = to_pixels(tl, t, -0.35)  # on the ruler
    mouse(tl.plot.viewport(), "press", xy)
    mouse(tl.plot.viewport(), "release", xy)
    QApplication.processEvents()
    assert doc.frame == round(t / doc.frame_time)
    assert tl.frame_box.value() == doc.frame
    assert tl.time_label.text() == f"{doc.time:.3f} s"
    row = to_pixels(tl, 0.02, 1.5)
    viewport = tl.plot.viewport()
    mouse(viewport, "press", row)
    mouse(viewport, "release", row)
    mouse(viewport, "double", row)
    mouse(viewport, "release", row)
    QApplication.processEvents()
    assert (doc.selection.constraint, doc.selection.goal) == (1, 0)
    assert w.panel.goal_list.currentRow() == 0


def test_transport(window, qtbot):
    w = window
    doc = w.doc
    w.first_action.trigger()
    assert doc.frame == 0
    w.step_forward_action.trigger()
    w.jump_forward_action.trigger()
    assert doc.frame == 11
    w.step_back_action.trigger()
    assert doc.frame == 10
    w.last_action.trigger()
    assert doc.frame == doc.n_frames - 1
    w.jump_back_action.trigger()
    assert doc.frame == doc.n_frames - 11
    w.timeline.loop_box.setChecked(False)
    w.first_action.trigger()
    w.play_action.trigger()
    assert w.timeline.playing
    qtbot.waitUntil(lambda: doc.frame == doc.n_frames - 1, timeout=5000)
    qtbot.waitUntil(lambda: not w.timeline.playing, timeout=2000)  # stops at the end
    w.timeline.loop_box.setChecked(True)
    w.timeline.speed_box.setCurrentIndex(w.timeline.speed_box.findData(2.0))
    w.play_action.trigger()
    seen = set()
    qtbot.waitUntil(lambda: seen.add(doc.frame) or (0 in seen and len(seen) > 5), timeout=5000)
    w.play_action.trigger()
    assert not w.timeline.playing
