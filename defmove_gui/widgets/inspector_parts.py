"""Small pieces the inspector's panels share: a tooltipped button, a tooltipped choice of fixed
texts and an empty-state hint."""

from __future__ import annotations

from collections.abc import Iterable

from PySide6.QtWidgets import QComboBox, QLabel, QPushButton, QWidget

HINT_STYLE = "color: #9aa0aa; padding: 6px 2px;"


def button(text: str, tip: str, parent: QWidget) -> QPushButton:
    b = QPushButton(text, parent)
    b.setToolTip(tip)
    return b


def choice(items: Iterable[str], tip: str, parent: QWidget) -> QComboBox:
    """A combo box offering the texts `items` (in order), its tooltip `tip`."""
    combo = QComboBox(parent)
    combo.addItems(list(items))
    combo.setToolTip(tip)
    return combo


def hint(text: str, parent: QWidget) -> QLabel:
    """A grey, wrapped sentence shown where there is nothing to inspect yet."""
    label = QLabel(text, parent)
    label.setWordWrap(True)
    label.setStyleSheet(HINT_STYLE)
    return label
