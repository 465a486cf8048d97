"""What the notice bar over the 3D view says: the clip's detection warnings (the reader's, such
as "Frames: says N but M rows", and the unit and up axis detection's, such as "not
human-sized… assumed metres") and, on a clip with no constraints, the "Hold both feet" offer."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from PySide6.QtCore import QObject
from PySide6.QtGui import QAction

from defmove_gui.first_edit import HOLD_FEET_LABEL, FirstEditActions
from defmove_gui.menus import window_menu
from defmove_gui.notice_bar import NoticeBar

if TYPE_CHECKING:
    from defmove_gui.main_window import MainWindow

FEET_KEY = "offer:feet"
FEET_TEXT = (
    "This clip has no constraints yet. Hold both feet first, so that an edit elsewhere does "
    "not slide them?"
)


class WindowNotices(QObject):
    def __init__(self, window: MainWindow):
        super().__init__(window)
        self.w, self.doc = window, window.doc
        self.bar = NoticeBar(window)
        window.view_column.insertWidget(0, self.bar)  # right above the 3D view
        self.hold_feet_action = QAction(f"{HOLD_FEET_LABEL}", window)
        tip = "Both feet keep their original paths while you edit the rest (a clip with no set)"
        self.hold_feet_action.setToolTip(tip)
        self.hold_feet_action.setStatusTip(tip)
        self.hold_feet_action.triggered.connect(self.hold_feet)
        edit_menu = window_menu(window, "Edit")
        if edit_menu is not None:
            edit_menu.addSeparator()
            edit_menu.addAction(self.hold_feet_action)
        window.doc.subscribe(self._on_doc)
        self._on_doc("clip")

    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self.show_detection_warnings()
        if event in ("clip", "set"):
            self.show_feet_offer()

    def show_detection_warnings(self) -> None:
        self.bar.remove_prefix("detect:")
        clip = self.doc.clip
        if clip is None:
            return
        units = self.w.view_link.units or self.doc.units()
        name = Path(self.doc.clip_path or clip.source or "clip").name
        messages = [*clip.warnings, *units.warnings]
        for i, text in enumerate(reversed(messages)):  # the bar puts the newest on top
            self.bar.add(
                f"detect:{len(messages) - 1 - i}",
                f"{name}: {text}",
                "warning",
                buttons=[("Up axis and units…", self._open_orientation_menu)],
            )

    def _open_orientation_menu(self) -> None:
        button = self.w.status.units_label
        menu = button.menu()
        if menu is not None:
            menu.popup(button.mapToGlobal(button.rect().topLeft()))

    def show_feet_offer(self) -> None:
        actions = self.w.actions
        offer = isinstance(actions, FirstEditActions) and actions.can_hold_feet()
        self.hold_feet_action.setEnabled(offer)
        if offer and self.bar.get(FEET_KEY) is None:
            self.bar.add(FEET_KEY, FEET_TEXT, "offer", buttons=[(HOLD_FEET_LABEL, self.hold_feet)])
        elif not offer:
            self.bar.remove(FEET_KEY)

    def hold_feet(self) -> None:
        if self.w.actions.hold_both_feet():  # type: ignore[attr-defined]
            self.bar.remove(FEET_KEY)
            self.w.status.tell("Both feet hold their original paths (Ctrl+Z undoes it)", 5000)
