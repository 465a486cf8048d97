"""Error messages to the animator, one box at a time.

A new message replaces the box's text (the newest on top); the earlier ones still unread are
listed under it, newest first, so nothing is lost and no boxes pile up on top of each other.
The box is not modal: the window stays usable.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QMessageBox, QWidget

MAX_EARLIER = 5


class MessageBox:
    """The window's one error box (see the module docstring)."""

    def __init__(self, parent: QWidget):
        self.parent = parent
        self.box: QMessageBox | None = None
        self.unread: list[tuple[str, str]] = []  # newest first, the one shown included

    def show(self, title: str, message: str) -> QMessageBox:
        box = self.box
        if box is None or not box.isVisible():
            self.unread = []
            if box is None:
                box = QMessageBox(
                    QMessageBox.Icon.Warning, title, message, QMessageBox.StandardButton.Ok,
                    self.parent,
                )  # fmt: skip
                box.setModal(False)
                box.setWindowModality(Qt.WindowModality.NonModal)
                box.finished.connect(self._closed)
                self.box = box
        self.unread.insert(0, (title, message))
        box.setWindowTitle(title)
        box.setText(message)
        earlier = self.unread[1 : 1 + MAX_EARLIER]
        more = len(self.unread) - 1 - len(earlier)
        lines = [f"• {t}: {m}" for t, m in earlier] + ([f"… and {more} more"] if more else [])
        box.setInformativeText(("Earlier:\n" + "\n".join(lines)) if lines else "")
        box.show()
        box.raise_()
        return box

    def _closed(self, *_args) -> None:
        self.unread = []
