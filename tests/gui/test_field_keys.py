"""Menu shortcuts from every kind of field, Enter commits and returns to the view, Escape
reverts (issue 8, item 4)."""

from __future__ import annotations

import pytest
from PySide6.QtCore import QEvent, QObject, Qt
from PySide6.QtGui import QKeySequence
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from tests.gui.conftest import wait_solved

Mod = Qt.KeyboardModifier
COMMAND_MODS = Mod.ControlModifier | Mod.AltModifier | Mod.MetaModifier


class ShortcutSpy(QObject):
    """Eats and counts the Shortcut events an action receives (its slot does not run)."""

    def __init__(self):
        super().__init__()
        self.hits: list[str] = []

    def eventFilter(self, obj, ev):  # noqa: N802 - Qt API
        if ev.type() == QEvent.Type.Shortcut:
            self.hits.append(obj.text())
            return True
        return False


def fields(w) -> dict:
    """One field of each kind the window has, with the inspector showing a goal."""
    ci, gi = w.panel.constraint, w.panel.goals
    return {
        "line edit (constraint name)": ci.name_edit,
        "spin box (priority)": ci.priority_spin,
        "number field (offset x)": ci.offset_field.boxes[0],
        "number field (goal timing)": gi.timing_spins[1],
        "combo box (effector)": ci.effector_combo,
        "check box (hold)": ci.hold_check,
        "spin box (frame)": w.timeline.transport.frame_box,
        "skeleton tree": w.tree.tree,
    }


def command_shortcuts(w) -> list[tuple[object, QKeySequence]]:
    """(action, shortcut) for every menu shortcut with Ctrl/Alt/Meta or a function key."""
    out, menus = [], [a.menu() for a in w.menuBar().actions()]
    actions = []
    while menus:
        for a in menus.pop().actions():
            if a.menu() is not None:
                menus.append(a.menu())
            elif not a.isSeparator():
                actions.append(a)
    for action in actions:
        for seq in action.shortcuts():
            combo = seq[0]
            key = combo.key()
            if combo.keyboardModifiers() & COMMAND_MODS or Qt.Key.Key_F1 <= key <= Qt.Key.Key_F35:
                out.append((action, seq))
    return out


def focus(qtbot, w, widget) -> None:
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)
    widget.setFocus(Qt.FocusReason.MouseFocusReason)
    focused = (widget, widget.focusProxy())
    qtbot.waitUntil(lambda: QApplication.focusWidget() in focused, timeout=2000)


def select_goal(qtbot, w) -> None:
    w.doc.select(constraint=0, goal=0)
    QApplication.processEvents()
    assert w.panel.constraint.name_edit.isVisible()
    assert w.panel.goals.timing_spins[1].isVisible()


def test_every_menu_shortcut_fires_from_every_kind_of_field(window, qtbot):
    w = window
    select_goal(qtbot, w)
    # Two edits and one undo: Undo and Redo are both enabled (a disabled action has no shortcut)
    w.actions.set_priority(0, 4)
    w.actions.set_preserve(not w.doc.cset.preserve_joint_angles)
    w.undo_stack.undo()
    assert w.menus.undo_action.isEnabled() and w.menus.redo_action.isEnabled()
    shortcuts = command_shortcuts(w)
    texts = {seq.toString() for _a, seq in shortcuts}
    # the ones the issue names, and the rest of the menus'
    assert {"Ctrl+Z", "Ctrl+Shift+Z", "Ctrl+E", "Ctrl+S", "Ctrl+G", "Ctrl+K", "Ctrl+D"} <= texts
    spy = ShortcutSpy()
    for action, _seq in shortcuts:
        action.installEventFilter(spy)
    missed = []
    for kind, widget in fields(w).items():
        focus(qtbot, w, widget)
        for action, seq in shortcuts:
            spy.hits.clear()
            combo = seq[0]
            QTest.keyClick(QApplication.focusWidget(), combo.key(), combo.keyboardModifiers())
            if spy.hits != [action.text()]:
                missed.append(f"{seq.toString()} ({action.text()}) from the {kind}: {spy.hits}")
    for action, _seq in shortcuts:
        action.removeEventFilter(spy)
    assert not missed, "\n".join(missed)


