"""Three numeric fields (x, y, z) edited as one value."""

from __future__ import annotations

from collections.abc import Sequence

from PySide6.QtCore import QSignalBlocker, Signal
from PySide6.QtWidgets import QDoubleSpinBox, QHBoxLayout, QWidget


class VectorField(QWidget):
    """x, y, z spin boxes. `valueEdited(tuple)` fires when the animator changes a component
    (typing, arrows or the wheel), never when `set_value` refreshes it from the model."""

    valueEdited = Signal(tuple)  # noqa: N815 - Qt signal name

    def __init__(
        self,
        tooltip: str = "",
        decimals: int = 3,
        step: float = 0.01,
        parent: QWidget | None = None,
    ):
        super().__init__(parent)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        self.boxes: list[QDoubleSpinBox] = []
        for axis in "xyz":
            box = QDoubleSpinBox(self)
            box.setRange(-1e7, 1e7)
            box.setDecimals(decimals)
            box.setSingleStep(step)
            box.setPrefix(f"{axis} ")
            box.setKeyboardTracking(False)
            box.setMinimumWidth(40)
            box.setButtonSymbols(QDoubleSpinBox.ButtonSymbols.NoButtons)
            box.setToolTip(f"{tooltip} — {axis.upper()} component" if tooltip else axis)
            box.valueChanged.connect(self._changed)
            layout.addWidget(box)
            self.boxes.append(box)

    def value(self) -> tuple[float, float, float]:
        return (self.boxes[0].value(), self.boxes[1].value(), self.boxes[2].value())

    def set_value(self, v: Sequence[float]) -> None:
        """Show `v` without emitting `valueEdited`."""
        for box, x in zip(self.boxes, v, strict=True):
            with QSignalBlocker(box):
                box.setValue(float(x))

    def set_step(self, step: float) -> None:
        for box in self.boxes:
            box.setSingleStep(step)

    def _changed(self, _value: float) -> None:
        self.valueEdited.emit(self.value())
