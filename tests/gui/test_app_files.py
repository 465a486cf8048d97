"""Files through the real window: drop, open, refuse bad files, export, save, prompts, recent."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtWidgets import QMessageBox

from solver.files.bvh import format_bvh, read_bvh
from solver.ik.edit import edit_clip
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set
from tests.conftest import TEST_DATA, write_set_document
from tests.gui.conftest import drop_files, short_dance, wait_solved

Button = QMessageBox.StandardButton


def snapshot(w):
    d = w.doc
    return (d.clip, d.cset, d.revision, d.clip_path, d.set_path, d.edited_channels.copy())


def unchanged(w, snap) -> bool:
    clip, cset, revision, clip_path, set_path, channels = snap
    d = w.doc
    return (
        d.clip is clip
        and d.cset is cset
        and d.revision == revision
        and d.clip_path == clip_path
        and d.set_path == set_path
        and np.array_equal(d.edited_channels, channels)
    )


def test_dropping_a_bvh_opens_it_and_a_json_loads_the_set(
    make_window, qtbot, tmp_path, clip_path, set_path
):
    w = make_window()
    longer = short_dance(tmp_path / "other dance.bvh", first=100, count=30)
    assert drop_files(w, [longer])
    assert w.doc.n_frames == 30 and w.doc.clip_path == str(longer)
    assert w.doc.cset.constraints == ()
    assert "other dance.bvh" in w.windowTitle()
    assert w.timeline.transport.frame_box.maximum() == 29
    # a set and a clip dropped together: the clip first, then the set onto it
    assert drop_files(w, [set_path, clip_path])
    assert w.doc.clip_path == str(clip_path) and w.doc.set_path == str(set_path)
    assert [c.name for c in w.doc.cset.constraints] == ["right elbow", "right wrist"]
    assert w.panel.list.count() == 2 and len(w.timeline.rows) == 2
    assert "arm_edit.json" in w.windowTitle() and "*" not in w.windowTitle()
    wait_solved(qtbot, w)
    assert w.errors_shown == []


def test_a_drop_of_something_else_is_refused(make_window, tmp_path):
    w = make_window()
    other = tmp_path / "notes.txt"
    other.write_text("hello")
    assert not drop_files(w, [other])


def test_a_malformed_bvh_is_shown_with_its_line_and_nothing_changes(window):
    snap = snapshot(window)
    bad = TEST_DATA / "bad_short_row.bvh"
    assert not window.files.open_clip(bad)
    assert len(window.errors_shown) == 1
    _title, message = window.errors_shown[0]
    assert str(bad) in message and "line" in message
    assert unchanged(window, snap)
    assert window.undo_stack.count() == 0


def test_binary_garbage_is_refused_too(window):
    snap = snapshot(window)
    assert drop_files(window, [TEST_DATA / "bad_binary.bvh"])
    assert len(window.errors_shown) == 1
    assert str(TEST_DATA / "bad_binary.bvh") in window.errors_shown[0][1]
    assert unchanged(window, snap)


def test_a_malformed_set_names_its_json_path_and_nothing_changes(window):
    snap = snapshot(window)
    bad = TEST_DATA / "sets" / "invalid_timing_order.json"
    assert not window.files.open_set(bad)
    message = window.errors_shown[-1][1]
    assert str(bad) in message and "timing" in message and "constraints[" in message
    assert unchanged(window, snap)


def test_a_set_naming_joints_the_clip_lacks_is_refused_with_suggestions(window, tmp_path):
    snap = snapshot(window)
    path = write_set_document(
        tmp_path / "foreign.json",
        constraints=[{"name": "hand", "effector": "rHandd", "priority": 1}],
    )
    load_constraint_set(path)  # the file itself is valid
    assert not window.files.open_set(path)
    message = window.errors_shown[-1][1]
    assert str(path) in message and "constraints[0].effector" in message and "'rHand'" in message
    assert unchanged(window, snap)


def test_export_the_clip_and_the_set_and_defmove_apply_reproduces_the_clip(
    window, qtbot, tmp_path, clip_path
):
    w = window
    # an edit of our own first, so the exported set is the editor's, not the input file
    w.actions.set_priority(1, 1)  # the wrist joins the elbow's level
    out_clip, out_set = tmp_path / "edited.bvh", tmp_path / "edited.json"
    w.files.export_clip(out_clip)
    qtbot.waitUntil(out_clip.exists, timeout=30_000)
    assert w.files.save_set_to(out_set)
    assert "*" not in w.windowTitle()
    exported = read_bvh(out_clip)
    assert exported.n_frames == w.doc.n_frames
    assert exported.skeleton.names == w.doc.clip.skeleton.names
    np.testing.assert_allclose(exported.channels, w.doc.edited_channels, atol=1e-4)
    assert not np.allclose(exported.channels, w.doc.clip.channels)  # the edit is in it
    cset = load_constraint_set(out_set)
    assert cset == w.doc.cset
    # `defmove apply` semantics: the same functions on the files give the same file
    original = read_bvh(clip_path)
    result = edit_clip(original, bind_constraint_set(cset, original))
    assert format_bvh(result.clip) == Path(out_clip).read_text()


def answers(asked: list[str], choice):
    """An `ask_unsaved` that records what it was asked and answers `choice`."""

    def ask(doing):
        asked.append(doing)
        return choice

    return ask


def test_the_title_and_the_unsaved_prompt(window, monkeypatch, clip_path, set_path):
    w = window
    other = TEST_DATA / "chain3.bvh"  # a clip the arm set does not fit
    assert "*" not in w.windowTitle() and not w.dirty
    w.actions.set_priority(0, 7)
    assert w.windowTitle().startswith("short_dance.bvh — arm_edit.json*")
    asked: list[str] = []
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Cancel))
    assert not w.files.open_clip(other)
    assert not w.close() and w.isVisible()
    assert asked == ["opening another clip", "closing"]
    assert w.doc.cset.constraints[0].priority == 7  # nothing was lost
    assert w.doc.clip_path == str(clip_path)
    # Save writes the set to its file and goes on
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Save))
    assert w.files.open_clip(other)
    assert load_constraint_set(set_path).constraints[0].priority == 7
    assert w.doc.cset.constraints == () and not w.dirty
    # Discard goes on without saving
    assert w.files.load(clip_path, set_path)
    w.actions.add_constraint(3)
    assert w.dirty
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Discard))
    assert w.files.open_clip(other)
    assert w.doc.cset.constraints == () and not w.dirty
    assert len(load_constraint_set(set_path).constraints) == 2
    # nothing to lose: no question at all
    n = len(asked)
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Cancel))
    assert w.files.open_clip(clip_path) and len(asked) == n


def test_a_new_clip_keeps_the_set_when_its_joints_resolve_else_starts_empty(
    window, monkeypatch, tmp_path, set_path, qtbot
):
    w = window
    asked: list[str] = []
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Cancel))
    w.actions.set_priority(0, 4)  # an unsaved edit
    edited = w.doc.cset
    # another cut of the dance has every joint the set names: the set stays, still unsaved
    longer = short_dance(tmp_path / "later.bvh", first=300, count=36)
    assert drop_files(w, [longer])
    assert w.doc.clip_path == str(longer) and w.doc.n_frames == 36
    assert w.doc.cset == edited and w.doc.set_path == str(set_path)
    assert asked == []  # nothing was about to be lost
    assert w.dirty and w.windowTitle() == "later.bvh — arm_edit.json* — DefMove"
    assert "Kept the constraint set" in w.statusBar().currentMessage()
    assert len(w.timeline.rows) == 2 and w.panel.list.count() == 2
    wait_solved(qtbot, w)
    # a clip without those joints: ask first (Cancel keeps everything) ...
    chain = TEST_DATA / "chain3.bvh"
    assert not w.files.open_clip(chain)
    assert asked == ["opening another clip"] and w.doc.clip_path == str(longer)
    # ... then, discarding, start empty and say why
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Discard))
    assert w.files.open_clip(chain)
    assert w.doc.clip_path == str(chain) and w.doc.cset.constraints == ()
    assert w.doc.set_path is None and not w.dirty
    message = w.statusBar().currentMessage()
    assert "empty constraint set" in message and "chain3.bvh" in message
    assert w.errors_shown == []


def test_recent_files_are_remembered(window, settings, clip_path, set_path):
    recent = settings.recent_files()
    assert recent[:2] == [str(set_path), str(clip_path)]
    assert [a.toolTip() for a in window.files.recent_menu.actions()][:2] == recent[:2]


def test_the_panel_layout_is_remembered(make_window, settings):
    w = make_window()
    w.tree_dock.hide()
    w.close()
    again = make_window()
    assert again.tree_dock.isHidden() and not again.panel_dock.isHidden()
    again.menus.reset_layout_action.trigger()
    assert not again.tree_dock.isHidden()


def test_unsaved_edits_are_autosaved_and_offered_back(
    make_window, qtbot, clip_path, set_path, settings, monkeypatch
):
    from defmove_gui import autosave

    first = make_window()
    assert first.files.load(clip_path, set_path)
    first.actions.set_priority(1, 1)
    edited = first.doc.cset
    qtbot.waitUntil(
        lambda: autosave.read_autosave(settings.autosave_dir(), str(clip_path)) is not None,
        timeout=5000,
    )  # written a moment after the edit
    # as if the editor had crashed: a second editor opens the same clip
    second = make_window()
    offered = []
    monkeypatch.setattr(second.files, "ask_restore", lambda saved: offered.append(saved) or True)
    assert second.files.load(clip_path, set_path)
    assert len(offered) == 1 and offered[0].set_path == str(set_path)
    assert second.doc.cset == edited and second.dirty
    second.menus.undo_action.trigger()  # the restore is one undoable step back to the file
    assert second.doc.cset == load_constraint_set(set_path)
    # saving drops the autosave: nothing is offered any more
    second.menus.redo_action.trigger()
    assert second.files.save_set()
    assert autosave.read_autosave(settings.autosave_dir(), str(clip_path)) is None


# ------------------------------------------------------------------ nothing lost (a review's finds)
def test_export_over_the_open_clip_or_set_is_refused(window, clip_path, set_path):
    w = window
    before = clip_path.read_bytes(), set_path.read_bytes()
    for target in (clip_path, set_path):
        w.files.export_clip(target)
        title, message = w.errors_shown[-1]
        assert title == "Cannot export the clip" and "would overwrite the input" in message
    assert not w.files.save_set_to(clip_path)  # a set saved over the clip it edits
    assert "would overwrite the input" in w.errors_shown[-1][1]
    assert (clip_path.read_bytes(), set_path.read_bytes()) == before


@pytest.fixture
def bundle(tmp_path, monkeypatch):
    """A writable install's resources folder: a copy of the demo's clip and set that the editor
    takes for its bundled resources (so a test of the old code never writes into the real
    ones), and a documents folder of the user's."""
    from defmove_gui import file_actions
    from defmove_resources import resource_path

    folder = tmp_path / "site-packages" / "defmove_resources"
    folder.mkdir(parents=True)
    for name in ("demo_dance.bvh", "demo_constraints.json"):
        shutil.copy(resource_path(name), folder / name)
    monkeypatch.setattr(file_actions, "resource_path", lambda name: folder / name)
    docs = tmp_path / "Documents"
    docs.mkdir()
    monkeypatch.setattr(file_actions, "documents_folder", lambda: str(docs))
    return folder


