"""The timeline: rows coloured by activity, handles that retime in one step, scrub, transport."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from PySide6.QtCore import QPointF
from PySide6.QtWidgets import QApplication

from defmove_gui.colors import activity_rgba
from solver.sets.goals import activity
from tests.gui.conftest import drag, mouse, press_escape, start_drag, undo_all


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
    w.menus.undo_action.trigger()
    w.menus.undo_action.trigger()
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
    assert tl.transport.frame_box.value() == doc.frame
    assert tl.transport.time_label.text() == f"{doc.time:.3f} s"
    row = to_pixels(tl, 0.02, 1.5)
    viewport = tl.plot.viewport()
    mouse(viewport, "press", row)
    mouse(viewport, "release", row)
    mouse(viewport, "double", row)
    mouse(viewport, "release", row)
    QApplication.processEvents()
    assert (doc.selection.constraint, doc.selection.goal) == (1, 0)
    assert w.panel.goals.goal_list.currentRow() == 0


def test_transport(window, qtbot):
    w = window
    doc = w.doc
    w.menus.first_action.trigger()
    assert doc.frame == 0
    w.menus.step_forward_action.trigger()
    w.menus.jump_forward_action.trigger()
    assert doc.frame == 11
    w.menus.step_back_action.trigger()
    assert doc.frame == 10
    w.menus.last_action.trigger()
    assert doc.frame == doc.n_frames - 1
    w.menus.jump_back_action.trigger()
    assert doc.frame == doc.n_frames - 11
    w.timeline.transport.loop_box.setChecked(False)
    w.menus.first_action.trigger()
    w.menus.play_action.trigger()
    assert w.timeline.transport.playing
    # Frames follow the wall clock: playing the clip to its end takes its duration.
    play_ms = 1000 * doc.n_frames * doc.clip.frame_time
    qtbot.waitUntil(lambda: doc.frame == doc.n_frames - 1, timeout=int(play_ms) + 3000)
    qtbot.waitUntil(lambda: not w.timeline.transport.playing, timeout=2000)  # stops at the end
    w.timeline.transport.loop_box.setChecked(True)
    w.timeline.transport.speed_box.setCurrentIndex(w.timeline.transport.speed_box.findData(2.0))
    w.menus.play_action.trigger()
    seen: list[int] = []

    def on_doc(event: str) -> None:  # every frame shown, not only those a poll happens to see
        if event == "frame":
            seen.append(doc.frame)

    def wrapped() -> bool:
        # Started on the last frame: looping comes round to the start. Frames follow the wall
        # clock, so a late tick under load may skip frame 0 itself; a drop is the wrap.
        return len(seen) > 5 and any(b < a for a, b in pairwise([doc.n_frames - 1, *seen]))

    doc.subscribe(on_doc)
    qtbot.waitUntil(wrapped, timeout=5000)
    doc.unsubscribe(on_doc)
    w.menus.play_action.trigger()
    assert not w.timeline.transport.playing


def test_dragging_a_whole_goal_bar_shifts_its_four_times_in_one_undoable_step(window, qtbot):
    w = window
    tl = w.timeline
    doc = w.doc
    before = doc.cset
    timing = np.array(doc.cset.constraints[1].goals[0].timing)
    dt = doc.frame_time
    grab = (timing[1] + timing[2]) / 2  # on the bar, between the handles
    shift = -6 * dt
    drag(tl.plot.viewport(), to_pixels(tl, grab, 1.5), to_pixels(tl, grab + shift, 1.5))
    moved = np.array(doc.cset.constraints[1].goals[0].timing)
    delta = moved - timing
    assert abs(delta[0] - shift) <= dt  # snapped to whole frames near the mouse's travel
    np.testing.assert_allclose(delta, delta[0], atol=1e-9)  # all four together
    np.testing.assert_allclose(delta[0] / dt, round(delta[0] / dt), atol=1e-6)
    assert w.undo_stack.count() == 1 and w.undo_stack.text(0).startswith("Retime goal 1")
    assert doc.cset.constraints[0] == before.constraints[0]  # the other goal is untouched
    # far past the end: clipped so the bar ends on the clip's last frame, shape kept
    drag(tl.plot.viewport(), to_pixels(tl, grab, 1.5), to_pixels(tl, grab + 10.0, 1.5))
    clipped = np.array(doc.cset.constraints[1].goals[0].timing)
    assert clipped[3] == pytest.approx(doc.clip.duration)
    np.testing.assert_allclose(np.diff(clipped), np.diff(timing), atol=1e-9)
    # and past the start
    grab = (clipped[1] + clipped[2]) / 2
    drag(tl.plot.viewport(), to_pixels(tl, grab, 1.5), to_pixels(tl, grab - 10.0, 1.5))
    start_clipped = np.array(doc.cset.constraints[1].goals[0].timing)
    assert start_clipped[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(start_clipped), np.diff(timing), atol=1e-9)
    undo_all(qtbot, w, 3, before)


def test_a_drag_off_the_bar_still_scrubs(window):
    w = window
    tl = w.timeline
    doc = w.doc
    before = doc.cset
    t0 = doc.cset.constraints[1].goals[0].timing[0]
    start, end = 0.25 * t0, 0.75 * t0  # before the goal's bar, on its row
    assert start > doc.frame_time and end - start > 2 * doc.frame_time
    drag(tl.plot.viewport(), to_pixels(tl, start, 1.5), to_pixels(tl, end, 1.5))
    assert doc.cset == before and w.undo_stack.count() == 0
    assert doc.frame == round(end / doc.frame_time)


def test_escape_cancels_a_handle_drag(window, qtbot):
    w = window
    tl = w.timeline
    doc = w.doc
    before = doc.cset
    t1 = doc.cset.constraints[1].goals[0].timing[1]
    viewport = tl.plot.viewport()
    start = to_pixels(tl, t1, 1.5)
    start_drag(viewport, start, (-8.0, 0.0))
    assert doc.cset != before  # shown live
    press_escape(qtbot, w, viewport)
    assert doc.cset == before
    handle = tl._handles[tl.rows.index((1, 0))][1]
    assert handle.pos().x() == pytest.approx(t1)  # the handle is drawn back where it was
    mouse(viewport, "move", start + np.array([-80.0, 0.0]))
    mouse(viewport, "release", start + np.array([-80.0, 0.0]))
    QApplication.processEvents()
    assert doc.cset == before and w.undo_stack.count() == 0


@pytest.mark.parametrize("frames", [3, 48, 600, 20_000])
def test_frame_ticks_fall_on_whole_frames_and_never_repeat(qtbot, frames):
    from defmove_gui.widgets.timeline_items import FrameAxis

    axis = FrameAxis("top")
    axis.frame_time = 1 / 120
    end = (frames - 1) * axis.frame_time
    for spacing, values in axis.tickValues(0.0, end, 800):
        labels = axis.tickStrings(values, 1.0, spacing)
        assert len(set(labels)) == len(labels), labels
        np.testing.assert_allclose(
            np.asarray(values) / axis.frame_time, np.round(np.asarray(values) / axis.frame_time)
        )
    # the spacings are whole frame counts, coarsest first
    spacings = [s for s, _ in axis.tickValues(0.0, end, 800)]
    assert spacings == sorted(spacings, reverse=True)


def test_a_long_constraint_name_keeps_its_row_named_with_priority_and_kind(window):
    """The row-label axis drops a label wider than itself: a long name is shortened at its end,
    its priority and kind kept, and the whole name stays in the row's tooltip."""
    from PySide6.QtGui import QFontMetrics

    from defmove_gui.widgets.timeline import AXIS_WIDTH

    doc = window.doc
    ci = window.panel.constraint
    doc.select(constraint=1, goal=0)
    long_name = "right wrist reaching over the table towards the far corner of the room"
    ci.name_edit.setText(long_name)
    ci.name_edit.editingFinished.emit()
    assert doc.cset.constraints[1].name == long_name
    tl = window.timeline
    axis = tl.plot.getPlotItem().getAxis("left")
    label = [text for _, text in axis._tickLevels[0]][1]
    assert label.endswith(" · P2 · position") and label.startswith("right wrist") and "…" in label
    metrics = QFontMetrics(axis.style.get("tickFont") or axis.font())
    assert metrics.horizontalAdvance(label) <= AXIS_WIDTH - 16
    assert long_name in tl._row_items[1].toolTip()
