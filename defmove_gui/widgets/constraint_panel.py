"""The Constraints dock: the constraint list (by priority) above the constraint inspector, the
goal inspector and the set's options.

Widgets show the document and write back only through `EditActions` (so every change is one
undoable command); while a part refreshes from the document it blocks its own signals.
"""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker, Qt
from PySide6.QtWidgets import (
    QHBoxLayout,
    QLabel,
    QListWidget,
    QListWidgetItem,
    QScrollArea,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.widgets.constraint_inspector import ConstraintInspector
from defmove_gui.widgets.goal_inspector import GoalInspector
from defmove_gui.widgets.inspector_parts import button, hint
from defmove_gui.widgets.set_options import SetOptions

INDEX_ROLE = Qt.ItemDataRole.UserRole
EMPTY_SET_HINT = (
    "No constraints yet. Select a joint (in the view or the Skeleton tree) and press Add or "
    "Ctrl+K to make it an effector."
)


class ConstraintPanel(QWidget):
    """Constraint list (sorted by priority), constraint and goal inspectors, set options."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        self.actions = actions
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        scroll = QScrollArea(self)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        body = QWidget(scroll)
        self.body = QVBoxLayout(body)
        self.body.setContentsMargins(6, 6, 6, 6)
        scroll.setWidget(body)
        outer.addWidget(scroll)
        self._entries: list[tuple[int, str, str]] = []  # (constraint, label, tip) listed
        self._build_list()
        self.constraint = ConstraintInspector(doc, actions, self)
        self.goals = GoalInspector(doc, actions, self)
        self.set_options = SetOptions(doc, actions, self)
        for part in (self.constraint, self.goals, self.set_options):
            self.body.addWidget(part)
        self.body.addStretch(1)
        doc.subscribe(self._on_doc)
        self.refresh()

    def _build_list(self) -> None:
        self.list = QListWidget(self)
        self.list.setToolTip(
            "Constraints, most important first (P1 wins over P2...). Click one to inspect it."
        )
        self.list.setMinimumHeight(90)
        self.list.setMaximumHeight(130)
        self.list.currentItemChanged.connect(self._list_changed)
        self.body.addWidget(QLabel("<b>Constraints</b>", self))
        self.body.addWidget(self.list)
        self.empty_hint = hint(EMPTY_SET_HINT, self)
        self.body.addWidget(self.empty_hint)
        row = QHBoxLayout()
        self.add_button = button("Add", "Add a constraint on the selected joint (Ctrl+K)", self)
        self.add_button.clicked.connect(self._add_constraint)
        self.dup_button = button("Duplicate", "Copy the selected constraint (Ctrl+D)", self)
        self.dup_button.clicked.connect(
            lambda: self._with_constraint(self.actions.duplicate_constraint)
        )
        self.remove_button = button("Remove", "Delete the selected constraint (Del)", self)
        self.remove_button.clicked.connect(
            lambda: self._with_constraint(self.actions.remove_constraint)
        )
        for b in (self.add_button, self.dup_button, self.remove_button):
            row.addWidget(b)
        self.body.addLayout(row)

    # ------------------------------------------------------------------ refresh
    def _on_doc(self, event: str) -> None:
        if event in ("clip", "set", "selection"):
            self.refresh()

    def refresh(self) -> None:
        doc = self.doc
        names = list(doc.clip.skeleton.names) if doc.clip is not None else []
        cs = doc.cset.constraints
        entries = [
            (
                k,
                f"{cs[k].name} · P{cs[k].priority}",
                f"{cs[k].name}: effector {cs[k].effector}, priority {cs[k].priority}, "
                f"{len(cs[k].goals)} goal(s)",
            )
            for k in sorted(range(len(cs)), key=lambda k: (cs[k].priority, k))
        ]
        with QSignalBlocker(self.list):
            if entries != self._entries:  # else (a goal's value changed) the list stays
                self._entries = entries
                self.list.clear()
                for k, text, tip in entries:
                    item = QListWidgetItem(text)
                    item.setData(INDEX_ROLE, k)
                    item.setToolTip(tip)
                    self.list.addItem(item)
            rows = [k for k, _text, _tip in entries]
            row = rows.index(doc.selection.constraint) if doc.selection.constraint in rows else -1
            if row != self.list.currentRow():
                self.list.setCurrentRow(row)
        self.list.setVisible(bool(cs))
        self.empty_hint.setVisible(not cs)
        selected = doc.constraint() is not None
        self.dup_button.setEnabled(selected)
        self.remove_button.setEnabled(selected)
        self.add_button.setEnabled(doc.selection.joint >= 0)
        self.constraint.refresh(names)
        self.goals.refresh(names)
        self.set_options.refresh()

    # ------------------------------------------------------------------ edits
    def _with_constraint(self, fn) -> None:
        k = self.doc.selection.constraint
        if 0 <= k < len(self.doc.cset.constraints):
            fn(k)

    def _list_changed(self, current: QListWidgetItem | None, _previous) -> None:
        if current is not None:
            self.doc.select(constraint=int(current.data(INDEX_ROLE)))

    def _add_constraint(self) -> None:
        if self.doc.selection.joint >= 0:
            self.actions.add_constraint(self.doc.selection.joint)