def _demo_edited(make_window, bundle):
    """A window on the (copied) bundled demo with an unsaved edit."""
    w = make_window()
    assert w.files.load(bundle / "demo_dance.bvh", bundle / "demo_constraints.json"), w.errors_shown
    w.actions.set_priority(3, 4)  # the left wrist, P3 in the demo
    assert w.dirty
    return w


def _save_dialog_answering(monkeypatch, answer):
    """Stand in for the save dialog: records where it started, answers `answer(start)`."""
    from defmove_gui import file_actions

    started = []

    def dialog(_parent, _title, start, *_a, **_k):
        started.append(start)
        return answer(start), ""

    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", dialog)
    return started


def test_ctrl_s_on_the_bundled_demo_saves_a_new_file_of_the_users(
    make_window, monkeypatch, bundle, tmp_path
):
    w = _demo_edited(make_window, bundle)
    demo_set = bundle / "demo_constraints.json"
    before = demo_set.read_bytes()
    started = _save_dialog_answering(monkeypatch, lambda start: start)  # Save, as proposed
    assert w.files.save_set()  # Ctrl+S: the demo's set has no file of the user's yet
    proposed = tmp_path / "Documents" / "demo_dance.defmove.json"
    assert started == [str(proposed)]
    assert demo_set.read_bytes() == before
    assert load_constraint_set(proposed) == w.doc.cset and not w.dirty
    assert w.doc.set_path == str(proposed)


