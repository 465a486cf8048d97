"""The state of a goal drag in the 3D view, and the X / Y / Z keys that limit it to an axis.

Pure numpy and Qt key codes, no widget: `SkeletonView` feeds it rays from its camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyqtgraph.Qt import QtCore

from defmove_gui.viewport import picking

Qt = QtCore.Qt
AXIS_KEYS = {Qt.Key.Key_X: 0, Qt.Key.Key_Y: 1, Qt.Key.Key_Z: 2}


@dataclass
class GoalDrag:
    """A goal grabbed by the left button; `started` once the mouse has moved far enough."""

    constraint: int
    goal: int
    press_xy: tuple[float, float]
    start_display: np.ndarray  # (3,) the goal where it was grabbed, display frame
    grab_offset: np.ndarray  # (3,) goal minus the first plane hit, so it does not jump
    forward: np.ndarray  # (3,) camera forward at the press: the drag plane's normal
    started: bool = False
    current_display: np.ndarray | None = None

    def position(
        self, origin: np.ndarray, direction: np.ndarray, axis: np.ndarray | None
    ) -> np.ndarray:
        """(3,) display-frame goal for the mouse ray (origin, direction): on the plane through
        the grabbed goal facing the camera, or on the line along `axis` (3,) through it."""
        hit = picking.drag_on_camera_plane(self.start_display, origin, direction, self.forward)
        p = hit + self.grab_offset
        if axis is not None:
            p = picking.constrain_to_axis(self.start_display, p, axis)
        return p


@dataclass
class AxisKeys:
    """X / Y / Z held down (the last pressed wins); Shift reuses the last axis used."""

    held: list[int] = field(default_factory=list)
    last: int | None = None

    def press(self, key: int, auto_repeat: bool) -> bool:
        """True when `key` is an axis key (handled)."""
        if key not in AXIS_KEYS:
            return False
        if not auto_repeat:
            self.release(key, False)
            self.held.append(AXIS_KEYS[key])
        return True

    def release(self, key: int, auto_repeat: bool) -> bool:
        if key not in AXIS_KEYS or auto_repeat:
            return False
        if AXIS_KEYS[key] in self.held:
            self.held.remove(AXIS_KEYS[key])
        return True

    def clear(self) -> None:
        self.held.clear()

    def axis(self, modifiers: QtCore.Qt.KeyboardModifier) -> int | None:
        """The axis (0, 1, 2) a drag keeps to now, remembered as the last one used; or None."""
        if self.held:
            axis: int | None = self.held[-1]
        elif modifiers & Qt.KeyboardModifier.ShiftModifier:
            axis = self.last
        else:
            axis = None
        if axis is not None:
            self.last = axis
        return axis
