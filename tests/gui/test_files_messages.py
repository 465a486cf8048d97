"""Files and messages (issue 8, item 7): one error box at a time with the newest on top, Save
and Export dialogs starting in a folder one can write to, Quick start as a dialog that Close and
Escape close."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QDialog, QMessageBox

from defmove_gui import file_actions


def visible_boxes(w) -> list[QMessageBox]:
    return [b for b in w.findChildren(QMessageBox) if b.isVisible()]


def test_one_error_box_newest_on_top(window, qtbot):
    w = window
    w.show_error("Cannot open file", "a.bvh: line 3: bad OFFSET")
    w.show_error("Cannot open constraint set", "b.json: constraints[0]: missing name")
    w.show_error("Cannot export the clip", "c.bvh: disk full")
    boxes = visible_boxes(w)
    assert len(boxes) == 1
    box = boxes[0]
    assert box.windowTitle() == "Cannot export the clip" and box.text() == "c.bvh: disk full"
    earlier = box.informativeText()
    assert earlier.index("b.json") < earlier.index("a.bvh")  # newest first
    assert len(w.errors_shown) == 3
    box.button(QMessageBox.StandardButton.Ok).click()
    qtbot.waitUntil(lambda: not visible_boxes(w), timeout=2000)
    w.show_error("Cannot save", "d.json: read-only")
    (box,) = visible_boxes(w)
    assert box.text() == "d.json: read-only" and box.informativeText() == ""  # read ones gone


def test_quick_start_is_a_dialog_closed_by_escape_and_close(window, qtbot):
    w = window
    w.menus.quick_start_action.trigger()
    page = w.quick_start_page
    assert isinstance(page, QDialog) and page.isVisible() and not page.isModal()
    assert page.close_button.text().replace("&", "") == "Close"
    page.activateWindow()
    QTest.keyClick(page, Qt.Key.Key_Escape)
    qtbot.waitUntil(lambda: not page.isVisible(), timeout=2000)
    w.menus.quick_start_action.trigger()
    again = w.quick_start_page
    assert again.isVisible()
    again.close_button.click()
    qtbot.waitUntil(lambda: not again.isVisible(), timeout=2000)


def test_save_and_export_start_in_a_writable_folder(window, monkeypatch, tmp_path):
    w = window
    clip_folder = str(Path(w.doc.clip_path).parent)
    docs = tmp_path / "Documents"
    docs.mkdir()
    # The clip's folder is read-only (tests run as root, so say so rather than chmod).
    real = file_actions.writable_folder
    monkeypatch.setattr(
        file_actions, "writable_folder", lambda p: str(p) != clip_folder and real(p)
    )
    monkeypatch.setattr(file_actions, "documents_folder", lambda: str(docs))
    asked = []

    def dialog(answer):
        def get(_parent, _title, start, _filter, **_options):
            asked.append(start)
            return (answer, "")

        return get

    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", dialog(""))
    w.doc.set_paths(set_path=str(Path(clip_folder) / "arm_edit.json"))  # a set in that folder
    w.files.save_set_as()
    w.files.export_clip_dialog()
    assert asked == [str(docs / "short_dance.defmove.json"), str(docs / "short_dance_edited.bvh")]
    # After a save elsewhere, both start there (the last folder used).
    out = tmp_path / "work"
    out.mkdir()
    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", dialog(str(out / "mine.json")))
    assert w.files.save_set_as()
    asked.clear()
    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", dialog(""))
    w.files.save_set_as()  # the set's own file now: a writable folder
    w.files.export_clip_dialog()
    assert asked == [str(out / "mine.json"), str(out / "short_dance_edited.bvh")]
    assert w.settings.last_folder("set") == str(out)


def test_a_missing_last_folder_falls_back_to_documents(window, monkeypatch, tmp_path):
    docs = tmp_path / "Docs"
    docs.mkdir()
    monkeypatch.setattr(file_actions, "documents_folder", lambda: str(docs))
    window.settings.set_last_folder("export", str(tmp_path / "gone"))
    assert window.files.save_start("_edited.bvh") == str(docs / "short_dance_edited.bvh")
