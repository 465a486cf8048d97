"""Edit › Plant feet… (issue 11): the thresholds, the live preview of the contacts on the
timeline, OK as one undo step, Cancel, and a clip with no foot."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtWidgets import QApplication

from defmove_gui import colors
from defmove_gui.plant_feet import PlantFeetDialog
from defmove_gui.viewport.layers import PLANTED_PX
from solver.files.bvh import read_bvh, write_bvh
from solver.kinematics import point_in_joint
from solver.sets.goals import activity
from solver.sets.io import save_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import SHARED_BVH
from tests.gui.conftest import drag, mouse, wait_solved

POINTS = {"left heel", "left toe", "right heel", "right toe"}


def window_with_a_lift(make_window, qtbot, clip_path: Path, tmp_path: Path):
    """A solved window on `clip_path` with a one-constraint set (an offset goal on the hips)."""
    lift = Goal("offset", (0.0, 3.0, 0.0), (0.5, 0.7, 1.2, 1.4))
    set_path = tmp_path / "lift.json"
    save_constraint_set(ConstraintSet((Constraint("hips", "Hips", 1, goals=(lift,)),)), set_path)
    w = make_window()
    assert w.files.load(clip_path, set_path), w.errors_shown
    wait_solved(qtbot, w)
    return w


@pytest.fixture
def walk_window(make_window, tmp_path: Path, qtbot):
    """A window on 60 frames (2 s) of the Bandai walk with a one-constraint set."""
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    clip_path = tmp_path / "walk.bvh"
    write_bvh(clip.with_channels(clip.channels[:60]), clip_path)
    return window_with_a_lift(make_window, qtbot, clip_path, tmp_path)


def open_dialog(w) -> PlantFeetDialog:
    w.menus.plant_feet_action.trigger()
    dialog = w.findChild(PlantFeetDialog)
    assert dialog is not None and dialog.isVisible()
    return dialog


def timeline_names(w) -> set[str]:
    cs = w.doc.cset.constraints
    return {cs[k].name for k, _g in w.timeline.rows}


def undo_and_redo_the_plant(w, qtbot, start: ConstraintSet, planted: ConstraintSet) -> None:
    """Once the planted set is solved, Undo puts the set back to `start` (the timeline down to
    its one row) and Redo brings `planted` back."""
    wait_solved(qtbot, w)
    w.menus.undo_action.trigger()
    assert w.doc.cset == start and len(w.timeline.rows) == 1
    w.menus.redo_action.trigger()
    assert w.doc.cset == planted


def test_plant_feet_is_in_the_edit_menu(walk_window):
    edit = next(a.menu() for a in walk_window.menuBar().actions() if a.text() == "&Edit")
    assert walk_window.menus.plant_feet_action in edit.actions()


def test_preview_follows_the_thresholds_and_ok_is_one_undo_step(walk_window, qtbot):
    w = walk_window
    start = w.doc.cset
    dialog = open_dialog(w)
    # The contacts are on the timeline at once, one bar per contact, before OK.
    assert timeline_names(w) >= POINTS
    found = len(dialog.detection.contacts)
    assert found > 0 and len(w.timeline.rows) == found + 1
    assert w.undo_stack.count() == 0
    assert "contacts" in dialog.summary.text()
    levels = {c.name: c.priority for c in w.doc.cset.constraints}
    assert levels["hips"] == 2 and {levels[n] for n in POINTS} == {1}
    # Thresholds at zero: nothing found, the set as it was.
    dialog.height_spin.setValue(0.0)
    assert w.doc.cset == start and len(w.timeline.rows) == 1
    dialog.height_spin.setValue(1000.0)
    dialog.speed_spin.setValue(100000.0)  # everything: one contact per point, the whole clip
    assert len(w.timeline.rows) == 4 + 1
    dialog.height_spin.setValue(0.03 * dialog.detection.size)
    dialog.speed_spin.setValue(0.5 * dialog.detection.size)
    assert len(w.timeline.rows) == found + 1
    planted = w.doc.cset
    dialog.accept()
    assert w.undo_stack.count() == 1 and w.doc.cset == planted
    undo_and_redo_the_plant(w, qtbot, start, planted)
    wait_solved(qtbot, w)


def test_cancel_puts_the_set_back(walk_window, qtbot):
    w = walk_window
    start = w.doc.cset
    dialog = open_dialog(w)
    assert w.doc.cset != start
    dialog.reject()
    assert w.doc.cset == start and w.undo_stack.count() == 0
    wait_solved(qtbot, w)


def test_a_clip_without_feet_opens_the_dialog_asking_for_the_joints(
    make_window, tmp_path: Path, qtbot
):
    """No foot by H-Anim names: the dialog still opens, says what it looked for, its Feet field
    focused, OK disabled, the set unchanged (tests/gui/test_plant_feet_named.py types them)."""
    w = make_window()
    assert w.files.load(SHARED_BVH / "sinusoidal_4joints_60fps.bvh"), w.errors_shown
    wait_solved(qtbot, w)
    start = w.doc.cset
    dialog = open_dialog(w)
    assert dialog.detection is None
    assert "l_talocrural" in dialog.summary.text() and "Feet" in dialog.summary.text()
    assert "--feet" not in dialog.summary.text()
    assert dialog.focusWidget() is dialog.feet_edit
    assert not dialog.ok_button.isEnabled()
    assert w.doc.cset == start and w.undo_stack.count() == 0
    dialog.reject()
    assert w.doc.cset == start and w.undo_stack.count() == 0


def plant_levels(w, f: int) -> dict[str, float]:
    """Foot point name -> the largest activity of its plant goals on frame `f`, where > 0."""
    t = np.array([f * w.doc.frame_time])
    out = {}
    for c in w.doc.cset.constraints:
        if c.name in POINTS:
            a = max(float(activity(t, g.timing)[0]) for g in c.goals)
            if a > 0:
                out[c.name] = a
    return out


def test_planted_foot_points_are_drawn_as_squares_in_their_activity_colour(walk_window, qtbot):
    w = walk_window
    open_dialog(w).accept()
    wait_solved(qtbot, w)
    layers, view = w.view._layers, w.view
    names = [c.name for c in w.doc.cset.constraints]
    seen_ramp = seen_full = False
    for f in range(w.doc.n_frames):
        w.doc.set_frame(f)
        w.view_link.refresh_view()
        levels = plant_levels(w, f)
        pos = np.asarray(layers.planted.pos).reshape(-1, 3)
        assert len(pos) == len(levels), (f, levels)
        assert layers.planted.visible() == bool(levels)
        if not levels:
            continue
        edited = w.doc.edited_pose_at(f)
        bound = w.doc.bound
        expected = []
        for name in levels:  # in the set's order, as drawn
            bc = bound.constraints[names.index(name)]
            expected.append(point_in_joint(edited, bc.effector, bc.offset)[0])
        order = [n for n in names if n in levels]
        expected = [expected[list(levels).index(n)] for n in order]
        assert np.allclose(pos, view._to_display(np.array(expected)), atol=1e-3)
        colour = np.asarray(layers.planted.color).reshape(-1, 4)
        want = colors.activity_rgba(np.array([levels[n] for n in order]))
        assert np.allclose(colour, want, atol=1e-6)
        a = np.array([levels[n] for n in order])
        seen_full |= bool((a == 1.0).any())
        seen_ramp |= bool(((a > 0) & (a < 1)).any())
    assert seen_full and seen_ramp
    # A set without plant goals plants nothing.
    w.menus.undo_action.trigger()
    wait_solved(qtbot, w)
    w.view_link.refresh_view()
    assert len(np.asarray(layers.planted.pos).reshape(-1, 3)) == 0
    assert not layers.planted.visible()


def test_planted_squares_show_on_screen(walk_window, qtbot, tmp_path: Path):
    """What a person sees: on a frame where a heel is fully planted, the pixels round its
    projection are in the activity colour's red (the square drawn round the point)."""
    w = walk_window
    open_dialog(w).accept()
    wait_solved(qtbot, w)
    names = [c.name for c in w.doc.cset.constraints]
    f = next(f for f in range(w.doc.n_frames) if plant_levels(w, f).get("left heel") == 1.0)
    w.doc.set_frame(f)
    w.view_link.refresh_view()
    w.view.frame_character(None)
    qtbot.wait(50)
    bc = w.doc.bound.constraints[names.index("left heel")]
    p = point_in_joint(w.doc.edited_pose_at(f), bc.effector, bc.offset)
    xy = w.view.project_clip_points(p)[0]
    image = w.view.grabFramebuffer()
    image.save(str(tmp_path / "planted.png"))
    ratio = w.view.devicePixelRatioF()
    half = PLANTED_PX / 2 - 1.5  # on the square's band, inside its outer edge

    def red(x: float, y: float) -> bool:
        c = image.pixelColor(int(x * ratio), int(y * ratio))
        return c.red() > 180 and c.green() < 90 and c.blue() < 90

    # Each side's band within 2 px of where it should be: the band is antialiased, and a
    # sub-pixel shift of the heel's projection dims its outermost pixels below the red test.
    reds = 0
    for ux, uy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        reds += any(
            red(xy[0] + ux * (half + d), xy[1] + uy * (half + d)) for d in (-2, -1, 0, 1, 2)
        )
    assert reds >= 3, f"the square round the left heel is not drawn red at {xy}"


