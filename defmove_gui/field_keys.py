"""Keys in the window's fields: menu shortcuts always work, Enter commits, Escape reverts.

Qt lets a focused text field claim a key before the window's shortcuts see it (the
"ShortcutOverride" event): a line edit or spin box claims Ctrl+Z (its own undo), Ctrl+Shift+Z,
Ctrl+E / Ctrl+K / Ctrl+D (emacs-style editing on X11) and every printable key. So with the
cursor in a number field, Ctrl+Z undid the field's typing instead of the last edit, and Ctrl+E
did nothing. `FieldKeys` is an event filter on the widget that has the focus:

- a key combination with Ctrl, Alt or Meta (or a function key) that is a shortcut of one of the
  window's actions goes to that action, whatever has the focus;
- plain keys (letters, digits, Space, arrows, Home/End, Delete, Backspace) stay with a text
  field while the animator types in it (they are its editing keys); everywhere else they reach
  the window's shortcuts as before;
- Enter / Return in a field commits it (the field's own handling) and gives the focus back to
  the 3D view, so the next F, Space or arrow acts on the view and the timeline;
- Escape in a field puts back the value it showed when the focus came in, without committing
  anything, and gives the focus back to the view.
"""

from __future__ import annotations

from PySide6.QtCore import QEvent, QObject, Qt, QTimer
from PySide6.QtGui import QKeyEvent, QKeySequence
from PySide6.QtWidgets import (
    QAbstractSpinBox,
    QApplication,
    QCheckBox,
    QComboBox,
    QLineEdit,
    QWidget,
)

Mod = Qt.KeyboardModifier
_COMMAND_MODS = Mod.ControlModifier | Mod.AltModifier | Mod.MetaModifier
_ENTER = (Qt.Key.Key_Return, Qt.Key.Key_Enter)


def is_field(w: QObject | None) -> bool:
    """A widget the animator types or picks a value in (the kinds `FieldKeys` looks after)."""
    return isinstance(w, QLineEdit | QAbstractSpinBox | QComboBox | QCheckBox)


def _field_of(w: QObject | None) -> QWidget | None:
    """The field `w` is or belongs to (a spin box's or an editable combo's line edit)."""
    while w is not None:
        if isinstance(w, QAbstractSpinBox | QComboBox):
            return w  # type: ignore[return-value]
        if isinstance(w, QLineEdit | QCheckBox) and not isinstance(
            w.parent(), QAbstractSpinBox | QComboBox
        ):
            return w  # type: ignore[return-value]
        w = w.parent()
    return None


def commit_typed_field() -> None:
    """Commit what the animator typed into the focused field but has not entered yet: the
    fields commit when they lose focus (editingFinished), which a save, an export or the unsaved
    check would otherwise come before."""
    field = _field_of(QApplication.focusWidget())
    if isinstance(field, QLineEdit | QAbstractSpinBox | QComboBox):
        field.clearFocus()  # a spin box or an editable combo commits its own line edit


def key_sequence(ev: QKeyEvent) -> QKeySequence:
    """The key combination of `ev` (the keypad flag dropped, as Qt's shortcut map does)."""
    mods = ev.modifiers() & ~Mod.KeypadModifier
    return QKeySequence(ev.keyCombination().key().value | mods.value)


class FieldKeys(QObject):
    """The filter described in the module docstring, for the fields of `window`; `view` is
    where Enter and Escape send the focus."""

    def __init__(self, window: QWidget, view: QWidget):
        super().__init__(window)
        self.window, self.view = window, view
        self._shown: dict[int, object] = {}  # id(field) -> value when the focus came in
        app = QApplication.instance()
        app.focusChanged.connect(self._focus_changed)  # type: ignore[union-attr]

    # ------------------------------------------------------------------ which shortcuts
    def window_shortcuts(self) -> set[str]:
        """Every shortcut of the window's actions (portable text, e.g. "Ctrl+Z")."""
        out: set[str] = set()
        for action in self.window.findChildren(QObject):
            shortcuts = getattr(action, "shortcuts", None)
            if shortcuts is None or not hasattr(action, "trigger"):
                continue
            for seq in shortcuts():
                if not seq.isEmpty():
                    out.add(seq.toString(QKeySequence.SequenceFormat.PortableText))
        return out

    def is_command_key(self, ev: QKeyEvent) -> bool:
        """A Ctrl/Alt/Meta combination or function key that is one of the window's shortcuts."""
        key = ev.key()
        commandish = bool(ev.modifiers() & _COMMAND_MODS) or Qt.Key.Key_F1 <= key <= Qt.Key.Key_F35
        if not commandish:
            return False
        text = key_sequence(ev).toString(QKeySequence.SequenceFormat.PortableText)
        return text in self.window_shortcuts()

    # ------------------------------------------------------------------ focus
    def _focus_changed(self, _old: QWidget | None, new: QWidget | None) -> None:
        field = _field_of(new)
        if field is None or field.window() is not self.window:
            return
        new.installEventFilter(self)  # type: ignore[union-attr] # once: Qt ignores repeats
        if field is not new:
            field.installEventFilter(self)
        self._shown[id(field)] = _value_of(field)

    # ------------------------------------------------------------------ events
    def eventFilter(self, obj: QObject, ev: QEvent) -> bool:  # noqa: N802 - Qt API
        t = ev.type()
        if t not in (QEvent.Type.ShortcutOverride, QEvent.Type.KeyPress):
            return False
        field = _field_of(obj)
        if field is None:
            return False
        assert isinstance(ev, QKeyEvent)
        if t == QEvent.Type.ShortcutOverride:
            if ev.key() == Qt.Key.Key_Escape and not ev.modifiers():
                ev.accept()  # the field's Escape (revert), not the window's (cancel a drag)
                return True
            if self.is_command_key(ev):
                ev.ignore()  # not the field's: the window's shortcut map takes it
                return True
            return False
        if ev.key() == Qt.Key.Key_Escape and not ev.modifiers():
            self.revert(field)
            return True
        if ev.key() in _ENTER and not (ev.modifiers() & _COMMAND_MODS):
            if isinstance(field, QComboBox) and field.view().isVisible():
                return False  # Enter picks in the open list
            # the field commits on its own Enter first, then the view takes the focus
            QTimer.singleShot(0, self.to_view)
            return False
        return False

    def revert(self, field: QWidget) -> None:
        """Show the value the field had when the focus came in (no signal), then leave it."""
        value = self._shown.get(id(field))
        if value is not None:
            _set_value_quietly(field, value)
        self.to_view()

    def to_view(self) -> None:
        self.view.setFocus(Qt.FocusReason.ShortcutFocusReason)


def _value_of(field: QWidget) -> object:
    if isinstance(field, QAbstractSpinBox | QLineEdit):
        return field.text()
    if isinstance(field, QComboBox):
        return field.currentIndex()
    if isinstance(field, QCheckBox):
        return None  # a tick is committed at once: nothing to put back
    return None


def _set_value_quietly(field: QWidget, value: object) -> None:
    """Put the text back; a spin box re-reads its value from the text it shows, so the commit
    its focus-out makes is of the value it had (which the model already holds: no edit)."""
    if isinstance(field, QAbstractSpinBox):
        line = field.lineEdit()
        line.setText(str(value))
        if field.keyboardTracking():
            field.interpretText()
    elif isinstance(field, QLineEdit):
        field.setText(str(value))
        field.setModified(False)
