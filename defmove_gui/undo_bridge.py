"""The bridge from Qt-free `SetEdit` commands to Qt's `QUndoStack` (menu labels, merging)."""

from __future__ import annotations

import sys

from PySide6.QtGui import QUndoCommand

from defmove_gui.commands import SetEdit


class QtCommand(QUndoCommand):
    """A Qt-free `SetEdit` on the QUndoStack (labels for the menu, merging of repeats)."""

    def __init__(self, command: SetEdit):
        super().__init__(command.label)
        self.command = command

    # An exception escaping these Qt virtuals can take PySide down (seen: a recursion in the
    # undo stack's signals); hand it to the excepthook instead (pytest-qt reports it there).
    def redo(self) -> None:
        try:
            self.command.do()
        except Exception:
            sys.excepthook(*sys.exc_info())

    def undo(self) -> None:
        try:
            self.command.undo()
        except Exception:
            sys.excepthook(*sys.exc_info())

    def id(self) -> int:
        key = self.command.merge_key
        return -1 if key is None else (hash(key) & 0x3FFFFFFF)

    def mergeWith(self, other: QUndoCommand) -> bool:  # noqa: N802 - Qt API
        return isinstance(other, QtCommand) and self.command.merge(other.command)