@pytest.mark.parametrize("which", ["priority", "offset"])
def test_ctrl_z_in_a_number_field_undoes_the_last_edit(window, qtbot, which):
    w = window
    select_goal(qtbot, w)
    before = w.doc.cset
    w.actions.set_priority(0, 7)
    assert w.doc.cset.constraints[0].priority == 7
    ci = w.panel.constraint
    field = ci.priority_spin if which == "priority" else ci.offset_field.boxes[1]
    focus(qtbot, w, field)
    QTest.keyClick(QApplication.focusWidget(), Qt.Key.Key_Z, Mod.ControlModifier)
    assert w.doc.cset == before
    redo = Mod.ControlModifier | Mod.ShiftModifier
    QTest.keyClick(QApplication.focusWidget(), Qt.Key.Key_Z, redo)
    assert w.doc.cset.constraints[0].priority == 7
    wait_solved(qtbot, w)


def type_into(widget, text: str) -> None:
    line = widget.lineEdit() if hasattr(widget, "lineEdit") else widget
    line.selectAll()
    QTest.keyClicks(QApplication.focusWidget(), text)


@pytest.mark.parametrize("kind", ["priority", "timing", "name"])
def test_enter_commits_the_field_and_gives_the_focus_to_the_view(window, qtbot, kind):
    w = window
    select_goal(qtbot, w)
    ci, gi = w.panel.constraint, w.panel.goals
    widget = {"priority": ci.priority_spin, "timing": gi.timing_spins[1], "name": ci.name_edit}[
        kind
    ]
    focus(qtbot, w, widget)
    count = w.undo_stack.count()
    t0, t1, _t2, _t3 = w.doc.cset.constraints[0].goals[0].timing
    text = {"priority": "3", "timing": f"{(t0 + t1) / 2:.3f}", "name": "left hand"}[kind]
    type_into(widget, text)
    assert w.undo_stack.count() == count  # typing alone commits nothing
    QTest.keyClick(QApplication.focusWidget(), Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: w.view.hasFocus(), timeout=2000)
    c = w.doc.cset.constraints[0]
    if kind == "priority":
        assert c.priority == 3
    elif kind == "timing":
        assert c.goals[0].timing[1] == pytest.approx(float(text), abs=1e-3)
    else:
        assert c.name == "left hand"
    assert w.undo_stack.count() == count + 1
    wait_solved(qtbot, w)


@pytest.mark.parametrize("kind", ["priority", "offset", "timing", "name"])
def test_escape_leaves_the_field_without_changing_it(window, qtbot, kind):
    w = window
    select_goal(qtbot, w)
    ci, gi = w.panel.constraint, w.panel.goals
    widget = {
        "priority": ci.priority_spin,
        "offset": ci.offset_field.boxes[0],
        "timing": gi.timing_spins[2],
        "name": ci.name_edit,
    }[kind]
    focus(qtbot, w, widget)
    shown = widget.text()
    before, count = w.doc.cset, w.undo_stack.count()
    type_into(widget, "9" if kind != "name" else "typo")
    assert widget.text() != shown
    QTest.keyClick(QApplication.focusWidget(), Qt.Key.Key_Escape)
    QApplication.processEvents()
    assert w.view.hasFocus()
    assert widget.text() == shown
    assert w.doc.cset == before and w.undo_stack.count() == count


def test_plain_keys_stay_with_a_text_field(window, qtbot):
    """Typing a space or an F in the name field types it (no play, no framing)."""
    w = window
    select_goal(qtbot, w)
    focus(qtbot, w, w.panel.constraint.name_edit)
    w.panel.constraint.name_edit.selectAll()
    QTest.keyClicks(QApplication.focusWidget(), "F 1")
    assert w.panel.constraint.name_edit.text() == "F 1"
    assert not w.timeline.transport.playing
