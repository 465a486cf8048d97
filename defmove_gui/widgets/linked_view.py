"""A pyqtgraph view box whose time axis lines up with the views it is linked to wherever its
plot sits in its window.

pyqtgraph aligns x-linked views by their screen geometry, but 0.14's `ViewBox.screenGeometry`
adds the plot widget's position in its parent twice (`v.mapToGlobal(v.pos())`): two linked plots
line up only while both widgets sit at the same place in their parents. The error plot has its
legend to the left of its plot, the timeline its plot alone: with pyqtgraph's geometry the error
plot's times were shifted by the legend's width (0.9 s on the demo). The timeline's and the
error plot's view boxes are this class.
"""

from __future__ import annotations

import pyqtgraph as pg
from PySide6.QtCore import QPoint, QRect


class ScreenViewBox(pg.ViewBox):
    def screenGeometry(self) -> QRect | None:  # noqa: N802 - pyqtgraph API
        """The view box's rectangle in global screen pixels."""
        v = self.getViewWidget()
        if v is None:
            return None
        rect = v.mapFromScene(self.sceneBoundingRect()).boundingRect()
        return rect.translated(v.mapToGlobal(QPoint(0, 0)))