def lane_labels(w) -> list[str]:
    return [label for _, label in w.timeline.plot.getPlotItem().getAxis("left")._tickLevels[0]]


def lanes_of(w) -> dict[str, set[int]]:
    """Constraint name -> the timeline rows its bars are drawn in."""
    cs = w.doc.cset.constraints
    out: dict[str, set[int]] = {}
    for (k, _g), lane in zip(w.timeline.rows, w.timeline.lanes, strict=True):
        out.setdefault(cs[k].name, set()).add(lane)
    return out


def check_one_row_per_foot_point(w) -> None:
    lanes = lanes_of(w)
    assert all(len(lanes[n]) == 1 for n in POINTS)  # each point's contacts in one row
    rows = [next(iter(lanes[n])) for n in POINTS]
    assert len(set(rows)) == 4 and lanes["hips"].isdisjoint(rows)
    labels = lane_labels(w)
    assert len(labels) == 5  # 4 foot points and the set's own goal
    cs = {c.name: c for c in w.doc.cset.constraints}
    for n in POINTS:
        count = len(cs[n].goals)
        assert f"{n} · P1 · {count} contact{'s' if count != 1 else ''}" in labels
    assert "hips · P2 · offset" in labels


def test_the_timeline_has_one_row_per_foot_point_in_the_preview_and_after_ok(walk_window, qtbot):
    w = walk_window
    tl = w.timeline
    dialog = open_dialog(w)
    check_one_row_per_foot_point(w)  # the live preview
    found = len(dialog.detection.contacts)
    assert len(tl.rows) == found + 1  # one bar per contact
    assert tl.plot.minimumHeight() == 60 + 24 * 5  # rows, not bars, set the height
    # Bars in a row show their own contact only: off (transparent) outside [t0, t3].
    cs = w.doc.cset.constraints
    times = w.doc.clip.times
    for r, (k, g) in enumerate(tl.rows):
        if cs[k].name not in POINTS:
            continue
        t0, _t1, _t2, t3 = cs[k].goals[g].timing
        alpha = tl._row_items[r].image[:, 0, 3]
        outside = (times < t0 - 1e-6) | (times > t3 + 1e-6)
        assert (alpha[outside] == 0).all() and (alpha[~outside] > 0).any()
    dialog.height_spin.setValue(1000.0)
    dialog.speed_spin.setValue(100000.0)  # one contact per point: one bar per row
    assert len(tl.rows) == 5 and sorted(tl.lanes) == [0, 1, 2, 3, 4]
    dialog.height_spin.setValue(0.03 * dialog.detection.size)
    dialog.speed_spin.setValue(0.5 * dialog.detection.size)
    dialog.accept()
    wait_solved(qtbot, w)
    check_one_row_per_foot_point(w)  # after OK


