"""The goals of the selected constraint, and the inspector of the selected goal: kind, frame
(world or a joint), timing t0..t3, value, "set to the effector". Writes back only through
`EditActions`."""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QHBoxLayout,
    QLabel,
    QListWidget,
    QPushButton,
    QWidget,
)

from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.widgets.inspector_parts import HINT_STYLE, Inspector, button
from defmove_gui.widgets.rotation_field import RotationField
from defmove_gui.widgets.vector_field import VectorField

ROTATION_KINDS = ("orientation", "turn")  # the goals of an orientation constraint (v2)

TIMING_TIPS = (
    "t0: the goal starts to take effect",
    "t1: the goal is fully on",
    "t2: the goal starts to let go",
    "t3: the goal is off again",
)
NO_GOAL_HINT = (
    "No goal selected. + Position adds one where the effector is on the current frame; then "
    "drag its marker in the view or its bar on the timeline."
)


class GoalInspector(Inspector):
    """The selected constraint's goal list and the selected goal's fields."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        super().__init__("Goals", doc, actions, parent)
        self.goal_list = QListWidget(self)
        self.goal_list.setToolTip("Goals of the selected constraint. Click one to edit it.")
        self.goal_list.currentRowChanged.connect(self._goal_row_changed)
        self.column.addWidget(self.goal_list)
        row = QHBoxLayout()
        self.add_position_button = self._add_button(
            "position",
            "Add a goal at the effector's current position, on around the current frame "
            "(Ctrl+G); then drag it in the view",
        )
        self.add_offset_button = self._add_button(
            "offset",
            "Add a goal that shifts the effector from its original motion by an offset, on "
            "around the current frame",
        )
        self.remove_goal_button = button("Remove", "Delete the selected goal (Del)", self)
        self.remove_goal_button.clicked.connect(
            lambda: self._with_goal(lambda k, g: self.actions.remove_goal(k, g))
        )
        for b in (self.add_position_button, self.add_offset_button, self.remove_goal_button):
            row.addWidget(b)
        self.column.addLayout(row)
        self._build_fields(self.hint_and_fields(NO_GOAL_HINT))

    def _build_fields(self, form: QFormLayout) -> None:
        self.kind_combo = self._combo(
            "position: reach a target point; offset: move by an amount from the original motion. "
            "Switching keeps the goal where it is on this frame.",
            self.actions.set_goal_kind,
        )
        self.kind_combo.addItems(["position", "offset"])
        form.addRow("kind", self.kind_combo)
        self.frame_combo = self._combo(
            "Where the goal lives: fixed in the world, or carried by a joint (a mobile frame, "
            "e.g. a hand goal on the head)",
            self.actions.set_goal_frame,
        )
        form.addRow("frame", self.frame_combo)
        grid = QGridLayout()
        grid.setSpacing(3)
        self.timing_spins: list[QDoubleSpinBox] = []
        for i, tip in enumerate(TIMING_TIPS):
            s = QDoubleSpinBox(self)
            s.setDecimals(3)
            s.setRange(-1e4, 1e4)
            s.setSingleStep(0.05)
            s.setPrefix(f"t{i}  ")
            s.setSuffix(" s")
            s.setKeyboardTracking(False)
            s.setToolTip(f"{tip} (seconds; drag the handles on the timeline too)")
            s.valueChanged.connect(lambda _v, i=i: self._timing_edited(i))
            grid.addWidget(s, i // 2, i % 2)
            self.timing_spins.append(s)
        form.addRow("timing", grid)
        self.timing_frames = QLabel("", self)
        self.timing_frames.setStyleSheet(HINT_STYLE)
        form.addRow("", self.timing_frames)
        self.value_field = VectorField(
            "The goal's target (position) or shift (offset), in the set's units and the goal's "
            "frame"
        )
        self.value_field.valueEdited.connect(
            lambda v: self._with_goal(lambda k, g: self.actions.set_goal_value(k, g, v))
        )
        form.addRow("value", self.value_field)
        self.rotation_field = RotationField(
            "The goal's orientation (orientation goal) or the turn applied to the original "
            "motion (turn goal), in degrees, in the goal's frame; or drag a ring of the rotate "
            "gizmo in the view"
        )
        self.rotation_field.rotationEdited.connect(
            lambda q: self._with_goal(lambda k, g: self.actions.set_goal_rotation(k, g, q))
        )
        form.addRow("rotation", self.rotation_field)
        self._form = form
        self.to_effector_button = button(
            "Set to effector's current position",
            "Put the goal where the effector is now (an offset goal goes back to zero)",
            self,
        )
        self.to_effector_button.clicked.connect(
            lambda: self._with_goal(self.actions.set_goal_to_effector)
        )
        form.addRow("", self.to_effector_button)

    def _add_button(self, kind: str, tip: str) -> QPushButton:
        """The "+ Position" or "+ Offset" button: a goal of `kind` on the selected constraint."""
        b = button(f"+ {kind.capitalize()}", tip, self)
        b.clicked.connect(lambda: self._add(kind))
        return b

    def _combo(self, tip: str, setter) -> QComboBox:
        """A choice that calls `setter(k, g, chosen text)` on the selected goal."""
        combo = QComboBox(self)
        combo.setToolTip(tip)
        combo.activated.connect(
            lambda i: self._with_goal(lambda k, g: setter(k, g, combo.itemText(i)))
        )
        return combo

    # ------------------------------------------------------------------ refresh
    def refresh(self, names: list[str]) -> None:
        """Show the selected constraint's goals; `names` are the clip's joints (goal frames)."""
        if self.frame_combo.count() != len(names) + 1:
            with QSignalBlocker(self.frame_combo):
                self.frame_combo.clear()
                self.frame_combo.addItems(["world", *names])
        c = self.doc.constraint()
        self.setEnabled(c is not None)
        self._show_constraint_kind(c)
        with QSignalBlocker(self.goal_list):
            self.goal_list.clear()
            for g, goal in enumerate(c.goals if c is not None else ()):
                t = " – ".join(f"{x:.2f}" for x in goal.timing)
                self.goal_list.addItem(f"{g + 1}. {goal.kind} in {goal.frame}  [{t}] s")
            self.goal_list.setCurrentRow(self.doc.selection.goal)
        self.goal_list.setVisible(c is not None and bool(c.goals))
        if c is not None and c.goals:
            # as tall as its goals (up to four), not a fixed block of empty rows
            rows = min(len(c.goals), 4)
            self.goal_list.setFixedHeight(rows * self.goal_list.sizeHintForRow(0) + 6)
        goal = self.doc.goal()
        self.remove_goal_button.setEnabled(goal is not None)
        self.empty_hint.setVisible(c is not None and goal is None)
        self.fields.setVisible(goal is not None)
        if goal is None:
            return
        with QSignalBlocker(self.kind_combo):
            self.kind_combo.setCurrentIndex(max(0, self.kind_combo.findText(goal.kind)))
        s = self.doc.selection
        bg = self.doc.bound.constraints[s.constraint].goals[s.goal]  # type: ignore[union-attr]
        with QSignalBlocker(self.frame_combo):
            self.frame_combo.setCurrentIndex(bg.frame + 1)
        for spin, t in zip(self.timing_spins, goal.timing, strict=True):
            with QSignalBlocker(spin):
                spin.setValue(t)
        dt = self.doc.frame_time
        frames = " – ".join(str(round(t / dt)) for t in goal.timing)
        self.timing_frames.setText(f"frames {frames}")
        if goal.kind in ROTATION_KINDS:
            if not self.rotation_field.order_chosen:
                self.rotation_field.set_order(
                    joint_rotation_order(
                        self.doc, self.doc.bound.constraints[s.constraint].effector
                    )  # type: ignore[union-attr]
                )
            self.rotation_field.set_rotation(goal.value)
        else:
            self.value_field.set_value(goal.value)

    # ------------------------------------------------------------------ edits
    def _with_goal(self, fn) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            fn(s.constraint, s.goal)

    def _add(self, kind: str) -> None:
        k = self.doc.selection.constraint
        if 0 <= k < len(self.doc.cset.constraints):
            if self.doc.cset.constraints[k].constrain == "orientation":
                kind = "orientation" if kind == "position" else "turn"
            self.actions.add_goal(k, kind)

    def _show_constraint_kind(self, c) -> None:
        """Buttons and kinds of the selected constraint's goals: orientation and turn goals
        for an orientation constraint, only position goals (a point to look at) for an aim."""
        rotation = c is not None and c.constrain == "orientation"
        aim = c is not None and c.constrain == "aim"
        self.add_position_button.setText("+ Orientation" if rotation else "+ Position")
        self.add_position_button.setToolTip(
            "Add a goal at the effector's current orientation, on around the current frame "
            "(Ctrl+G); then turn it with the rings in the view or the angles here"
            if rotation
            else "Add a point to look at, ahead of the aim axis, on around the current frame "
            "(Ctrl+G); then drag it in the view"
            if aim
            else "Add a goal at the effector's current position, on around the current frame "
            "(Ctrl+G); then drag it in the view"
        )
        self.add_offset_button.setText("+ Turn" if rotation else "+ Offset")
        self.add_offset_button.setToolTip(
            "Add a goal that turns the effector from its original motion (a relative turn)"
            if rotation
            else "Add a goal that shifts the effector from its original motion by an offset, "
            "on around the current frame"
        )
        self.add_offset_button.setVisible(not aim)
        kinds = (
            list(ROTATION_KINDS) if rotation else ["position"] if aim else ["position", "offset"]
        )
        if [self.kind_combo.itemText(i) for i in range(self.kind_combo.count())] != kinds:
            with QSignalBlocker(self.kind_combo):
                self.kind_combo.clear()
                self.kind_combo.addItems(kinds)
        self._form.setRowVisible(self.value_field, not rotation)
        self._form.setRowVisible(self.rotation_field, rotation)
        self.to_effector_button.setText(
            "Take the current orientation" if rotation else "Set to effector's current position"
        )
        self.to_effector_button.setToolTip(
            "The goal becomes the effector's orientation on the current frame, in the goal's "
            "frame (a turn goal: the turn from the original that gives it)"
            if rotation
            else "Put the goal where the effector is now (an offset goal goes back to zero)"
        )

    def _goal_row_changed(self, row: int) -> None:
        if row >= 0:
            self.doc.select(goal=row)

    def _timing_edited(self, which: int) -> None:
        goal = self.doc.goal()
        if goal is None:
            return
        timing = list(goal.timing)
        timing[which] = self.timing_spins[which].value()
        # The edited value pushes its neighbours along rather than being refused.
        for i in range(which + 1, 4):
            timing[i] = max(timing[i], timing[which])
        for i in range(which):
            timing[i] = min(timing[i], timing[which])
        self._with_goal(lambda k, g: self.actions.set_goal_timing(k, g, timing))


def joint_rotation_order(doc: Document, joint: int) -> str:
    """The joint's rotation order as its BVH channels list it ("ZXY" for Zrotation Xrotation
    Yrotation: the angles an animator reads in the clip), "XYZ" when it has none."""
    channels = doc.clip.skeleton.joints[joint].channels  # type: ignore[union-attr]
    order = "".join(ch[0].upper() for ch in channels if ch.lower().endswith("rotation"))
    return order if len(order) == 3 and set(order) == set("XYZ") else "XYZ"
