"""Files through the real window: drop, open, refuse bad files, export, save, prompts, recent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PySide6.QtWidgets import QMessageBox

from solver.binding import bind_constraint_set
from solver.bvh import format_bvh, read_bvh
from solver.constraint_set import load_constraint_set
from solver.edit import edit_clip
from tests.conftest import TEST_DATA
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
    assert w.timeline.frame_box.maximum() == 29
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
    assert not window.open_clip(bad)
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
    assert not window.open_set(bad)
    message = window.errors_shown[-1][1]
    assert str(bad) in message and "timing" in message and "constraints[" in message
    assert unchanged(window, snap)


def test_a_set_naming_joints_the_clip_lacks_is_refused_with_suggestions(window, tmp_path):
    snap = snapshot(window)
    path = tmp_path / "foreign.json"
    path.write_text(
        json.dumps(
            {
                "format": "defmove.constraints",
                "version": 1,
                "constraints": [{"name": "hand", "effector": "rHandd", "priority": 1}],
            }
        )
    )
    load_constraint_set(path)  # the file itself is valid
    assert not window.open_set(path)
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
    w.export_clip(out_clip)
    qtbot.waitUntil(out_clip.exists, timeout=30_000)
    assert w.save_set_to(out_set)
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


def test_the_title_and_the_unsaved_prompt(window, monkeypatch, clip_path, set_path):
    w = window
    assert "*" not in w.windowTitle() and not w.dirty
    w.actions.set_priority(0, 7)
    assert w.windowTitle().startswith("short_dance.bvh — arm_edit.json*")
    asked = []

    def answer(choice):
        def ask(doing):
            asked.append(doing)
            return choice

        return ask

    monkeypatch.setattr(w, "ask_unsaved", answer(Button.Cancel))
    assert not w.open_clip(clip_path)
    assert not w.close() and w.isVisible()
    assert asked == ["opening another clip", "closing"]
    assert w.doc.cset.constraints[0].priority == 7  # nothing was lost
    # Save writes the set to its file and goes on
    monkeypatch.setattr(w, "ask_unsaved", answer(Button.Save))
    assert w.open_clip(clip_path)
    assert load_constraint_set(set_path).constraints[0].priority == 7
    assert w.doc.cset.constraints == () and not w.dirty
    # Discard goes on without saving
    w.actions.add_constraint(3)
    assert w.dirty
    monkeypatch.setattr(w, "ask_unsaved", answer(Button.Discard))
    assert w.open_clip(clip_path)
    assert w.doc.cset.constraints == () and not w.dirty
    # nothing to lose: no question at all
    monkeypatch.setattr(w, "ask_unsaved", lambda doing: asked.append(doing) or Button.Cancel)
    n = len(asked)
    assert w.open_clip(clip_path) and len(asked) == n


def test_recent_files_are_remembered(window, settings, clip_path, set_path):
    recent = settings.recent_files()
    assert recent[:2] == [str(set_path), str(clip_path)]
    assert [a.toolTip() for a in window.recent_menu.actions()][:2] == recent[:2]


def test_the_panel_layout_is_remembered(make_window, settings):
    w = make_window()
    w.tree_dock.hide()
    w.close()
    again = make_window()
    assert again.tree_dock.isHidden() and not again.panel_dock.isHidden()
    again.reset_layout_action.trigger()
    assert not again.tree_dock.isHidden()


def test_unsaved_edits_are_autosaved_and_offered_back(
    make_window, qtbot, clip_path, set_path, settings, monkeypatch
):
    from defmove_gui import autosave

    first = make_window()
    assert first.load(clip_path, set_path)
    first.actions.set_priority(1, 1)
    edited = first.doc.cset
    qtbot.waitUntil(
        lambda: autosave.read_autosave(settings.autosave_dir(), str(clip_path)) is not None,
        timeout=5000,
    )  # written a moment after the edit
    # as if the editor had crashed: a second editor opens the same clip
    second = make_window()
    offered = []
    monkeypatch.setattr(second, "ask_restore", lambda saved: offered.append(saved) or True)
    assert second.load(clip_path, set_path)
    assert len(offered) == 1 and offered[0].set_path == str(set_path)
    assert second.doc.cset == edited and second.dirty
    second.undo_action.trigger()  # the restore is one undoable step back to the file
    assert second.doc.cset == load_constraint_set(set_path)
    # saving drops the autosave: nothing is offered any more
    second.redo_action.trigger()
    assert second.save_set()
    assert autosave.read_autosave(settings.autosave_dir(), str(clip_path)) is None
