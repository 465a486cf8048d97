"""The clip's up axis and length unit, as the animator sees and overrides them.

The status bar's "cm · y-up" button and View › Clip up axis and units open the same menu: the
up axis (detected, ±X, ±Y, ±Z) and the unit (detected, m, cm, mm, in, CMU). A choice applies at
once (the view turns the clip upright, the set is bound again, the clip re-solves), is
remembered for that clip file in the settings, and is what `defmove apply --up … --clip-units …`
takes on the command line (`command_line_options`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QObject
from PySide6.QtGui import QAction, QActionGroup
from PySide6.QtWidgets import QMenu

from defmove_gui.field_keys import commit_typed_field
from defmove_gui.menus import window_menu
from solver.errors import InputError
from solver.files.units import UNIT_METRES, UP_AXES, ClipUnits, clip_units
from solver.skeleton import Skeleton

if TYPE_CHECKING:
    from defmove_gui.main_window import MainWindow
    from defmove_gui.viewport.skeleton_view import SkeletonView

MENU_TITLE = "Clip &up axis and units"
UP_LABELS = {a: ("−" if a.startswith("-") else "+") + a[-1].upper() for a in UP_AXES}
UNIT_LABELS = {
    "m": "metres (m)",
    "cm": "centimetres (cm)",
    "mm": "millimetres (mm)",
    "in": "inches (in)",
    "cmu": "CMU units (≈ 5.6 cm)",
}
# 180 degrees about the display's X axis: turns a clip whose up is -axis the right way up.
_TURN_OVER = np.diag([1.0, -1.0, -1.0])


def show_skeleton(view: SkeletonView, skeleton: Skeleton, units: ClipUnits) -> None:
    """`view.set_skeleton` for a signed up axis; to a view that takes x, y or z only, a negative
    one is the same turn followed by half a turn about the display's X axis."""
    try:
        view.set_skeleton(skeleton, units.up, units.height)
    except ValueError:  # a view that takes x, y or z only
        view.set_skeleton(skeleton, units.up[-1], units.height)
        if units.up.startswith("-"):
            view._R = _TURN_OVER @ view._R  # the view's clip -> display rotation (private)


def command_line_options(units: str | None, up: str | None) -> list[str]:
    """The `defmove apply` / `batch` options that give a clip the same unit and up axis."""
    out = []
    if units:
        out += ["--clip-units", units]
    if up:
        out.append(f"--up={up}")
    return out


class ClipOrientation(QObject):
    """The menu, its two places (status bar, View menu) and what a choice does."""

    def __init__(self, window: MainWindow):
        super().__init__(window)
        self.w, self.doc = window, window.doc
        self.menu = QMenu(MENU_TITLE.replace("&", ""), window)
        self.menu.setObjectName("clip_orientation_menu")
        self.menu.setToolTipsVisible(True)
        self.up_actions = self._section("Up axis", ["auto", *UP_AXES], self._up_text, self.set_up)
        self.unit_actions = self._section(
            "Units", ["auto", *UNIT_METRES], self._unit_text, self.set_units
        )
        window.status.units_label.setMenu(self.menu)
        view_menu = window_menu(window, "View")
        if view_menu is not None:
            view_menu.addSeparator()
            self.view_menu_action = view_menu.addMenu(self.menu)
            self.view_menu_action.setText(MENU_TITLE)
        window.doc.subscribe(self._on_doc)
        self._on_doc("clip")

    def _section(self, title, keys, text, slot) -> dict[str, QAction]:
        self.menu.addSection(title)
        group = QActionGroup(self.menu)
        group.setExclusive(True)
        actions = {}
        for key in keys:
            a = QAction(text(key), self.menu)
            a.setCheckable(True)
            a.setData(key)
            a.triggered.connect(lambda _c=False, key=key: slot(None if key == "auto" else key))
            group.addAction(a)
            self.menu.addAction(a)
            actions[key] = a
        return actions

    def _up_text(self, key: str) -> str:
        return "Detected" if key == "auto" else f"{UP_LABELS[key]} up"

    def _unit_text(self, key: str) -> str:
        return "Detected" if key == "auto" else UNIT_LABELS[key]

    # ------------------------------------------------------------------ showing
    def _on_doc(self, event: str) -> None:
        if event != "clip" or self.doc.clip is None:
            return
        units = self.w.view_link.units or self.doc.units()
        detected = self.doc.clip_units_choice is None and self.doc.clip_up_choice is None
        how = ("detected: " if detected else "chosen for this file: ") + units.reason
        self.w.status.show_units(units.name, units.up, how)
        self.up_actions[self.doc.clip_up_choice or "auto"].setChecked(True)
        self.unit_actions[self.doc.clip_units_choice or "auto"].setChecked(True)
        # What detection says, whatever is chosen (cached: no new pass over the motion).
        doc = self.doc
        up = clip_units(doc.clip, doc.units_override, None).up
        unit = clip_units(doc.clip, doc.clip_units_override, doc.up_override).name
        self.up_actions["auto"].setText(f"Detected ({UP_LABELS[up]} up)")
        self.unit_actions["auto"].setText(f"Detected ({unit})")

    # ------------------------------------------------------------------ choosing
    def set_up(self, up: str | None) -> bool:
        return self.choose(self.doc.clip_units_choice, up)

    def set_units(self, units: str | None) -> bool:
        return self.choose(units, self.doc.clip_up_choice)

    def choose(self, units: str | None, up: str | None) -> bool:
        """Give the open clip `units` and `up` (None: detected), remember them for its file,
        and show and solve it so. False (and a message) if the set does not fit that way."""
        doc = self.doc
        if doc.clip is None:
            return False
        commit_typed_field()  # into the set bound again, else the reload refills the field
        before = doc.clip_units_choice, doc.clip_up_choice
        if (units, up) == before:
            self._on_doc("clip")
            return True
        doc.clip_units_choice, doc.clip_up_choice = units, up
        try:
            bound = doc.bind(doc.cset)
        except InputError as exc:
            doc.clip_units_choice, doc.clip_up_choice = before
            self._on_doc("clip")
            self.w.show_error("The constraint set does not fit these units", str(exc))
            return False
        if doc.clip_path:
            self.w.settings.set_clip_orientation(doc.clip_path, units, up)
        frame, selection = doc.frame, doc.selection
        doc.load(doc.clip, doc.cset, clip_path=doc.clip_path, set_path=doc.set_path, bound=bound)
        doc.set_frame(frame)
        doc.select(joint=selection.joint, constraint=selection.constraint, goal=selection.goal)
        options = " ".join(command_line_options(units, up)) or "detected units and up axis"
        self.w.status.tell(f"Clip shown with {options} (remembered for this file)", 6000)
        return True
