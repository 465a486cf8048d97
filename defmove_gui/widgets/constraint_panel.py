"""The constraint list and the inspector of the selected constraint and goal.

Widgets show the document and write back only through `EditActions` (so every change is one
undoable command); while the panel refreshes from the document it blocks its own signals.
"""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker, Qt
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QLineEdit,
    QListWidget,
    QListWidgetItem,
    QPushButton,
    QScrollArea,
    QSpinBox,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.widgets.vector_field import VectorField
from solver.constraint_model import Constraint

INDEX_ROLE = Qt.ItemDataRole.UserRole
RECRUIT_MODES = ("root", "ancestors", "joints")
CONSTRAIN_MODES = ("point", "line", "plane")
ROTATIONS = ("Xrotation", "Yrotation", "Zrotation")


def _button(text: str, tip: str, parent: QWidget) -> QPushButton:
    b = QPushButton(text, parent)
    b.setToolTip(tip)
    return b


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
        self._build_list()
        self._build_constraint()
        self._build_goal()
        self._build_set()
        self.body.addStretch(1)
        doc.subscribe(self._on_doc)
        self.refresh()

    # ------------------------------------------------------------------ construction
    def _build_list(self) -> None:
        self.list = QListWidget(self)
        self.list.setToolTip(
            "Constraints, most important first (P1 wins over P2...). Click one to inspect it."
        )
        self.list.setMinimumHeight(90)
        self.list.currentItemChanged.connect(self._list_changed)
        self.body.addWidget(QLabel("<b>Constraints</b>", self))
        self.body.addWidget(self.list)
        row = QHBoxLayout()
        self.add_button = _button("Add", "Add a constraint on the selected joint (Ctrl+K)", self)
        self.add_button.clicked.connect(self._add_constraint)
        self.dup_button = _button("Duplicate", "Copy the selected constraint (Ctrl+D)", self)
        self.dup_button.clicked.connect(
            lambda: self._with_constraint(lambda k: self.actions.duplicate_constraint(k))
        )
        self.remove_button = _button("Remove", "Delete the selected constraint (Del)", self)
        self.remove_button.clicked.connect(
            lambda: self._with_constraint(lambda k: self.actions.remove_constraint(k))
        )
        for b in (self.add_button, self.dup_button, self.remove_button):
            row.addWidget(b)
        self.body.addLayout(row)

    def _build_constraint(self) -> None:
        self.constraint_box = QGroupBox("Constraint", self)
        form = QFormLayout(self.constraint_box)
        self.name_edit = QLineEdit(self)
        self.name_edit.setToolTip("A name for this constraint, unique in the set")
        self.name_edit.editingFinished.connect(self._name_edited)
        form.addRow("name", self.name_edit)
        self.effector_combo = QComboBox(self)
        self.effector_combo.setToolTip("The joint this constraint moves (the effector)")
        self.effector_combo.activated.connect(self._effector_edited)
        form.addRow("effector", self.effector_combo)
        self.offset_field = VectorField(
            "Point on the effector, in the joint's own axes (e.g. a fingertip beyond the wrist)"
        )
        self.offset_field.valueEdited.connect(
            lambda v: self._set_constraint("Offset", merge=True, offset=tuple(v))
        )
        form.addRow("offset", self.offset_field)
        self.priority_spin = QSpinBox(self)
        self.priority_spin.setRange(1, 1_000_000)
        self.priority_spin.setKeyboardTracking(False)
        self.priority_spin.setToolTip(
            "Priority: 1 is the most important. A lower priority "
            "gives way where both cannot be met; equal numbers share "
            "a level."
        )
        self.priority_spin.valueChanged.connect(
            lambda p: self._with_constraint(lambda k: self.actions.set_priority(k, p))
        )
        form.addRow("priority", self.priority_spin)
        recruit_row = QHBoxLayout()
        self.recruit_combo = QComboBox(self)
        self.recruit_combo.addItems(["up to the root", "N nearest joints", "ticked joints"])
        self.recruit_combo.setToolTip(
            "Which joints may move to reach the goal: the whole chain "
            "up to the root (hips included), the N joints nearest "
            "the effector, or the joints ticked in the skeleton tree"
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
        constrain_row = QHBoxLayout()
        self.constrain_combo = QComboBox(self)
        self.constrain_combo.addItems(list(CONSTRAIN_MODES))
        self.constrain_combo.setToolTip(
            "point: reach the goal exactly; line: stay on the line "
            "through the goal along the direction; plane: only the "
            "height along the direction (normal) counts"
        )
        self.constrain_combo.activated.connect(self._constrain_edited)
        constrain_row.addWidget(self.constrain_combo)
        self.direction_field = VectorField(
            "Direction of the line, or normal of the plane (world axes)"
        )
        self.direction_field.valueEdited.connect(self._constrain_edited)
        constrain_row.addWidget(self.direction_field, 1)
        form.addRow("constrain", constrain_row)
        self.hold_check = QCheckBox("hold the original path when no goal is on", self)
        self.hold_check.setToolTip(
            "On: between goals the effector follows its original motion. "
            "Off: it is left free there."
        )
        self.hold_check.toggled.connect(
            lambda on: self._set_constraint("Hold when inactive", hold_when_inactive=bool(on))
        )
        form.addRow("", self.hold_check)
        self.body.addWidget(self.constraint_box)

    def _build_goal(self) -> None:
        self.goal_box = QGroupBox("Goals", self)
        layout = QVBoxLayout(self.goal_box)
        self.goal_list = QListWidget(self)
        self.goal_list.setToolTip("Goals of the selected constraint. Click one to edit it.")
        self.goal_list.setMaximumHeight(90)
        self.goal_list.currentRowChanged.connect(self._goal_row_changed)
        layout.addWidget(self.goal_list)
        row = QHBoxLayout()
        self.add_position_button = _button(
            "+ Position",
            "Add a goal at the effector's current position, on around the "
            "current frame (Ctrl+G); then drag it in the view",
            self,
        )
        self.add_position_button.clicked.connect(
            lambda: self._with_constraint(lambda k: self.actions.add_goal(k, "position"))
        )
        self.add_offset_button = _button(
            "+ Offset",
            "Add a goal that shifts the effector from its original motion by an "
            "offset, on around the current frame",
            self,
        )
        self.add_offset_button.clicked.connect(
            lambda: self._with_constraint(lambda k: self.actions.add_goal(k, "offset"))
        )
        self.remove_goal_button = _button("Remove", "Delete the selected goal (Del)", self)
        self.remove_goal_button.clicked.connect(self._remove_goal)
        for b in (self.add_position_button, self.add_offset_button, self.remove_goal_button):
            row.addWidget(b)
        layout.addLayout(row)
        form = QFormLayout()
        self.kind_combo = QComboBox(self)
        self.kind_combo.addItems(["position", "offset"])
        self.kind_combo.setToolTip(
            "position: reach a target point; offset: move by an amount from the original motion. "
            "Switching keeps the goal where it is on this frame."
        )
        self.kind_combo.activated.connect(self._kind_edited)
        form.addRow("kind", self.kind_combo)
        self.frame_combo = QComboBox(self)
        self.frame_combo.setToolTip(
            "Where the goal lives: fixed in the world, or carried by a "
            "joint (a mobile frame, e.g. a hand goal on the head)"
        )
        self.frame_combo.activated.connect(self._frame_edited)
        form.addRow("frame", self.frame_combo)
        timing_row = QGridLayout()
        timing_row.setSpacing(3)
        self.timing_spins: list[QDoubleSpinBox] = []
        tips = (
            "t0: the goal starts to take effect",
            "t1: the goal is fully on",
            "t2: the goal starts to let go",
            "t3: the goal is off again",
        )
        for i in range(4):
            s = QDoubleSpinBox(self)
            s.setDecimals(3)
            s.setRange(-1e4, 1e4)
            s.setSingleStep(0.05)
            s.setSuffix(" s")
            s.setKeyboardTracking(False)
            s.setToolTip(f"{tips[i]} (seconds; drag the handles on the timeline too)")
            s.valueChanged.connect(lambda _v, i=i: self._timing_edited(i))
            timing_row.addWidget(s, i // 2, i % 2)
            self.timing_spins.append(s)
        form.addRow("timing", timing_row)
        self.timing_frames = QLabel("", self)
        self.timing_frames.setStyleSheet("color: #8a8f98;")
        form.addRow("", self.timing_frames)
        self.value_field = VectorField(
            "The goal's target (position) or shift (offset), in the "
            "set's units and the goal's frame"
        )
        self.value_field.valueEdited.connect(self._value_edited)
        form.addRow("value", self.value_field)
        self.to_effector_button = _button(
            "Set to effector's current position",
            "Put the goal where the effector is now (an offset goal goes back to zero)",
            self,
        )
        self.to_effector_button.clicked.connect(self._to_effector)
        form.addRow("", self.to_effector_button)
        layout.addLayout(form)
        self.body.addWidget(self.goal_box)

    def _build_set(self) -> None:
        self.set_box = QGroupBox("Whole set", self)
        layout = QVBoxLayout(self.set_box)
        self.preserve_check = QCheckBox("preserve joint angles", self)
        self.preserve_check.setToolTip(
            "Keep every joint as close to its original angle as the "
            "goals allow, so the motion keeps its life"
        )
        self.preserve_check.toggled.connect(lambda on: self.actions.set_preserve(bool(on)))
        layout.addWidget(self.preserve_check)
        self.units_label = QLabel("", self)
        self.units_label.setToolTip(
            "The unit of every length in the set (clip = the BVH file's own unit)"
        )
        layout.addWidget(self.units_label)
        layout.addWidget(QLabel("joint limits (degrees)", self))
        self.limits_table = QTableWidget(0, 4, self)
        self.limits_table.setHorizontalHeaderLabels(["joint", "channel", "min", "max"])
        self.limits_table.verticalHeader().setVisible(False)
        self.limits_table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.Stretch)
        self.limits_table.setToolTip(
            "Each row keeps one rotation channel of a joint between "
            "min and max degrees on every solved frame; limits win over "
            "every goal. Edit a cell to change it."
        )
        self.limits_table.setMinimumHeight(80)
        self.limits_table.itemChanged.connect(self._limits_edited)
        layout.addWidget(self.limits_table)
        row = QHBoxLayout()
        self.add_limit_button = _button(
            "Add limit",
            "Limit a rotation of the selected joint (starts at its range over the clip)",
            self,
        )
        self.add_limit_button.clicked.connect(self._add_limit)
        self.remove_limit_button = _button("Remove limit", "Delete the selected limit row", self)
        self.remove_limit_button.clicked.connect(self._remove_limit)
        row.addWidget(self.add_limit_button)
        row.addWidget(self.remove_limit_button)
        layout.addLayout(row)
        self.body.addWidget(self.set_box)

    # ------------------------------------------------------------------ refresh
    def _on_doc(self, event: str) -> None:
        if event in ("clip", "set", "selection"):
            self.refresh()

    def refresh(self) -> None:
        doc = self.doc
        names = list(doc.clip.skeleton.names) if doc.clip is not None else []
        with QSignalBlocker(self.list):
            self.list.clear()
            cs = doc.cset.constraints
            for k in sorted(range(len(cs)), key=lambda k: (cs[k].priority, k)):
                item = QListWidgetItem(f"{cs[k].name} · P{cs[k].priority}")
                item.setData(INDEX_ROLE, k)
                item.setToolTip(
                    f"{cs[k].name}: effector {cs[k].effector}, priority "
                    f"{cs[k].priority}, {len(cs[k].goals)} goal(s)"
                )
                self.list.addItem(item)
                if k == doc.selection.constraint:
                    self.list.setCurrentItem(item)
        for combo, extra in ((self.effector_combo, []), (self.frame_combo, ["world"])):
            if combo.count() != len(names) + len(extra):
                with QSignalBlocker(combo):
                    combo.clear()
                    combo.addItems(extra + names)
        c = doc.constraint()
        self.constraint_box.setEnabled(c is not None)
        self.goal_box.setEnabled(c is not None)
        self.dup_button.setEnabled(c is not None)
        self.remove_button.setEnabled(c is not None)
        self.add_button.setEnabled(doc.selection.joint >= 0)
        if c is not None:
            self._show_constraint(c, names)
        self._show_goal()
        self._show_set()

    def _show_constraint(self, c: Constraint, names: list[str]) -> None:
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
        with QSignalBlocker(self.constrain_combo):
            self.constrain_combo.setCurrentIndex(CONSTRAIN_MODES.index(c.constrain))
        self.direction_field.setEnabled(c.constrain != "point")
        self.direction_field.set_value(c.direction or (0.0, 1.0, 0.0))
        with QSignalBlocker(self.hold_check):
            self.hold_check.setChecked(c.hold_when_inactive)
        with QSignalBlocker(self.goal_list):
            self.goal_list.clear()
            for g, goal in enumerate(c.goals):
                t = " – ".join(f"{x:.2f}" for x in goal.timing)
                self.goal_list.addItem(f"{g + 1}. {goal.kind} in {goal.frame}  [{t}] s")
            self.goal_list.setCurrentRow(self.doc.selection.goal)

    def _show_goal(self) -> None:
        goal = self.doc.goal()
        for w in (
            self.kind_combo,
            self.frame_combo,
            self.value_field,
            self.to_effector_button,
            self.remove_goal_button,
            *self.timing_spins,
        ):
            w.setEnabled(goal is not None)
        if goal is None:
            self.timing_frames.setText("")
            return
        with QSignalBlocker(self.kind_combo):
            self.kind_combo.setCurrentIndex(0 if goal.kind == "position" else 1)
        bg = self.doc.bound.constraints[self.doc.selection.constraint].goals[  # type: ignore[union-attr]
            self.doc.selection.goal
        ]
        with QSignalBlocker(self.frame_combo):
            self.frame_combo.setCurrentIndex(bg.frame + 1)
        for s, t in zip(self.timing_spins, goal.timing, strict=True):
            with QSignalBlocker(s):
                s.setValue(t)
        dt = self.doc.frame_time
        self.timing_frames.setText("frames " + " – ".join(str(round(t / dt)) for t in goal.timing))
        self.value_field.set_value(goal.value)

    def _show_set(self) -> None:
        cset = self.doc.cset
        with QSignalBlocker(self.preserve_check):
            self.preserve_check.setChecked(cset.preserve_joint_angles)
        self.units_label.setText(f"set units: {cset.units}")
        with QSignalBlocker(self.limits_table):
            rows = [
                (j, ch, lo, hi)
                for j, chs in cset.joint_limits.items()
                for ch, (lo, hi) in chs.items()
            ]
            self.limits_table.setRowCount(len(rows))
            for r, (j, ch, lo, hi) in enumerate(rows):
                for col, v in enumerate((j, ch, f"{lo:g}", f"{hi:g}")):
                    item = QTableWidgetItem(v)
                    if col < 2:
                        item.setFlags(item.flags() & ~Qt.ItemFlag.ItemIsEditable)
                    self.limits_table.setItem(r, col, item)

    def show_live_goal_value(self, value) -> None:
        """Show a value being dragged in the view before the command exists."""
        self.value_field.set_value(value)

    # ------------------------------------------------------------------ edits
    def _with_constraint(self, fn) -> None:
        k = self.doc.selection.constraint
        if 0 <= k < len(self.doc.cset.constraints):
            fn(k)

    def _set_constraint(self, label: str, merge: bool = False, **changes) -> None:
        self._with_constraint(
            lambda k: self.actions.set_constraint(k, label, merge=merge, **changes)
        )

    def _list_changed(self, current: QListWidgetItem | None, _previous) -> None:
        if current is not None:
            self.doc.select(constraint=int(current.data(INDEX_ROLE)))

    def _add_constraint(self) -> None:
        if self.doc.selection.joint >= 0:
            self.actions.add_constraint(self.doc.selection.joint)

    def _name_edited(self) -> None:
        name = self.name_edit.text().strip()
        c = self.doc.constraint()
        if c is None or not name or name == c.name:
            return
        if any(o.name == name for o in self.doc.cset.constraints):
            self.name_edit.setText(c.name)
            return
        self._set_constraint("Rename", name=name)

    def _effector_edited(self, index: int) -> None:
        names = self.doc.clip.skeleton.names  # type: ignore[union-attr]
        self._set_constraint("Effector", effector=names[index])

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

    def _constrain_edited(self, *_args) -> None:
        mode = CONSTRAIN_MODES[self.constrain_combo.currentIndex()]
        direction = None if mode == "point" else self.direction_field.value()
        if direction is not None and sum(x * x for x in direction) == 0.0:
            direction = (0.0, 1.0, 0.0)
        self._set_constraint("Constrain", constrain=mode, direction=direction)

    def _goal_row_changed(self, row: int) -> None:
        if row >= 0:
            self.doc.select(goal=row)

    def _remove_goal(self) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.remove_goal(s.constraint, s.goal)

    def _kind_edited(self, index: int) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.set_goal_kind(s.constraint, s.goal, self.kind_combo.itemText(index))

    def _frame_edited(self, index: int) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.set_goal_frame(s.constraint, s.goal, self.frame_combo.itemText(index))

    def _timing_edited(self, which: int) -> None:
        s = self.doc.selection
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
        self.actions.set_goal_timing(s.constraint, s.goal, timing)

    def _value_edited(self, value) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.set_goal_value(s.constraint, s.goal, value)

    def _to_effector(self) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.set_goal_to_effector(s.constraint, s.goal)

    def _limits_edited(self, _item: QTableWidgetItem) -> None:
        self.actions.set_limits(self._table_limits())

    def _table_limits(self) -> dict[str, dict[str, tuple[float, float]]]:
        out: dict[str, dict[str, tuple[float, float]]] = {}
        old = self.doc.cset.joint_limits
        for r in range(self.limits_table.rowCount()):
            j = self.limits_table.item(r, 0).text()
            ch = self.limits_table.item(r, 1).text()
            try:
                lo = float(self.limits_table.item(r, 2).text())
                hi = float(self.limits_table.item(r, 3).text())
            except ValueError:
                lo, hi = old.get(j, {}).get(ch, (-180.0, 180.0))
            out.setdefault(j, {})[ch] = (min(lo, hi), max(lo, hi))
        return out

    def _add_limit(self) -> None:
        doc = self.doc
        j = doc.selection.joint
        if j < 0 or doc.clip is None:
            return
        sk = doc.clip.skeleton
        name = sk.names[j]
        have = doc.cset.joint_limits.get(name, {})
        for ch, col in zip(sk.joints[j].channels, sk.columns(j), strict=True):
            if ch in ROTATIONS and ch not in have:
                values = doc.clip.channels[:, col]
                limits = {k: dict(v) for k, v in doc.cset.joint_limits.items()}
                limits.setdefault(name, {})[ch] = (float(values.min()), float(values.max()))
                self.actions.set_limits(limits)
                return

    def _remove_limit(self) -> None:
        r = self.limits_table.currentRow()
        if r < 0:
            return
        j = self.limits_table.item(r, 0).text()
        ch = self.limits_table.item(r, 1).text()
        limits = {k: dict(v) for k, v in self.doc.cset.joint_limits.items()}
        limits.get(j, {}).pop(ch, None)
        self.actions.set_limits(limits)
