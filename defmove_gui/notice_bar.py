"""A dismissable bar across the top of the 3D view: detection warnings and offers.

Each notice is one row: its text, optional buttons, and × to dismiss it. The newest notice is
on top; the bar hides itself when it has none. It sits in a layout right above the view, as
wide as it (the view is a native GL window: a widget laid over it would be hidden under it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from PySide6.QtWidgets import (
    QFrame,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

STYLES = {
    "warning": "background: rgba(92, 72, 24, 235); color: #f3e3b5;",
    "offer": "background: rgba(30, 62, 104, 235); color: #dde8f7;",
}


@dataclass
class Notice:
    key: str
    text: str
    kind: str
    row: QWidget
    label: QLabel
    buttons: list[QPushButton]


class NoticeBar(QFrame):
    """Notices over the top of the view (see the module docstring); put it in a layout."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setObjectName("notice_bar")
        self._layout = QVBoxLayout(self)
        self._layout.setContentsMargins(0, 0, 0, 0)
        self._layout.setSpacing(1)
        self.notices: list[Notice] = []  # newest first
        self.setVisible(False)

    # ------------------------------------------------------------------ notices
    def add(
        self,
        key: str,
        text: str,
        kind: str = "warning",
        buttons: Sequence[tuple[str, Callable[[], None]]] = (),
        tooltip: str = "",
    ) -> Notice:
        """Show `text` on top (replacing the notice with the same `key`)."""
        self.remove(key)
        row = QFrame(self)
        row.setStyleSheet(f"QFrame {{ {STYLES.get(kind, STYLES['warning'])} }}")
        lay = QHBoxLayout(row)
        lay.setContentsMargins(8, 3, 4, 3)
        label = QLabel(text, row)
        label.setWordWrap(True)
        label.setToolTip(tooltip or text)
        label.setStyleSheet("background: transparent;")
        lay.addWidget(label, 1)
        made = []
        for caption, slot in buttons:
            b = QPushButton(caption, row)
            b.setToolTip(f"{caption}: {tooltip or text}")
            b.clicked.connect(lambda _c=False, slot=slot: slot())
            lay.addWidget(b)
            made.append(b)
        close = QToolButton(row)
        close.setText("×")
        close.setAutoRaise(True)
        close.setToolTip("Dismiss this message")
        close.clicked.connect(lambda _c=False, key=key: self.remove(key))
        lay.addWidget(close)
        notice = Notice(key, text, kind, row, label, made)
        notice.close_button = close  # type: ignore[attr-defined]
        self.notices.insert(0, notice)
        self._layout.insertWidget(0, row)
        self._changed()
        return notice

    def remove(self, key: str) -> None:
        for n in [n for n in self.notices if n.key == key]:
            self.notices.remove(n)
            n.row.setParent(None)
            n.row.deleteLater()
        self._changed()

    def remove_prefix(self, prefix: str) -> None:
        for n in list(self.notices):
            if n.key.startswith(prefix):
                self.remove(n.key)

    def get(self, key: str) -> Notice | None:
        return next((n for n in self.notices if n.key == key), None)

    def texts(self) -> list[str]:
        return [n.text for n in self.notices]

    def _changed(self) -> None:
        self.setVisible(bool(self.notices))
