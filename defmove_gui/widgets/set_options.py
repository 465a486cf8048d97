"""Options of the whole constraint set: preserve joint angles, its units, and the joint-limits
table. Writes back only through `EditActions`."""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker, Qt
from PySide6.QtWidgets import (
    QCheckBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QTableWidget,
    QTableWidgetItem,
    QWidget,
)

from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.widgets.inspector_parts import Inspector, button

ROTATIONS = ("Xrotation", "Yrotation", "Zrotation")
Limits = dict[str, dict[str, tuple[float, float]]]


class SetOptions(Inspector):
    """The set-wide options and joint limits (degrees) of `doc`'s constraint set."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        super().__init__("Whole set", doc, actions, parent)
        layout = self.column
        self.preserve_check = QCheckBox("preserve joint angles", self)
        self.preserve_check.setToolTip(
            "Keep every joint as close to its original angle as the goals allow, so the "
            "motion keeps its life"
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
            "Each row keeps one rotation channel of a joint between min and max degrees on "
            "every solved frame; limits win over every goal. Edit a cell to change it."
        )
        self.limits_table.itemChanged.connect(lambda _item: self.actions.set_limits(self.limits()))
        layout.addWidget(self.limits_table)
        row = QHBoxLayout()
        self.add_limit_button = button(
            "Add limit",
            "Limit a rotation of the selected joint (starts at its range over the clip)",
            self,
        )
        self.add_limit_button.clicked.connect(self._add_limit)
        self.remove_limit_button = button("Remove limit", "Delete the selected limit row", self)
        self.remove_limit_button.clicked.connect(self._remove_limit)
        row.addWidget(self.add_limit_button)
        row.addWidget(self.remove_limit_button)
        layout.addLayout(row)

    def refresh(self) -> None:
        cset = self.doc.cset
        with QSignalBlocker(self.preserve_check):
            self.preserve_check.setChecked(cset.preserve_joint_angles)
        self.units_label.setText(f"set units: {cset.units}")
        self.add_limit_button.setEnabled(self.doc.selection.joint >= 0)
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
        self.remove_limit_button.setEnabled(bool(rows))
        # as tall as its rows (two to six), not a large empty block
        table = self.limits_table
        row_h = table.verticalHeader().defaultSectionSize()
        shown = min(max(len(rows), 2), 6)
        table.setFixedHeight(table.horizontalHeader().height() + shown * row_h + 4)

    def limits(self) -> Limits:
        """The table's limits; a cell that is not a number keeps the set's value."""
        out: Limits = {}
        old = self.doc.cset.joint_limits
        table = self.limits_table
        for r in range(table.rowCount()):
            j, ch = table.item(r, 0).text(), table.item(r, 1).text()
            try:
                lo, hi = float(table.item(r, 2).text()), float(table.item(r, 3).text())
            except ValueError:
                lo, hi = old.get(j, {}).get(ch, (-180.0, 180.0))
            out.setdefault(j, {})[ch] = (min(lo, hi), max(lo, hi))
        return out

    def _copy_limits(self) -> Limits:
        return {k: dict(v) for k, v in self.doc.cset.joint_limits.items()}

    def _add_limit(self) -> None:
        """The selected joint's first unlimited rotation, at its range over the clip."""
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
                limits = self._copy_limits()
                limits.setdefault(name, {})[ch] = (float(values.min()), float(values.max()))
                self.actions.set_limits(limits)
                return

    def _remove_limit(self) -> None:
        r = self.limits_table.currentRow()
        if r < 0:
            return
        limits = self._copy_limits()
        limits.get(self.limits_table.item(r, 0).text(), {}).pop(
            self.limits_table.item(r, 1).text(), None
        )
        self.actions.set_limits(limits)
