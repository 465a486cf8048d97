"""The inspector of the selected constraint: name, effector, offset, priority, recruited joints,
point / line / plane, hold when inactive. Writes back only through `EditActions`."""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QSpinBox,
    QWidget,
)

from defmove_gui.actions import EditActions
from defmove_gui.commands import CONSTRAINT_KINDS, constraint_kind
from defmove_gui.document import Document
from defmove_gui.first_edit import goals_framed_in_own_chain
from defmove_gui.widgets.add_kind_buttons import AddKindButtons
from defmove_gui.widgets.inspector_parts import Inspector, choice, hint
from defmove_gui.widgets.vector_field import VectorField
from solver.names.limbs import limb_recruit
from solver.sets.model import Constraint

CONSTRAIN_MODES = ("point", "line", "plane")
EMPTY_HINT = (
    "No constraint selected. Pick one in the list or click an effector ring in the view; "
    "to add one, select a joint and press Ctrl+K."
)


class ConstraintInspector(Inspector):
    """Fields of `doc`'s selected constraint (a hint instead when none is selected)."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        super().__init__("Constraint", doc, actions, parent)
        self.add_buttons = AddKindButtons(doc, actions, self)  # v2: add any kind
        self.column.addWidget(self.add_buttons)
        form = self.hint_and_fields(EMPTY_HINT)
        self.name_edit = QLineEdit(self)
        self.name_edit.setToolTip("A name for this constraint, unique in the set")
        self.name_edit.editingFinished.connect(self._name_edited)
        form.addRow("name", self.name_edit)
        self.kind_combo = choice(
            CONSTRAINT_KINDS,
            "point: move the joint to positions (or keep it on a line or plane); orientation: "
            "turn the joint; aim: point one of its axes at a target; centre of mass: the whole "
            "body's balance point. Goals the new kind cannot take are dropped (undo brings "
            "them back)",
            self,
        )
        self.kind_combo.activated.connect(self._kind_edited)
        form.addRow("kind", self.kind_combo)
        self.effector_combo = QComboBox(self)
        self.effector_combo.setToolTip("The joint this constraint moves (the effector)")
        self.effector_combo.activated.connect(self._effector_edited)
        form.addRow("effector", self.effector_combo)
        self.whole_body = hint("the whole body's centre of mass (no joint, no offset)", self)
        form.addRow("effector", self.whole_body)
        self.offset_field = VectorField(
            "Point on the effector, in the joint's own axes (e.g. a fingertip beyond the wrist)"
        )
        self.offset_field.valueEdited.connect(
            lambda v: self._set("Offset", merge=True, offset=tuple(v))
        )
        form.addRow("offset", self.offset_field)
        self.priority_spin = QSpinBox(self)
        self.priority_spin.setRange(1, 1_000_000)
        self.priority_spin.setKeyboardTracking(False)
        self.priority_spin.setPrefix("P")
        self.priority_spin.setToolTip(
            "Priority: 1 is the most important. A lower priority gives way where both cannot "
            "be met; equal numbers share a level."
        )
        self.priority_spin.valueChanged.connect(
            lambda p: self._with_constraint(lambda k: self.actions.set_priority(k, p))
        )
        form.addRow("priority", self.priority_spin)
        recruit_row = QHBoxLayout()
        self.recruit_combo = choice(
            ["up to the root", "N nearest joints", "ticked joints"],
            "Which joints may move to reach the goal: the whole chain up to the root (hips "
            "included), the N joints nearest the effector, or the joints ticked in the "
            "skeleton tree",
            self,
        )
        self.recruit_combo.activated.connect(self._recruit_edited)
        self.recruit_spin = QSpinBox(self)
        self.recruit_spin.setRange(1, 999)
        self.recruit_spin.setKeyboardTracking(False)
        self.recruit_spin.setToolTip("How many joints above the effector may move")
        self.recruit_spin.valueChanged.connect(self._recruit_edited)
        recruit_row.addWidget(self.recruit_combo, 1)
        recruit_row.addWidget(self.recruit_spin)
        form.addRow("recruit", recruit_row)
        self.recruit_note = hint("", self)
        self.recruit_note.setToolTip(
            "The joints this constraint may move. A new constraint moves its own limb: an arm "
            "up to the clavicle, a leg up to the hip, the spine and the head from the root"
        )
        form.addRow("", self.recruit_note)
        self.frame_warning = QLabel("", self)
        self.frame_warning.setObjectName("frame_warning")
        self.frame_warning.setWordWrap(True)
        self.frame_warning.setStyleSheet("color: #f0b94a;")
        self.frame_warning.setToolTip(
            "A goal measured in a joint that this constraint itself moves chases its own tail: "
            "the body spins to reach it (a known cause of pops). Give it the world frame or a "
            "joint outside the recruited chain"
        )
        self.frame_warning.setVisible(False)
        form.addRow("", self.frame_warning)
        self.constrain_combo = choice(
            CONSTRAIN_MODES,
            "point: reach the goal exactly; line: stay on the line through the goal along the "
            "direction; plane: only the height along the direction (normal) counts",
            self,
        )
        self.constrain_combo.activated.connect(self._constrain_edited)
        form.addRow("constrain", self.constrain_combo)
        self.direction_field = VectorField(
            "Direction of the line, or normal of the plane (world axes)"
        )
        self.direction_field.valueEdited.connect(self._constrain_edited)
        form.addRow("direction", self.direction_field)
        self.aim_field = VectorField(
            "The joint's own axis that points at the target (e.g. the head's forward axis), in "
            "the joint's axes; its length does not matter"
        )
        self.aim_field.valueEdited.connect(self._aim_edited)
        form.addRow("aim axis", self.aim_field)
        self.orientation_note = hint("the joint's whole turn (three angles) is constrained", self)
        form.addRow("constrain", self.orientation_note)
        self._form = form
        self.hold_check = QCheckBox("hold the original path when no goal is on", self)
        self.hold_check.setToolTip(
            "On: between goals the effector follows its original motion. Off: it is left free "
            "there."
        )
        self.hold_check.toggled.connect(
            lambda on: self._set("Hold when inactive", hold_when_inactive=bool(on))
        )
        form.addRow("", self.hold_check)

    # ------------------------------------------------------------------ refresh
    def refresh(self, names: list[str]) -> None:
        """Show the selected constraint; `names` are the clip's joints (the effector choices)."""
        self.add_buttons.refresh()
        if self.effector_combo.count() != len(names):
            with QSignalBlocker(self.effector_combo):
                self.effector_combo.clear()
                self.effector_combo.addItems(names)
        c = self.doc.constraint()
        self.empty_hint.setVisible(c is None)
        self.fields.setVisible(c is not None)
        if c is not None:
            self._show(c)

    def _show(self, c: Constraint) -> None:
        bc = self.doc.bound.constraints[self.doc.selection.constraint]  # type: ignore[union-attr]
        with QSignalBlocker(self.name_edit):
            self.name_edit.setText(c.name)
        with QSignalBlocker(self.effector_combo):
            self.effector_combo.setCurrentIndex(bc.effector)
        self.offset_field.set_value(c.offset)
        with QSignalBlocker(self.priority_spin):
            self.priority_spin.setValue(c.priority)
        with QSignalBlocker(self.recruit_combo), QSignalBlocker(self.recruit_spin):
            if c.recruit == "root":
                self.recruit_combo.setCurrentIndex(0)
            elif isinstance(c.recruit, int):
                self.recruit_combo.setCurrentIndex(1)
                self.recruit_spin.setValue(c.recruit)
            else:
                self.recruit_combo.setCurrentIndex(2)
            self.recruit_spin.setEnabled(self.recruit_combo.currentIndex() == 1)
        self._show_recruited(bc)
        kind = constraint_kind(c)
        with QSignalBlocker(self.kind_combo):
            self.kind_combo.setCurrentIndex(CONSTRAINT_KINDS.index(kind))
        self._show_kind_rows(kind)
        if c.constrain in CONSTRAIN_MODES:
            with QSignalBlocker(self.constrain_combo):
                self.constrain_combo.setCurrentIndex(CONSTRAIN_MODES.index(c.constrain))
        self.direction_field.setEnabled(c.constrain in ("line", "plane"))
        if c.constrain == "aim":
            self.aim_field.set_value(c.direction or (0.0, 0.0, 1.0))
        else:
            self.direction_field.set_value(c.direction or (0.0, 1.0, 0.0))
        with QSignalBlocker(self.hold_check):
            self.hold_check.setChecked(c.hold_when_inactive)

    def _show_kind_rows(self, kind: str) -> None:
        """The rows a kind has: no effector joint nor offset for the centre of mass, no offset
        nor point / line / plane for an orientation, the aim axis for an aim."""
        form = self._form
        com, orientation, aim = kind == "centre of mass", kind == "orientation", kind == "aim"
        form.setRowVisible(self.effector_combo, not com)
        form.setRowVisible(self.whole_body, com)
        form.setRowVisible(self.offset_field, not (com or orientation))
        form.setRowVisible(self.constrain_combo, not (orientation or aim))
        form.setRowVisible(self.direction_field, not (orientation or aim))
        form.setRowVisible(self.aim_field, aim)
        form.setRowVisible(self.orientation_note, orientation)

    def _show_recruited(self, bc) -> None:
        """Which joints move (and which limb a default recruit means); goals framed in them."""
        skel = self.doc.clip.skeleton  # type: ignore[union-attr]
        names = [skel.names[j] for j in sorted(bc.recruit_joints, reverse=True)]
        shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
        limb = limb_recruit(skel, bc.effector)
        c = self.doc.constraint()
        default = c is not None and c.recruit == limb.recruit
        note = f"moves {shown}" if names else "moves no joint"
        self.recruit_note.setText(note + (f" — {limb.description}" if default else ""))
        framed = goals_framed_in_own_chain(self.doc, self.doc.selection.constraint)
        self.frame_warning.setVisible(bool(framed))
        self.frame_warning.setText(
            "⚠ "
            + "; ".join(f"goal {g + 1} is measured in {j}" for g, j in framed)
            + ", a joint this constraint moves: the body can spin to chase it (pops). Use the "
            "world frame or a joint outside the chain."
            if framed
            else ""
        )

    # ------------------------------------------------------------------ edits
    def _with_constraint(self, fn) -> None:
        k = self.doc.selection.constraint
        if 0 <= k < len(self.doc.cset.constraints):
            fn(k)

    def _set(self, label: str, merge: bool = False, **changes) -> None:
        self._with_constraint(
            lambda k: self.actions.set_constraint(k, label, merge=merge, **changes)
        )

    def _name_edited(self) -> None:
        name = self.name_edit.text().strip()
        c = self.doc.constraint()
        if c is None or not name or name == c.name:
            return
        if any(o.name == name for o in self.doc.cset.constraints):
            self.name_edit.setText(c.name)
            return
        self._set("Rename", name=name)

    def _effector_edited(self, index: int) -> None:
        names = self.doc.clip.skeleton.names  # type: ignore[union-attr]
        self._set("Effector", effector=names[index])

    def _recruit_edited(self, *_args) -> None:
        mode = self.recruit_combo.currentIndex()
        self.recruit_spin.setEnabled(mode == 1)
        if mode == 0:
            recruit = "root"
        elif mode == 1:
            recruit = int(self.recruit_spin.value())
        else:
            bc = self.doc.bound.constraints[self.doc.selection.constraint]  # type: ignore[union-attr]
            names = self.doc.clip.skeleton.names  # type: ignore[union-attr]
            recruit = tuple(names[j] for j in bc.recruit_joints) or (names[bc.effector],)
        self._with_constraint(lambda k: self.actions.set_recruit(k, recruit))

    def _kind_edited(self, index: int) -> None:
        kind = CONSTRAINT_KINDS[index]
        self._with_constraint(lambda k: self.actions.set_constraint_kind(k, kind))

    def _aim_edited(self, v) -> None:
        if sum(x * x for x in v) == 0.0:  # a zero axis is refused: show the old one
            self.refresh(list(self.doc.clip.skeleton.names))  # type: ignore[union-attr]
            return
        self._set("Aim axis", merge=True, direction=tuple(float(x) for x in v))

    def _constrain_edited(self, *_args) -> None:
        mode = CONSTRAIN_MODES[self.constrain_combo.currentIndex()]
        direction = None if mode == "point" else self.direction_field.value()
        if direction is not None and sum(x * x for x in direction) == 0.0:
            direction = (0.0, 1.0, 0.0)
        self._set("Constrain", constrain=mode, direction=direction)
