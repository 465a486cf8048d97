"""The joint's context menu (the 3D view and the skeleton tree): add a point, orientation, aim
or centre-of-mass constraint on it (issue 10). Non-modal (`popup`), so tests can trigger its
actions like an animator's click."""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QPoint
from PySide6.QtWidgets import QMenu, QWidget

from defmove_gui.commands import CONSTRAINT_KINDS

KIND_TIPS = {
    "point": "Move this joint to goal positions (Ctrl+K)",
    "orientation": "Turn this joint to goal orientations (e.g. a palm flat on a table)",
    "aim": "Point one of this joint's axes at a target (e.g. the head looking at a hand)",
    "centre of mass": "Keep the whole body's centre of mass over its ground path (balance); "
    "needs no joint",
}


def kind_tip(kind: str) -> str:
    """The tooltip of an "add a `kind` constraint" button or action on the selected joint."""
    where = "" if kind == "centre of mass" else " on the selected joint"
    article = "an" if kind[0] in "aeiou" else "a"
    return f"Add {article} {kind} constraint{where}: {KIND_TIPS[kind]}"


def kind_label(kind: str, joint_name: str | None) -> str:
    if kind == "centre of mass":
        return "Add centre-of-mass (balance) constraint"
    return f"Add {kind} constraint on {joint_name}"


def constraint_menu(
    parent: QWidget, joint: int, joint_name: str | None, add: Callable[[int, str], None]
) -> QMenu:
    """A menu whose actions call `add(joint, kind)`; joint kinds are disabled with no joint
    (-1). The actions carry their kind in `data()`."""
    menu = QMenu(parent)
    menu.setObjectName("joint_context_menu")
    menu.setToolTipsVisible(True)
    for kind in CONSTRAINT_KINDS:
        action = menu.addAction(kind_label(kind, joint_name))
        action.setData(kind)
        action.setToolTip(KIND_TIPS[kind])
        action.setEnabled(kind == "centre of mass" or joint >= 0)
        action.triggered.connect(lambda _checked=False, k=kind: add(joint, k))
        if kind == "aim":
            menu.addSeparator()
    return menu


def show_menu(menu: QMenu, global_pos: QPoint | None) -> None:
    if global_pos is not None:
        menu.popup(global_pos)
