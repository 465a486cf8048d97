"""The timeline's graphics items: a frame-numbered axis, a view box that scrubs, the goal bars
(a whole bar drags to shift its timing) and the t0..t3 handles.

Each item reports to its `Timeline` (`scrub_to`, `select_row_at`, `handle_drag_*`,
`bar_drag_*`), which owns the state of a drag; the items only turn mouse events into times.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt
from PySide6.QtGui import QBrush, QColor, QPainter, QPainterPath, QPen
from PySide6.QtWidgets import QGraphicsItem

from defmove_gui.widgets.linked_view import ScreenViewBox

if TYPE_CHECKING:
    from defmove_gui.widgets.timeline import Timeline


class FrameAxis(pg.AxisItem):
    """An axis over seconds that labels frame numbers."""

    def __init__(self, orientation: str = "top"):
        super().__init__(orientation)
        self.frame_time = 1.0

    def tickSpacing(self, minVal, maxVal, size):  # noqa: N802 - pyqtgraph API
        """pyqtgraph's spacings rounded up to whole frames (1, 2, 5, 10, 20, ... frames), so
        no two ticks carry the same frame number on a short clip."""
        out: list[tuple[float, float]] = []
        for spacing, _offset in super().tickSpacing(minVal, maxVal, size):
            frames = nice_ceil(spacing / self.frame_time)
            level = (frames * self.frame_time, 0.0)
            if level not in out:
                out.append(level)
        return out

    def tickStrings(self, values, scale, spacing):  # noqa: N802 - pyqtgraph API
        return [str(round(v / self.frame_time)) for v in values]


def nice_ceil(x: float) -> int:
    """The smallest of 1, 2, 5, 10, 20, 50, ... that is >= x."""
    n = 1
    while True:
        for m in (1, 2, 5):
            if m * n >= x - 1e-9:
                return m * n
        n *= 10


class ScrubViewBox(ScreenViewBox):
    """A view box where a left click or drag on the background moves the frame cursor and a
    double click selects the row under the mouse."""

    def __init__(self, timeline: Timeline):
        super().__init__()
        self._timeline = timeline

    def mouseClickEvent(self, ev):  # noqa: N802 - Qt API
        if ev.button() != Qt.MouseButton.LeftButton:
            super().mouseClickEvent(ev)
            return
        ev.accept()
        p = self.mapSceneToView(ev.scenePos())
        if ev.double():
            self._timeline.select_row_at(p.y(), p.x())
        else:
            self._timeline.scrub_to(p.x())

    def mouseDragEvent(self, ev, axis=None):  # noqa: N802 - Qt API
        if ev.button() != Qt.MouseButton.LeftButton:
            super().mouseDragEvent(ev, axis)
            return
        ev.accept()
        self._timeline.scrub_to(self.mapSceneToView(ev.scenePos()).x())


class TimingHandle(pg.GraphicsObject):
    """A handle at one of a goal's t0..t3, drawn a constant size in pixels."""

    W, H = 7.0, 16.0

    def __init__(self, timeline: Timeline, row: int, which: int):
        super().__init__()
        self.timeline, self.row, self.which = timeline, row, which
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
        self.setZValue(20)
        self.setCursor(Qt.CursorShape.SizeHorCursor)
        names = (
            "start of the ease-in (t0)",
            "goal fully on (t1)",
            "start of the release (t2)",
            "goal fully off (t3)",
        )
        self.setToolTip(
            f"Drag to move the {names[which]}; handles keep their order. "
            "Hold Shift to leave the frame grid."
        )
        self._hover = False

    def boundingRect(self):  # noqa: N802 - Qt API
        return QRectF(-self.W / 2 - 1, -self.H / 2 - 1, self.W + 2, self.H + 2)

    def paint(self, p: QPainter, *args):
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.setPen(QPen(QColor(20, 20, 24), 1.2))
        p.setBrush(QBrush(QColor(255, 255, 255) if self._hover else QColor(215, 220, 230)))
        p.drawRoundedRect(QRectF(-self.W / 2, -self.H / 2, self.W, self.H), 2, 2)

    def hoverEvent(self, ev):  # noqa: N802 - pyqtgraph API
        if not ev.isExit() and ev.acceptDrags(Qt.MouseButton.LeftButton):
            self._hover = True
        else:
            self._hover = False
        self.update()

    def mouseDragEvent(self, ev):  # noqa: N802 - pyqtgraph API
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        x = self.getViewBox().mapSceneToView(ev.scenePos()).x()
        free = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        if ev.isStart():
            self.timeline.handle_drag_started(self.row, self.which)
        self.timeline.handle_dragged(self.row, self.which, x, snap=not free)
        if ev.isFinish():
            self.timeline.handle_drag_finished(self.row, self.which)


class GoalBar(pg.ImageItem):
    """One goal's row of activity colours; dragging it between t0 and t3 shifts the goal's four
    times together (a press outside them is left to the view box, which scrubs). On a row shared
    with other goals' bars (`set_span`), the bar's mouse area is only its own [t0, t3]."""

    def __init__(self, timeline: Timeline, row: int, image):
        super().__init__(image)
        self.timeline, self.row = timeline, row
        self._dragging = False
        self._handle: TimingHandle | None = None
        self._span: tuple[float, float] | None = None

    def set_span(self, span: tuple[float, float] | None) -> None:
        """The bar's mouse area along x in image pixels (None: the whole image)."""
        self._span = span

    def shape(self) -> QPainterPath:  # what the mouse and the tooltips hit (Qt API)
        if self._span is None:
            return super().shape()
        path = QPainterPath()
        a, b = self._span
        path.addRect(QRectF(a, 0.0, max(b - a, 0.0), float(self.height() or 1)))
        return path

    def hoverEvent(self, ev):  # noqa: N802 - pyqtgraph API
        """The tooltip follows the mouse: the goal's activity at the frame under it."""
        vb = self.getViewBox()
        if ev.isExit() or vb is None or not 0 <= self.row < len(self.timeline.rows):
            return
        t = vb.mapSceneToView(ev.scenePos()).x()
        self.setToolTip(self.timeline.row_hover_tip(self.row, t))

    def mouseDragEvent(self, ev):  # noqa: N802 - pyqtgraph API
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        if self._handle is not None:  # a handle's drag that Qt's hit test gave the bar
            self._handle.mouseDragEvent(ev)
            if ev.isFinish():
                self._handle = None
            return
        vb = self.getViewBox()
        x = vb.mapSceneToView(ev.scenePos()).x()
        if ev.isStart():
            handle = self.timeline.handle_near(self.row, ev.buttonDownScenePos())
            if handle is not None:
                # Qt finds a transform-ignoring item only within a pixel or two of its
                # position, not over its whole drawn box: the press is the handle's
                self._handle = handle
                handle.mouseDragEvent(ev)
                return
            x0 = vb.mapSceneToView(ev.buttonDownScenePos()).x()
            if not self.timeline.bar_contains(self.row, x0):
                ev.ignore()
                return
            self._dragging = True
            self.timeline.bar_drag_started(self.row, x0)
        if not self._dragging:
            ev.ignore()
            return
        ev.accept()
        free = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        self.timeline.bar_dragged(x, snap=not free)
        if ev.isFinish():
            self._dragging = False
            self.timeline.bar_drag_finished()
