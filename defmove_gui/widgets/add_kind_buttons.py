"""The row of "add a constraint of this kind" buttons at the top of the constraint inspector:
point, orientation, aim on the selected joint, and the centre of mass (issue 10)."""

from __future__ import annotations

from PySide6.QtWidgets import QHBoxLayout, QPushButton, QWidget

from defmove_gui.actions import EditActions
from defmove_gui.commands import CONSTRAINT_KINDS
from defmove_gui.document import Document
from defmove_gui.widgets.add_constraint_menu import kind_tip

SHORT = {"point": "+ Point", "orientation": "+ Orient", "aim": "+ Aim", "centre of mass": "+ CoM"}


class AddKindButtons(QWidget):
    """One button per constraint kind; the joint kinds act on the selected joint."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc, self.actions = doc, actions
        row = QHBoxLayout(self)
        row.setContentsMargins(0, 0, 0, 0)
        row.setSpacing(3)
        self.buttons: dict[str, QPushButton] = {}
        for kind in CONSTRAINT_KINDS:
            b = QPushButton(SHORT[kind], self)
            b.setToolTip(kind_tip(kind))
            b.clicked.connect(lambda _checked=False, k=kind: self.add(k))
            row.addWidget(b)
            self.buttons[kind] = b

    def refresh(self) -> None:
        has_clip = self.doc.clip is not None
        joint = self.doc.selection.joint >= 0
        for kind, b in self.buttons.items():
            b.setEnabled(has_clip and (joint or kind == "centre of mass"))

    def add(self, kind: str) -> int:
        """Add a constraint of `kind` (on the selected joint); its index, or -1 if refused."""
        if self.doc.clip is None:
            return -1
        j = self.doc.selection.joint
        if j < 0 and kind != "centre of mass":
            return -1
        return self.actions.add_kind_constraint(j, kind)
