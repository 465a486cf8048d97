"""The skeleton as a tree: own names, H-Anim names in grey, the recruited joints ticked.

The names are never cut off (the columns fit their contents and the tree scrolls sideways); a
legend under the tree says what a tick means; the highlighted joint follows the document's
selection: the selected joint, else the effector of the constraint selected in the inspector.
"""

from __future__ import annotations

from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import (
    QAbstractItemView,
    QHeaderView,
    QLabel,
    QTreeWidget,
    QTreeWidgetItem,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.document import Document
from solver.names.hanim import hanim_names

JOINT_ROLE = Qt.ItemDataRole.UserRole


class SkeletonTree(QWidget):
    """Joints of the clip. Selecting one selects it in the document (`jointSelected`); ticking
    joints asks for the selected constraint to recruit exactly the ticked ones
    (`recruitTicked(list of joint names)`)."""

    jointSelected = Signal(int)  # noqa: N815 - Qt signal name
    recruitTicked = Signal(list)  # noqa: N815 - Qt signal name
    # a right click on a joint (-1: on no joint) at a global position: the joint's menu (v2)
    jointMenuRequested = Signal(int, object)  # noqa: N815 - Qt signal name

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        self.tree = QTreeWidget(self)
        self.tree.setHeaderLabels(["joint", "H-Anim"])
        self.tree.setColumnCount(2)
        self.tree.setUniformRowHeights(True)
        self.tree.setIndentation(9)
        self.tree.setToolTip(
            "The character's joints. Click one to select it (then Ctrl+K adds "
            "a constraint on it). Ticked joints are the ones the selected "
            "constraint may move; tick or untick to choose them yourself."
        )
        header = self.tree.header()
        header.setStretchLastSection(False)
        header.setSectionResizeMode(0, QHeaderView.ResizeMode.ResizeToContents)
        header.setSectionResizeMode(1, QHeaderView.ResizeMode.ResizeToContents)
        self.tree.setTextElideMode(Qt.TextElideMode.ElideNone)
        self.tree.setHorizontalScrollMode(QAbstractItemView.ScrollMode.ScrollPerPixel)
        self.tree.currentItemChanged.connect(self._current_changed)
        self.tree.itemChanged.connect(self._item_changed)
        self.tree.setContextMenuPolicy(Qt.ContextMenuPolicy.CustomContextMenu)
        self.tree.customContextMenuRequested.connect(self._context_menu)
        layout.addWidget(self.tree)
        self.legend = QLabel(self)
        self.legend.setWordWrap(True)
        self.legend.setStyleSheet("color: #9aa0aa; padding: 3px 4px;")
        layout.addWidget(self.legend)
        self.items: list[QTreeWidgetItem] = []
        self._shown = (-1, -1, -1)  # (constraint, joint) selected when last shown, joint shown
        doc.subscribe(self._on_doc)
        self.rebuild()

    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self.rebuild()
        elif event in ("set", "selection"):
            self.refresh()

    def rebuild(self) -> None:
        self._shown = (-1, -1, -1)
        with QSignalBlocker(self.tree):
            self.tree.clear()
            self.items = []
            clip = self.doc.clip
            if clip is None:
                return
            sk = clip.skeleton
            hanim = hanim_names(list(sk.names))
            grey = QBrush(QColor(140, 145, 155))
            for j, name in enumerate(sk.names):
                item = QTreeWidgetItem([name, hanim[j] or ""])
                item.setData(0, JOINT_ROLE, j)
                item.setForeground(1, grey)
                item.setFlags(item.flags() | Qt.ItemFlag.ItemIsUserCheckable)
                item.setCheckState(0, Qt.CheckState.Unchecked)
                tip = f"{name}" + (
                    f" — H-Anim {hanim[j]}" if hanim[j] else " — no H-Anim counterpart"
                )
                item.setToolTip(0, tip)
                item.setToolTip(1, tip)
                parent = int(sk.parents[j])
                if parent < 0:
                    self.tree.addTopLevelItem(item)
                else:
                    self.items[parent].addChild(item)
                self.items.append(item)
            self.tree.expandAll()
        self.refresh()

    def refresh(self) -> None:
        """Ticks = recruited joints of the selected constraint; highlight the selected joint,
        or the effector of a constraint the inspector has just selected."""
        doc = self.doc
        recruited: set[int] = set()
        k = doc.selection.constraint
        effector = -1
        if doc.bound is not None and 0 <= k < len(doc.bound.constraints):
            recruited = set(doc.bound.constraints[k].recruit_joints)
            effector = int(doc.bound.constraints[k].effector)
            name = doc.cset.constraints[k].name
            legend = (
                f"✓ ticked: the {len(recruited)} joints “{name}” may move to reach its goals "
                "(tick or untick to choose them)."
            )
        else:
            legend = "✓ ticks show the joints the selected constraint may move."
        if legend != self.legend.text():
            self.legend.setText(legend)
        with QSignalBlocker(self.tree):
            for j, item in enumerate(self.items):
                state = Qt.CheckState.Checked if j in recruited else Qt.CheckState.Unchecked
                if item.checkState(0) != state:
                    item.setCheckState(0, state)
            joint = doc.selection.joint
            last_k, last_joint, last_shown = self._shown
            if joint != last_joint or effector < 0:
                j = joint  # a joint picked (in the view or here): show it
            elif k != last_k:
                j = effector  # a constraint chosen in the inspector: show its effector
            else:
                j = last_shown  # nothing new selected (an edit): keep what is shown
            self._shown = (k, joint, j)
            current = self.items[j] if 0 <= j < len(self.items) else None
            if current is not None and self.tree.currentItem() is current:
                pass  # shown already (an edit that selects nothing new): no scroll, no repaint
            elif current is not None:
                self.tree.setCurrentItem(current)
                self.tree.scrollToItem(current)
            else:
                self.tree.setCurrentItem(None)  # type: ignore[arg-type]

    def ticked(self) -> list[str]:
        names = self.doc.clip.skeleton.names if self.doc.clip is not None else ()
        return [
            names[j] for j, it in enumerate(self.items) if it.checkState(0) == Qt.CheckState.Checked
        ]

    def _current_changed(self, current: QTreeWidgetItem | None, _previous) -> None:
        if current is not None:
            self.jointSelected.emit(int(current.data(0, JOINT_ROLE)))

    def _item_changed(self, _item: QTreeWidgetItem, column: int) -> None:
        if column == 0 and self.doc.selection.constraint >= 0:
            self.recruitTicked.emit(self.ticked())

    def _context_menu(self, pos) -> None:
        """A right click: the joint's menu (add a point, orientation, aim or centre-of-mass
        constraint), asked of whoever adds constraints (`jointMenuRequested`)."""
        item = self.tree.itemAt(pos)
        joint = int(item.data(0, JOINT_ROLE)) if item is not None else -1
        self.jointMenuRequested.emit(joint, self.tree.viewport().mapToGlobal(pos))