def test_the_bundled_resources_are_never_written_to(make_window, monkeypatch, bundle):
    w = _demo_edited(make_window, bundle)
    demo_set = bundle / "demo_constraints.json"
    before = demo_set.read_bytes()
    for typed in (demo_set, bundle / "mine.defmove.json"):  # over the demo's set, or beside it
        _save_dialog_answering(monkeypatch, lambda _start, typed=typed: str(typed))
        assert not w.files.save_set()
        title, message = w.errors_shown[-1]
        assert title == "Cannot save the constraint set"
        assert f"{typed}: is inside DefMove's bundled resources" in message
    for out in (bundle / "demo_dance_edited.bvh", bundle / "demo_dance_edited.glb"):
        w.files.export_clip(out)
        title, message = w.errors_shown[-1]
        assert title == "Cannot export the clip" and "bundled resources" in message
    assert demo_set.read_bytes() == before
    assert sorted(f.name for f in bundle.iterdir()) == ["demo_constraints.json", "demo_dance.bvh"]
    assert w.dirty and w.doc.set_path == str(demo_set)


def test_a_last_folder_in_the_bundled_resources_is_not_proposed(
    make_window, monkeypatch, bundle, tmp_path
):
    w = _demo_edited(make_window, bundle)
    for kind in ("set", "export"):  # as an older version could leave them
        w.settings.set_last_folder(kind, str(bundle))
    docs = tmp_path / "Documents"
    assert w.files.save_start(".defmove.json") == str(docs / "demo_dance.defmove.json")
    assert w.files.save_start("_edited.bvh") == str(docs / "demo_dance_edited.bvh")


def _type_into(qtbot, w, field, text: str) -> None:
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QApplication

    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)
    field.setFocus(Qt.FocusReason.MouseFocusReason)
    inner = field.lineEdit() if hasattr(field, "lineEdit") else field
    qtbot.waitUntil(lambda: QApplication.focusWidget() in (field, inner), timeout=3000)
    inner.selectAll()
    QTest.keyClicks(inner, text)


def test_a_typed_name_not_yet_entered_is_in_what_ctrl_s_saves(window, qtbot, set_path):
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    w = window
    w.doc.select(constraint=0, goal=0)
    field = w.panel.constraint.name_edit
    _type_into(qtbot, w, field, "left hand")
    QTest.keyClick(field, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    assert load_constraint_set(set_path).constraints[0].name == "left hand"
    assert "*" not in w.windowTitle()


@pytest.mark.parametrize(("field", "text"), [("name_edit", "left hand"), ("priority_spin", "5")])
def test_closing_with_a_typed_value_not_yet_entered_asks_first(
    window, qtbot, monkeypatch, field, text
):
    w = window
    w.doc.select(constraint=0, goal=0)
    _type_into(qtbot, w, getattr(w.panel.constraint, field), text)
    asked: list[str] = []
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Cancel))
    assert not w.close() and w.isVisible()
    assert asked == ["closing"]
    first = w.doc.cset.constraints[0]
    assert (first.name, first.priority) == (
        ("left hand", 1) if field == "name_edit" else ("right elbow", 5)
    )
    assert w.dirty