def test_a_contact_is_adjusted_on_its_row_like_any_goal(walk_window, qtbot):
    """See the contacts on the timeline, adjust one: double-click selects the bar under the
    mouse in a foot point's row, dragging it shifts that contact alone (one undo step), Del
    deletes it and its row stays."""
    from tests.gui.test_timeline import to_pixels

    w = walk_window
    open_dialog(w).accept()
    wait_solved(qtbot, w)
    tl, doc = w.timeline, w.doc
    planted = doc.cset
    names = [c.name for c in planted.constraints]
    k = names.index("left heel")
    heel = planted.constraints[k]
    assert len(heel.goals) >= 2
    g = 0  # a contact with another beside it in its row
    _t0, t1, t2, _t3 = heel.goals[g].timing
    lane = tl.lanes[tl.rows.index((k, g))]
    viewport = tl.plot.viewport()
    grab = (t1 + t2) / 2
    xy = to_pixels(tl, grab, lane + 0.5)
    mouse(viewport, "press", xy)
    mouse(viewport, "release", xy)
    mouse(viewport, "double", xy)
    mouse(viewport, "release", xy)
    QApplication.processEvents()
    assert (doc.selection.constraint, doc.selection.goal) == (k, g)
    other = heel.goals[g + 1].timing  # the next bar of the same row
    xy2 = to_pixels(tl, (other[1] + other[2]) / 2, lane + 0.5)
    for kind in ("press", "release", "double", "release"):
        mouse(viewport, kind, xy2)
    QApplication.processEvents()
    assert (doc.selection.constraint, doc.selection.goal) == (k, g + 1)
    sel = tl._selected_rect.rect()  # the outline is round that bar alone
    assert sel.left() == pytest.approx(other[0] - doc.frame_time / 2)
    assert sel.right() == pytest.approx(other[3] + doc.frame_time / 2)
    dt = doc.frame_time
    shift = -2 * dt
    drag(viewport, xy, to_pixels(tl, grab + shift, lane + 0.5))
    moved = doc.cset.constraints[k].goals
    delta = np.array(moved[g].timing) - np.array(heel.goals[g].timing)
    np.testing.assert_allclose(delta, shift, atol=1e-6)
    assert [moved[i] for i in range(len(moved)) if i != g] == [
        heel.goals[i] for i in range(len(heel.goals)) if i != g
    ]
    assert w.undo_stack.count() == 2  # Plant feet, then the retime
    wait_solved(qtbot, w)
    doc.select(constraint=k, goal=g)
    w.menus.delete_action.trigger()
    assert len(doc.cset.constraints[k].goals) == len(heel.goals) - 1
    check_one_row_per_foot_point(w)
    wait_solved(qtbot, w)
    for _ in range(3):
        w.menus.undo_action.trigger()
    assert doc.cset != planted and len(tl.rows) == 1
    wait_solved(qtbot, w)


def test_other_goals_on_a_foot_keep_one_row_each(walk_window, qtbot):
    """A constraint on a foot point with an offset goal among its goals is not a row of
    contacts: one row per goal, as for any constraint."""
    w = walk_window
    open_dialog(w).accept()
    wait_solved(qtbot, w)
    names = [c.name for c in w.doc.cset.constraints]
    k = names.index("left toe")
    toe = w.doc.cset.constraints[k]
    lift = Goal("offset", (0.0, 2.0, 0.0), (1.0, 1.1, 1.2, 1.3))
    changed = replace(toe, goals=(*toe.goals, lift))
    cs = list(w.doc.cset.constraints)
    cs[k] = changed
    w.actions.live(replace(w.doc.cset, constraints=tuple(cs)))  # shown at once, as a drag is
    lanes = lanes_of(w)
    assert len(lanes["left toe"]) == len(changed.goals)
    assert all(len(lanes[n]) == 1 for n in POINTS - {"left toe"})
    w.actions.cancel_live()
    assert all(len(lanes_of(w)[n]) == 1 for n in POINTS)
    wait_solved(qtbot, w)
