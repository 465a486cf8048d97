"""Edit › Plant feet… (issue 11): the thresholds, the live preview of the contacts on the
timeline, OK as one undo step, Cancel, and a clip with no foot."""

from __future__ import annotations

from pathlib import Path

import pytest

from defmove_gui.plant_feet import PlantFeetDialog
from solver.files.bvh import read_bvh, write_bvh
from solver.sets.io import save_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import SHARED_BVH
from tests.gui.conftest import wait_solved

POINTS = {"left heel", "left toe", "right heel", "right toe"}


@pytest.fixture
def walk_window(make_window, tmp_path: Path, qtbot):
    """A window on 60 frames (2 s) of the Bandai walk with a one-constraint set."""
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    clip_path = tmp_path / "walk.bvh"
    write_bvh(clip.with_channels(clip.channels[:60]), clip_path)
    lift = Goal("offset", (0.0, 3.0, 0.0), (0.5, 0.7, 1.2, 1.4))
    set_path = tmp_path / "lift.json"
    save_constraint_set(ConstraintSet((Constraint("hips", "Hips", 1, goals=(lift,)),)), set_path)
    w = make_window()
    assert w.files.load(clip_path, set_path), w.errors_shown
    wait_solved(qtbot, w)
    return w


def open_dialog(w) -> PlantFeetDialog:
    w.menus.plant_feet_action.trigger()
    dialog = w.findChild(PlantFeetDialog)
    assert dialog is not None and dialog.isVisible()
    return dialog


def timeline_names(w) -> set[str]:
    cs = w.doc.cset.constraints
    return {cs[k].name for k, _g in w.timeline.rows}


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
    wait_solved(qtbot, w)
    w.menus.undo_action.trigger()
    assert w.doc.cset == start and len(w.timeline.rows) == 1
    w.menus.redo_action.trigger()
    assert w.doc.cset == planted
    wait_solved(qtbot, w)


def test_cancel_puts_the_set_back(walk_window, qtbot):
    w = walk_window
    start = w.doc.cset
    dialog = open_dialog(w)
    assert w.doc.cset != start
    dialog.reject()
    assert w.doc.cset == start and w.undo_stack.count() == 0
    wait_solved(qtbot, w)


def test_a_clip_without_feet_is_told_and_opens_nothing(make_window, tmp_path: Path, qtbot):
    w = make_window()
    assert w.files.load(SHARED_BVH / "sinusoidal_4joints_60fps.bvh"), w.errors_shown
    wait_solved(qtbot, w)
    told = []
    w.status.tell = lambda message, msecs=5000: told.append(message)
    w.menus.plant_feet_action.trigger()
    assert w.findChild(PlantFeetDialog) is None
    assert told and "l_talocrural" in told[0]
    assert w.undo_stack.count() == 0
