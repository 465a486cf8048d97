"""The View menu's camera presets and palette: front / side / top / camera views on the numpad
(Blender's 1, 3, 7 and 0; Ctrl with them for the opposite side is not offered) and the
colour-blind-safe activity colours, remembered between runs."""

from __future__ import annotations

from typing import TYPE_CHECKING

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QMenu

from defmove_gui import colors

if TYPE_CHECKING:
    from defmove_gui.main_window import MainWindow

PALETTE_KEY = "view/activity_palette"
Key, Mod = Qt.Key, Qt.KeyboardModifier

# (preset, menu text, keypad key, tooltip)
PRESET_ACTIONS = (
    ("front", "&Front view", Key.Key_1, "Look at the character from the front (numpad 1)"),
    ("side", "&Side view", Key.Key_3, "Look at the character's right side (numpad 3)"),
    ("top", "&Top view", Key.Key_7, "Look down on the character from above (numpad 7)"),
    ("camera", "&Camera view", Key.Key_0, "The three-quarter view from front left (numpad 0)"),
)


class ViewActions:
    """`preset_actions[name]` for each camera preset, `palette_action` (checkable)."""

    def __init__(self, w: MainWindow):
        self._w = w
        self.preset_actions: dict[str, QAction] = {}
        for name, text, key, tip in PRESET_ACTIONS:
            a = QAction(text, w)
            a.setToolTip(tip)
            a.setStatusTip(tip)
            a.setShortcut(QKeySequence(key.value | Mod.KeypadModifier.value))
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
            a.triggered.connect(lambda _checked=False, n=name: w.view.set_view_preset(n))
            w.addAction(a)
            self.preset_actions[name] = a
        self.palette_action = QAction("Colour-&blind-safe activity colours", w)
        self.palette_action.setCheckable(True)
        tip = "Activity from blue (off) to yellow (fully on) instead of green to red"
        self.palette_action.setToolTip(tip)
        self.palette_action.setStatusTip(tip)
        saved = str(w.settings.q.value(PALETTE_KEY, "default") or "default")
        if saved not in colors.ACTIVITY_PALETTES:
            saved = "default"
        colors.set_activity_palette(saved)
        self.palette_action.setChecked(saved == "colorblind")
        self.palette_action.toggled.connect(self.set_colorblind)
        w.addAction(self.palette_action)

    def set_colorblind(self, on: bool) -> None:
        """Switch the activity palette everywhere it is drawn, and remember it."""
        name = "colorblind" if on else "default"
        colors.set_activity_palette(name)
        self._w.settings.q.setValue(PALETTE_KEY, name)
        self._w.view_link.refresh_view()
        self._w.timeline.refresh_rows()

    def fill(self, menu: QMenu) -> None:
        for a in self.preset_actions.values():
            menu.addAction(a)
        menu.addSeparator()
        menu.addAction(self.palette_action)
        menu.addSeparator()
