"""Small pieces the inspector's panels share: their group box (`Inspector`: the fields, or a hint
while there is nothing to inspect), a tooltipped button, a tooltipped choice of fixed texts and an
empty-state hint."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from PySide6.QtWidgets import (
    QComboBox,
    QFormLayout,
    QGroupBox,
    QLabel,
    QPushButton,
    QVBoxLayout,
    QWidget,
)

if TYPE_CHECKING:
    from defmove_gui.actions import EditActions
    from defmove_gui.document import Document

HINT_STYLE = "color: #9aa0aa; padding: 6px 2px;"


class Inspector(QGroupBox):
    """A group box of the inspector (constraint, goals, whole set) showing `doc` and changing it
    only through `actions`: what the subclass puts in `column`, and for one that inspects the
    selection, a hint and the fields it stands in for while nothing is selected
    (`hint_and_fields`)."""

    def __init__(self, title: str, doc: Document, actions: EditActions, parent: QWidget | None):
        super().__init__(title, parent)
        self.doc, self.actions = doc, actions
        self.column = QVBoxLayout(self)

    def hint_and_fields(self, text: str) -> QFormLayout:
        """Add `empty_hint` (saying `text`) and below it `fields`; returns the fields' form. The
        subclass's `refresh` shows one or the other."""
        self.empty_hint = hint(text, self)
        self.column.addWidget(self.empty_hint)
        self.fields = QWidget(self)
        self.column.addWidget(self.fields)
        form = QFormLayout(self.fields)
        form.setContentsMargins(0, 0, 0, 0)
        return form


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
