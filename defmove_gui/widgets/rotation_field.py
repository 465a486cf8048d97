"""An orientation edited as three Euler angles in a chosen order (issue 10).

The file stores a unit quaternion [x, y, z, w]; the animator types angles in degrees in the
order they pick (XYZ, XZY, YXZ, YZX, ZXY, ZYX). The order is intrinsic, as BVH channel lists
are read: with "ZXY" the joint turns about Z first, then about its turned X, then its turned Y
(SciPy's upper-case sequences). The angles typed are shown back as typed while the goal keeps
the quaternion they made (another set of angles for the same orientation would jump about
near gimbal lock); otherwise the quaternion's angles in the chosen order are shown.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PySide6.QtCore import QSignalBlocker, Signal
from PySide6.QtWidgets import QDoubleSpinBox, QHBoxLayout, QWidget
from scipy.spatial.transform import Rotation

from defmove_gui.widgets.inspector_parts import choice

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def euler_degrees(q: Sequence[float], order: str) -> tuple[float, float, float]:
    """Angles (degrees) about order[0], order[1], order[2] (intrinsic) of quaternion q."""
    a = Rotation.from_quat(np.asarray(q, dtype=float)).as_euler(order, degrees=True)
    return (float(a[0]), float(a[1]), float(a[2]))


def quaternion(angles: Sequence[float], order: str) -> tuple[float, float, float, float]:
    """The unit quaternion [x, y, z, w] of intrinsic Euler `angles` (degrees) in `order`."""
    q = Rotation.from_euler(order, np.asarray(angles, dtype=float), degrees=True).as_quat()
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def same_rotation(a: Sequence[float], b: Sequence[float], tol: float = 1e-9) -> bool:
    """True when quaternions a and b are the same orientation (q and -q are)."""
    return abs(abs(float(np.dot(a, b))) - 1.0) < tol


class RotationField(QWidget):
    """An order combo and three angle boxes (degrees). `rotationEdited(tuple)` gives the new
    quaternion [x, y, z, w] when the animator changes an angle, never on `set_rotation`."""

    rotationEdited = Signal(tuple)  # noqa: N815 - Qt signal name

    def __init__(self, tooltip: str = "", parent: QWidget | None = None):
        super().__init__(parent)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        self.order_combo = choice(
            EULER_ORDERS,
            "The order of the three turns: with ZXY the joint turns about Z first, then about "
            "its turned X, then its turned Y (as a BVH channel list reads). Changing the order "
            "shows the same orientation in other angles",
            self,
        )
        self.order_combo.currentIndexChanged.connect(lambda _i: self._show())
        # the animator picked an order (kept); until then the effector's own order is shown
        self.order_chosen = False
        self.order_combo.activated.connect(lambda _i: setattr(self, "order_chosen", True))
        layout.addWidget(self.order_combo)
        self.boxes: list[QDoubleSpinBox] = []
        for _ in range(3):
            box = QDoubleSpinBox(self)
            box.setRange(-360.0, 360.0)
            box.setDecimals(2)
            box.setSingleStep(1.0)
            box.setSuffix("°")
            box.setKeyboardTracking(False)
            box.setMinimumWidth(40)
            box.setButtonSymbols(QDoubleSpinBox.ButtonSymbols.NoButtons)
            box.setToolTip(tooltip)
            box.valueChanged.connect(self._changed)
            layout.addWidget(box, 1)
            self.boxes.append(box)
        self._q: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
        self._typed: tuple[str, tuple[float, ...], tuple[float, ...]] | None = None
        self._label_boxes()

    @property
    def order(self) -> str:
        return self.order_combo.currentText()

    def set_order(self, order: str) -> None:
        self.order_combo.setCurrentIndex(EULER_ORDERS.index(order.upper()))

    def angles(self) -> tuple[float, float, float]:
        return (self.boxes[0].value(), self.boxes[1].value(), self.boxes[2].value())

    def set_rotation(self, q: Sequence[float]) -> None:
        """Show quaternion q (no `rotationEdited`)."""
        self._q = tuple(float(x) for x in q)
        self._show()

    def _label_boxes(self) -> None:
        for box, axis in zip(self.boxes, self.order, strict=True):
            box.setPrefix(f"{axis} ")

    def _show(self) -> None:
        self._label_boxes()
        typed = self._typed
        if typed is not None and typed[0] == self.order and same_rotation(typed[2], self._q):
            angles = typed[1]
        else:
            angles = euler_degrees(self._q, self.order)
        for box, a in zip(self.boxes, angles, strict=True):
            with QSignalBlocker(box):
                box.setValue(float(a))

    def _changed(self, _value: float) -> None:
        angles = self.angles()
        q = quaternion(angles, self.order)
        self._typed = (self.order, angles, q)
        self._q = q
        self.rotationEdited.emit(q)
