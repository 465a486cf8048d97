"""Each constraint's error over time, one line per constraint, coloured by its priority level.

A met constraint lies on zero; a low-priority constraint that gives way to a higher one rises
where it does. The x axis is linked to the timeline's, so both scroll and zoom together.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QVBoxLayout, QWidget

from defmove_gui.colors import priority_color
from defmove_gui.document import Document

AXIS_WIDTH = 190  # the same as the timeline's, so both time axes line up


def level_index(priorities: list[int]) -> dict[int, int]:
    """priority -> 0-based level index (1 and 3 in a set with priorities {1, 3} are 0 and 1)."""
    return {p: i for i, p in enumerate(sorted(set(priorities)))}


class ErrorPlot(QWidget):
    """Per-constraint error curves of the document's current solution."""

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 0, 4, 2)
        self.plot = pg.PlotWidget()
        self.plot.setBackground(QColor(30, 31, 34))
        self.plot.setToolTip(
            "Distance between each effector and its goal over time, in the "
            "set's units. A constraint that is met lies on zero; one that "
            "gives way to a higher priority rises."
        )
        pi = self.plot.getPlotItem()
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.getViewBox().setMouseEnabled(x=False, y=False)
        # x follows the timeline (linked), only y fits the curves.
        pi.getViewBox().enableAutoRange(x=False, y=True)
        pi.getAxis("left").setWidth(AXIS_WIDTH)
        pi.showGrid(x=False, y=True, alpha=0.15)
        pi.getAxis("left").setLabel("error")
        self._unit = ""
        self.legend = pi.addLegend(offset=(-10, 2), labelTextSize="8pt", brush=(30, 31, 34, 200))
        self.cursor = pg.InfiniteLine(angle=90, pen=pg.mkPen(QColor(255, 210, 80, 160)))
        self.plot.addItem(self.cursor)
        layout.addWidget(self.plot)
        self.curves: list[pg.PlotDataItem] = []
        self._built_for: tuple = ()
        # Solutions arrive chunk by chunk; redraw at most every 50 ms.
        self._throttle = QTimer(self)
        self._throttle.setSingleShot(True)
        self._throttle.setInterval(50)
        self._throttle.timeout.connect(self.refresh_data)
        doc.subscribe(self._on_doc)
        self.rebuild()

    def _on_doc(self, event: str) -> None:
        if event == "clip" or (event == "set" and self._key() != self._built_for):
            self.rebuild()
        elif event == "solution" and not self._throttle.isActive():
            self._throttle.start()
        elif event == "frame":
            self.cursor.setValue(self.doc.time)

    def set_unit(self, unit: str) -> None:
        """The length unit the errors are in (the set's), shown on the axis."""
        if unit != self._unit:
            self._unit = unit
            self.plot.getPlotItem().getAxis("left").setLabel(f"error ({unit})" if unit else "error")

    def _key(self) -> tuple:
        """What the curves depend on: names and priorities (a goal edit keeps them)."""
        return tuple((c.name, c.priority) for c in self.doc.cset.constraints)

    def rebuild(self) -> None:
        """New curves for the set's constraints (names, colours)."""
        self._built_for = self._key()
        for c in self.curves:
            self.plot.removeItem(c)
        self.legend.clear()
        self.curves = []
        cs = self.doc.cset.constraints
        levels = level_index([c.priority for c in cs])
        for c in cs:
            r, g, b = priority_color(levels[c.priority])
            style = Qt.PenStyle.SolidLine if levels[c.priority] < 6 else Qt.PenStyle.DashLine
            pen = pg.mkPen(QColor.fromRgbF(r, g, b), width=1.6, style=style)
            curve = self.plot.plot([], [], pen=pen, name=f"{c.name} · P{c.priority}")
            self.curves.append(curve)
        self.refresh_data()

    def refresh_data(self) -> None:
        doc = self.doc
        if doc.clip is None:
            return
        times = doc.clip.times
        errors = doc.errors
        for k, curve in enumerate(self.curves):
            if k < errors.shape[1]:
                curve.setData(times, np.asarray(errors[:, k]))
        self.cursor.setValue(doc.time)