def test_a_name_typed_without_its_extension_asks_before_replacing_that_file(
    window, monkeypatch, qtbot, tmp_path, set_path
):
    from defmove_gui import file_actions

    w = window
    keep_set, keep_clip = tmp_path / "keep.defmove.json", tmp_path / "keep.bvh"
    for f in (keep_set, keep_clip):
        f.write_text("precious\n")
    typed = str(tmp_path / "keep")  # no file has this name: the dialog itself asked nothing
    monkeypatch.setattr(
        file_actions.QFileDialog,
        "getSaveFileName",
        lambda *_a, **_k: (typed, "BVH motion (*.bvh)"),
    )
    asked, reply = [], [Button.No]
    monkeypatch.setattr(
        file_actions.QMessageBox,
        "question",
        lambda _w, _t, text, *_a: asked.append(text) or reply[0],
    )
    w.actions.set_priority(0, 7)
    assert not w.files.save_set_as()
    w.files.export_clip_dialog()
    wait_solved(qtbot, w)
    assert [a.split(" already exists")[0] for a in asked] == ["keep.defmove.json", "keep.bvh"]
    assert keep_set.read_text() == keep_clip.read_text() == "precious\n"
    assert w.dirty and w.doc.set_path == str(set_path)
    reply[0] = Button.Yes  # replacing it, as the dialog's own question allows
    assert w.files.save_set_as()
    assert load_constraint_set(keep_set) == w.doc.cset and not w.dirty
    w.files.export_clip_dialog()
    qtbot.waitUntil(lambda: keep_clip.read_text().startswith("HIERARCHY"), timeout=30_000)


# ------------------------------------------------------------------ exports waiting for the solver
def _held_solving(w, qtbot, solver_spy, then=None):
    """Make an edit whose re-solve waits on the returned event (each solve call running `then(n)`
    after it), once the solving thread is held there."""
    gate = threading.Event()

    def hold(n):
        gate.wait(20)
        if then is not None:
            then(n)

    solver_spy.hooks["solve"] = hold
    w.actions.set_priority(1, 1)
    qtbot.waitUntil(lambda: bool(solver_spy.of("solve")), timeout=10_000)
    return gate


def test_a_waiting_export_is_cancelled_by_opening_another_clip(window, qtbot, tmp_path, solver_spy):
    w = window
    gate = _held_solving(w, qtbot, solver_spy)
    out = tmp_path / "export.bvh"
    w.files.export_clip(out)
    assert w.statusBar().currentMessage() == f"Will export to {out} when solving finishes"
    other = short_dance(tmp_path / "other.bvh", first=400, count=20)  # the set fits: kept
    assert w.files.open_clip(other)
    message = w.statusBar().currentMessage()
    assert (
        "Kept the constraint set" in message
        and f"Export to {out} cancelled: it was asked on the previous clip" in message
    )
    gate.set()
    wait_solved(qtbot, w)
    assert not out.exists() and w.errors_shown == []


def test_two_exports_asked_while_solving_are_both_written(window, qtbot, tmp_path, solver_spy):
    w = window
    gate = _held_solving(w, qtbot, solver_spy)
    first, second = tmp_path / "a.bvh", tmp_path / "b.glb"
    w.files.export_clip(first)
    w.files.export_clip(second)
    message = w.statusBar().currentMessage()
    assert (
        message == f"Will export to {second} (and to {first}, asked before) when solving finishes"
    )
    gate.set()
    wait_solved(qtbot, w)
    np.testing.assert_allclose(read_bvh(first).channels, w.doc.edited_channels, atol=1e-4)
    assert second.stat().st_size > 0
    assert w.statusBar().currentMessage() == f"Exported 48 frames to {first} and {second}"


def test_a_solver_failure_cancels_the_waiting_export_and_says_so(
    window, qtbot, tmp_path, solver_spy
):
    def fail_first(n):
        if n == 1:
            raise RuntimeError("simulated solver failure")

    w = window
    gate = _held_solving(w, qtbot, solver_spy, then=fail_first)
    out = tmp_path / "export.bvh"
    w.files.export_clip(out)
    gate.set()
    qtbot.waitUntil(lambda: bool(w.errors_shown), timeout=10_000)
    assert [t for t, _m in w.errors_shown] == ["The solver failed", "The clip was not exported"]
    message = w.errors_shown[-1][1]
    assert str(out) in message and "simulated solver failure" in message
    w.actions.set_priority(0, 3)  # a later edit solves fine: the export is not written with it
    wait_solved(qtbot, w)
    assert not out.exists()


def test_reopening_the_set_and_saving_in_the_question_shows_what_was_saved(
    window, monkeypatch, set_path
):
    w = window
    w.actions.set_priority(0, 7)
    asked: list[str] = []
    monkeypatch.setattr(w.files, "ask_unsaved", answers(asked, Button.Save))
    assert w.files.open_set(set_path)  # the same file again, edits unsaved: Save
    assert asked == ["loading another constraint set"]
    assert load_constraint_set(set_path).constraints[0].priority == 7
    assert w.doc.cset == load_constraint_set(set_path) and not w.dirty
    assert w.panel.constraint.priority_spin.value() == 7
    # a bad set is still refused before any question
    w.actions.set_priority(0, 3)
    assert not w.files.open_set(TEST_DATA / "sets" / "invalid_timing_order.json")
    assert len(asked) == 1 and w.dirty


