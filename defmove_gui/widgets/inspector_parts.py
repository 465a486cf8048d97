"""Small pieces the inspector's panels share: a tooltipped button and an empty-state hint."""

from __future__ import annotations

from PySide6.QtWidgets import QLabel, QPushButton, QWidget

HINT_STYLE = "color: #9aa0aa; padding: 6px 2px;"


def button(text: str, tip: str, parent: QWidget) -> QPushButton:
    b = QPushButton(text, parent)
    b.setToolTip(tip)
    return b


def hint(text: str, parent: QWidget) -> QLabel:
    """A grey, wrapped sentence shown where there is nothing to inspect yet."""
    label = QLabel(text, parent)
    label.setWordWrap(True)
    label.setStyleSheet(HINT_STYLE)
    return label