def _edit_until_autosaved(w, qtbot, folder, clip_path):
    """An unsaved edit of `w`'s set (constraint 0 to priority 7), once its crash copy for
    `clip_path` is written in `folder`; returns the edited set."""
    from defmove_gui import autosave

    w.actions.set_priority(0, 7)
    qtbot.waitUntil(lambda: autosave.read_autosave(folder, str(clip_path)) is not None)
    return w.doc.cset


def test_the_autosave_moves_with_a_kept_set_and_is_not_offered_once_saved(
    make_window, qtbot, tmp_path, clip_path, set_path, settings, monkeypatch
):
    from defmove_gui import autosave

    folder = settings.autosave_dir()
    w = make_window()
    assert w.files.load(clip_path, set_path)
    _edit_until_autosaved(w, qtbot, folder, clip_path)
    later = short_dance(tmp_path / "later.bvh", first=300, count=36)
    assert w.files.open_clip(later)  # the set fits: kept, still unsaved
    moved = autosave.read_autosave(folder, str(later))  # at once, not a moment later
    assert moved is not None and moved.cset == w.doc.cset
    assert autosave.read_autosave(folder, str(clip_path)) is None
    w.actions.set_priority(0, 8)
    assert w.files.save_set()
    w.close()
    again = make_window()
    offered = []
    monkeypatch.setattr(again.files, "ask_restore", lambda saved: offered.append(saved) or True)
    assert again.files.load(clip_path, set_path)
    assert offered == [] and again.doc.cset.constraints[0].priority == 8


def test_an_autosave_whose_edits_its_set_file_holds_is_dropped_not_offered(
    make_window, clip_path, set_path, settings, monkeypatch
):
    from defmove_gui import autosave

    # left behind (by an older DefMove) after its edits were saved to the set file
    folder = settings.autosave_dir()
    autosave.write_autosave(folder, str(clip_path), str(set_path), load_constraint_set(set_path))
    w = make_window()
    offered = []
    monkeypatch.setattr(w.files, "ask_restore", lambda saved: offered.append(saved) or True)
    assert w.files.load(clip_path)  # the clip alone: the autosave is not the set now open
    assert offered == [] and w.doc.cset.constraints == ()
    assert autosave.read_autosave(folder, str(clip_path)) is None


def test_export_named_as_the_open_clip_is_refused_without_asking_to_replace_it(
    window, monkeypatch, clip_path
):
    from defmove_gui import file_actions

    w = window
    before = clip_path.read_bytes()
    typed = str(clip_path.with_suffix(""))  # the clip's stem: the filter adds .bvh
    monkeypatch.setattr(
        file_actions.QFileDialog,
        "getSaveFileName",
        lambda *_a, **_k: (typed, "BVH motion (*.bvh)"),
    )
    asked = []
    monkeypatch.setattr(
        file_actions.QMessageBox, "question", lambda _w, _t, text, *_a: asked.append(text)
    )
    w.files.export_clip_dialog()
    assert asked == []
    assert len(w.errors_shown) == 1
    title, message = w.errors_shown[0]
    assert title == "Cannot export the clip" and "would overwrite the input" in message
    assert clip_path.read_bytes() == before


class RealSaveDialog:
    """While in a `with`: answers the real (Qt's own) save dialog as an animator does, typing
    the full path `typed` and pressing Save; then answers each question box that comes up, in
    turn, from `replies`, recording its text in `asked` (Qt's own "replace?" and ours alike)."""

    def __init__(self, typed, replies=()):
        from PySide6.QtCore import QTimer

        self.typed, self.replies, self.asked = str(typed), list(replies), []
        self.timer = QTimer()
        self.timer.setInterval(50)
        self.timer.timeout.connect(self._tick)
        self._typed_in = False

    def __enter__(self) -> RealSaveDialog:
        self.timer.start()
        return self

    def __exit__(self, *_exc) -> None:
        self.timer.stop()

    def _tick(self) -> None:
        from PySide6.QtCore import QTimer
        from PySide6.QtWidgets import QApplication, QFileDialog, QLineEdit

        modal = QApplication.activeModalWidget()
        if isinstance(modal, QMessageBox) and modal.isVisible():
            self.asked.append(modal.text())
            reply = self.replies.pop(0) if self.replies else Button.No
            modal.button(reply).click()
        elif isinstance(modal, QFileDialog) and modal.isVisible() and not self._typed_in:
            self._typed_in = True
            modal.findChild(QLineEdit, "fileNameEdit").setText(self.typed)
            # Save, where Qt asks "replace?" unless told not to: from a timer of its own, since
            # this one does not fire again (for that question) while its call has not returned
            QTimer.singleShot(0, modal.accept)


def test_export_typed_as_the_open_clips_file_is_refused_before_any_replace_question(
    window, qtbot, tmp_path, clip_path
):
    w = window
    before = clip_path.read_bytes()
    with RealSaveDialog(clip_path, [Button.Yes]) as dialog:  # Yes: to go as far as it goes
        w.files.export_clip_dialog()
    assert dialog.asked == []  # refused first, with nothing asked (Qt asked "replace?" here)
    title, message = w.errors_shown[-1]
    assert title == "Cannot export the clip" and "would overwrite the input" in message
    assert clip_path.read_bytes() == before
    keep = tmp_path / "keep.bvh"  # any other file: asked about once, before it is replaced
    keep.write_text("precious\n")
    with RealSaveDialog(keep, [Button.No]) as dialog:
        w.files.export_clip_dialog()
    assert len(dialog.asked) == 1 and "keep.bvh already exists" in dialog.asked[0]
    assert keep.read_text() == "precious\n"
    with RealSaveDialog(keep, [Button.Yes]) as dialog:
        w.files.export_clip_dialog()
    assert len(dialog.asked) == 1
    qtbot.waitUntil(lambda: keep.read_text().startswith("HIERARCHY"), timeout=30_000)


def test_save_as_typed_as_the_bundled_set_is_refused_before_any_replace_question(
    make_window, bundle
):
    w = _demo_edited(make_window, bundle)
    demo_set = bundle / "demo_constraints.json"
    before = demo_set.read_bytes()
    with RealSaveDialog(demo_set, [Button.Yes]) as dialog:
        assert not w.files.save_set_as()
    assert dialog.asked == []
    title, message = w.errors_shown[-1]
    assert title == "Cannot save the constraint set" and "bundled resources" in message
    assert demo_set.read_bytes() == before and w.dirty


def test_discarding_for_a_set_that_then_cannot_be_read_keeps_the_crash_copy(
    window, qtbot, monkeypatch, clip_path, set_path, settings
):
    from defmove_gui import autosave

    w = window
    folder = settings.autosave_dir()
    edited = _edit_until_autosaved(w, qtbot, folder, clip_path)

    def discard_as_the_file_changes(_doing):
        set_path.write_text("{ not json")  # changed on disk between the two reads
        return Button.Discard

    monkeypatch.setattr(w.files, "ask_unsaved", discard_as_the_file_changes)
    assert not w.files.open_set(set_path)
    assert w.errors_shown[-1][0] == "Cannot open constraint set"
    assert w.doc.cset == edited and w.dirty
    kept = autosave.read_autosave(folder, str(clip_path))
    assert kept is not None and kept.cset == edited


def test_the_autosave_left_on_the_clip_before_stays_until_the_kept_sets_copy_is_written(
    window, qtbot, monkeypatch, tmp_path, clip_path, settings
):
    from defmove_gui import autosave

    w = window
    folder = settings.autosave_dir()
    edited = _edit_until_autosaved(w, qtbot, folder, clip_path)
    real_write, disk_full = autosave.write_autosave, [True]

    def write(*args):
        if disk_full[0]:
            raise OSError(28, "No space left on device")
        return real_write(*args)

    monkeypatch.setattr(autosave, "write_autosave", write)
    later = short_dance(tmp_path / "later.bvh", first=300, count=36)
    assert w.files.open_clip(later)  # the set fits: kept, unsaved; its copy cannot be written
    assert w.dirty and autosave.read_autosave(folder, str(later)) is None
    left = autosave.read_autosave(folder, str(clip_path))
    assert left is not None and left.cset == edited  # a crash now loses nothing
    disk_full[0] = False
    w.files.autosave_now()  # the next autosave works: the copy moves
    moved = autosave.read_autosave(folder, str(later))
    assert moved is not None and moved.cset == edited
    assert autosave.read_autosave(folder, str(clip_path)) is None


def _typed_name_kept_by(qtbot, w, reload) -> None:
    """Type a name into the inspector without entering it, `reload` the document (the set
    kept), then check the name is in the set, unsaved."""
    w.doc.select(constraint=0, goal=0)
    _type_into(qtbot, w, w.panel.constraint.name_edit, "left hand")
    assert reload()
    assert [c.name for c in w.doc.cset.constraints] == ["left hand", "right wrist"]
    assert w.dirty and "*" in w.windowTitle()
    assert w.panel.constraint.name_edit.text() == "left hand"


def test_a_typed_value_not_yet_entered_stays_in_a_set_kept_onto_another_clip(
    window, qtbot, tmp_path
):
    later = short_dance(tmp_path / "later.bvh", first=300, count=36)
    _typed_name_kept_by(qtbot, window, lambda: window.files.open_clip(later))


def test_a_typed_value_not_yet_entered_stays_when_the_clip_is_shown_in_other_units(window, qtbot):
    _typed_name_kept_by(qtbot, window, lambda: window.orientation.set_units("mm"))


# ------------------------------------------------------------------ closing while an export waits
def _close_while_exporting(
    w, qtbot, tmp_path, solver_spy, answer, then=None, unsaved=Button.Discard
):
    """Hold the solver, ask an export, then close the window answering `answer(gate)` to the
    waiting-export question (and `unsaved` to the unsaved edit's, asked next); returns (close
    accepted, the export's file, the questions asked)."""
    gate = _held_solving(w, qtbot, solver_spy, then=then)
    out = tmp_path / "export.bvh"
    w.files.export_clip(out)
    asked = []
    w.files.ask_waiting_exports = lambda paths: asked.append(paths) or answer(gate)
    w.files.ask_unsaved = answers(asked, unsaved)
    closed = w.close()
    gate.set()
    return closed, out, asked


def test_closing_while_an_export_waits_asks_and_cancel_keeps_window_and_export(
    window, qtbot, tmp_path, solver_spy
):
    w = window
    closed, out, asked = _close_while_exporting(
        w, qtbot, tmp_path, solver_spy, lambda _gate: Button.Cancel
    )
    assert not closed and w.isVisible() and asked == [[str(out)]]  # the edit: not asked yet
    wait_solved(qtbot, w)
    np.testing.assert_allclose(read_bvh(out).channels, w.doc.edited_channels, atol=1e-4)
    assert w.isVisible()


def test_export_then_close_writes_the_export_and_then_closes(window, qtbot, tmp_path, solver_spy):
    w = window
    closed, out, asked = _close_while_exporting(
        w, qtbot, tmp_path, solver_spy, lambda _gate: Button.Save
    )
    assert not closed
    message = w.statusBar().currentMessage()
    assert message == f"Closing once solving finishes and the clip is exported to {out}"
    qtbot.waitUntil(lambda: not w.isVisible(), timeout=30_000)
    assert asked == [[str(out)], "closing"]  # then the unsaved edit, as any close
    np.testing.assert_allclose(read_bvh(out).channels, w.doc.edited_channels, atol=1e-4)
    assert w.errors_shown == []


@pytest.mark.parametrize("change", ["edit", "undo"])
def test_an_edit_after_export_then_close_keeps_the_window_open_and_still_exports(
    window, qtbot, tmp_path, solver_spy, change
):
    w = window
    closed, out, _asked = _close_while_exporting(
        w, qtbot, tmp_path, solver_spy, lambda _gate: Button.Save
    )
    assert not closed
    if change == "edit":
        w.actions.set_priority(0, 3)
    else:
        w.menus.undo_action.trigger()  # the edit the export was waiting for
    name = str(out)
    assert w.statusBar().currentMessage() == (
        f"Not closing, as you edited since: will export to {name} when solving finishes"
    )
    wait_solved(qtbot, w)
    qtbot.waitUntil(out.exists, timeout=10_000)
    qtbot.wait(100)  # a close would be on its way (the next pass of the event loop)
    assert w.isVisible()
    np.testing.assert_allclose(read_bvh(out).channels, w.doc.edited_channels, atol=1e-4)
    first, second = w.doc.cset.constraints
    assert (first.priority, second.priority) == ((3, 1) if change == "edit" else (1, 2))
    assert w.errors_shown == []


def test_a_value_typed_before_closing_is_in_the_export_and_the_window_still_closes(
    window, qtbot, tmp_path, solver_spy, clip_path
):
    w = window
    gate = _held_solving(w, qtbot, solver_spy)
    out = tmp_path / "export.bvh"
    w.files.export_clip(out)
    w.doc.select(constraint=0, goal=0)
    _type_into(qtbot, w, w.panel.constraint.priority_spin, "5")  # not entered yet
    asked = []
    w.files.ask_waiting_exports = lambda paths: asked.append(paths) or Button.Save
    w.files.ask_unsaved = answers(asked, Button.Discard)
    assert not w.close()
    gate.set()
    qtbot.waitUntil(lambda: not w.isVisible(), timeout=30_000)  # not an edit made after
    assert asked == [[str(out)], "closing"]
    assert w.doc.cset.constraints[0].priority == 5
    original = read_bvh(clip_path)
    expected = edit_clip(original, bind_constraint_set(w.doc.cset, original)).clip.channels
    np.testing.assert_allclose(read_bvh(out).channels, expected, atol=1e-4)


def test_export_then_close_closes_at_once_when_written_while_asking(
    window, qtbot, tmp_path, solver_spy
):
    def solved_meanwhile(gate):
        gate.set()
        qtbot.waitUntil(lambda: out.exists(), timeout=30_000)
        return Button.Save

    w = window
    out = tmp_path / "export.bvh"
    closed, _out, asked = _close_while_exporting(w, qtbot, tmp_path, solver_spy, solved_meanwhile)
    assert closed and not w.isVisible() and asked == [[str(out)], "closing"]


def test_export_then_close_closes_when_written_while_asking_whatever_else_was_told(
    window, qtbot, tmp_path, solver_spy
):
    def solved_meanwhile(gate):
        gate.set()
        qtbot.waitUntil(lambda: out.exists(), timeout=30_000)
        # a message of the solver's own, not about the export (as the warm-up's can come)
        w.solver.failed.emit("Preparing the solver failed (simulated); it compiles on first use.")
        return Button.Save

    w = window
    out = tmp_path / "export.bvh"
    closed, _out, _asked = _close_while_exporting(w, qtbot, tmp_path, solver_spy, solved_meanwhile)
    assert [t for t, _m in w.errors_shown] == ["The solver failed"]
    assert closed and not w.isVisible()


def test_export_then_close_stays_open_when_the_export_fails_while_asking(
    window, qtbot, tmp_path, solver_spy, monkeypatch
):
    from defmove_gui import file_actions

    def disk_full(*_args):
        raise OSError(28, "No space left on device", str(out))

    def solved_meanwhile(gate):
        gate.set()
        qtbot.waitUntil(lambda: bool(w.errors_shown), timeout=30_000)
        return Button.Save

    w = window
    out = tmp_path / "export.bvh"
    monkeypatch.setattr(file_actions, "write_clip", disk_full)
    closed, _out, asked = _close_while_exporting(w, qtbot, tmp_path, solver_spy, solved_meanwhile)
    assert w.errors_shown == [("Cannot export the clip", f"{out}: No space left on device")]
    assert not closed and w.isVisible() and asked == [[str(out)]]
    qtbot.wait(100)
    assert w.isVisible()


def test_close_without_exporting_closes_and_writes_nothing(
    window, qtbot, tmp_path, solver_spy, settings
):
    def release(gate):
        gate.set()  # the solving thread can finish: the close waits for it
        return Button.Discard

    w = window
    closed, out, asked = _close_while_exporting(w, qtbot, tmp_path, solver_spy, release)
    assert asked == [[str(out)], "closing"]
    assert closed and not w.isVisible()
    assert settings.geometry() is not None  # the close went through: the layout was kept
    w.solver.idle.emit()  # the solver says it caught up: a waiting export would be written now
    assert not out.exists()


def test_close_without_exporting_then_cancel_keeps_the_export(window, qtbot, tmp_path, solver_spy):
    # "Close without exporting", then Cancel at the unsaved edit's question: the window stays,
    # and so does the export asked for (it was dropped at the first answer).
    w = window
    closed, out, asked = _close_while_exporting(
        w, qtbot, tmp_path, solver_spy, lambda _gate: Button.Discard, unsaved=Button.Cancel
    )
    assert asked == [[str(out)], "closing"]
    assert not closed and w.isVisible()
    wait_solved(qtbot, w)
    qtbot.waitUntil(out.exists, timeout=10_000)
    np.testing.assert_allclose(read_bvh(out).channels, w.doc.edited_channels, atol=1e-4)


def _solved_during_the_unsaved_question(w, qtbot, tmp_path, solver_spy, unsaved):
    """Hold the solver, ask an export, close answering "Close without exporting", and let the
    solve finish while the unsaved edit's question is open (its modal event loop runs), that
    question answered `unsaved`; returns (close accepted, the export's file, questions asked)."""
    gate = _held_solving(w, qtbot, solver_spy)
    out = tmp_path / "export.bvh"
    w.files.export_clip(out)
    asked = []
    w.files.ask_waiting_exports = lambda paths: asked.append(paths) or Button.Discard

    def ask_unsaved(doing):
        asked.append(doing)
        gate.set()
        wait_solved(qtbot, w)
        qtbot.wait(200)  # the solver's idle signal delivered while the question is open
        return unsaved

    w.files.ask_unsaved = ask_unsaved
    return w.close(), out, asked


def test_close_without_exporting_writes_nothing_while_the_next_question_is_open(
    window, qtbot, tmp_path, solver_spy
):
    # The export set aside at "Close without exporting" is not written when the solve ends
    # while the unsaved edit's question is open (it was, once the exports were kept there).
    closed, out, asked = _solved_during_the_unsaved_question(
        window, qtbot, tmp_path, solver_spy, Button.Discard
    )
    assert asked == [[str(out)], "closing"]
    assert closed and not out.exists()


def test_close_without_exporting_then_cancel_writes_the_export_solved_meanwhile(
    window, qtbot, tmp_path, solver_spy
):
    w = window
    closed, out, asked = _solved_during_the_unsaved_question(
        w, qtbot, tmp_path, solver_spy, Button.Cancel
    )
    assert asked == [[str(out)], "closing"]
    assert not closed and w.isVisible()
    qtbot.waitUntil(out.exists, timeout=10_000)
    np.testing.assert_allclose(read_bvh(out).channels, w.doc.edited_channels, atol=1e-4)


def test_export_then_close_stays_open_when_solving_fails(window, qtbot, tmp_path, solver_spy):
    def fail_first(n):
        if n == 1:
            raise RuntimeError("simulated solver failure")

    w = window
    closed, out, _asked = _close_while_exporting(
        w, qtbot, tmp_path, solver_spy, lambda _gate: Button.Save, then=fail_first
    )
    qtbot.waitUntil(lambda: len(w.errors_shown) == 2, timeout=10_000)
    assert w.errors_shown[-1][0] == "The clip was not exported"
    assert not closed and w.isVisible() and not out.exists()
    # Export again, as the message says: solved and written, and the window stays (a close
    # still asked for would happen here, once the solver is idle)
    w.files.export_clip(out)
    wait_solved(qtbot, w)
    qtbot.waitUntil(out.exists, timeout=10_000)
    qtbot.wait(100)  # a close would be on its way (the next pass of the event loop)
    assert w.isVisible()
    w.actions.set_priority(0, 3)  # an edit, solved: still open
    wait_solved(qtbot, w)
    qtbot.wait(100)
    assert w.isVisible() and len(w.errors_shown) == 2


def test_the_waiting_export_question_offers_export_then_close(window, qtbot):
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    seen = []

    def answer_cancel():
        box = QApplication.activeModalWidget()
        if not isinstance(box, QMessageBox):
            QTimer.singleShot(50, answer_cancel)
            return
        seen.extend(b.text() for b in box.buttons())
        box.button(Button.Cancel).click()

    QTimer.singleShot(0, answer_cancel)
    assert window.files.ask_waiting_exports(["a.bvh"]) == Button.Cancel
    assert {"Export, then close", "Close without exporting"} <= set(seen)
