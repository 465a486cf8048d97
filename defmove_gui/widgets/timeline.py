"""The timeline: transport, a ruler to scrub, one row per goal coloured by its activity.

Rows live in a pyqtgraph plot whose x axis is time in seconds (frames on the top axis) and whose
y axis counts rows downwards. Each goal row is one `ImageItem` (1 pixel per frame, RGBA from
`activity_rgba`), with four handles at t0..t3. A handle drag is reported as started / moved /
finished so the window can show it live and push one undo command at the end. The frame cursor
and playback move `Document.frame` directly: moving the cursor is not an edit.
"""

from __future__ import annotations

import time

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, QSignalBlocker, Qt, QTimer, Signal
from PySide6.QtGui import QBrush, QColor, QPainter, QPen
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QGraphicsItem,
    QGraphicsRectItem,
    QHBoxLayout,
    QLabel,
    QSpinBox,
    QStyle,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.colors import activity_rgba
from defmove_gui.commands import ordered_timing
from defmove_gui.document import Document
from solver.goals import activity

AXIS_WIDTH = 190  # room for "name · P1 · kind" row labels; the error plot uses the same
RULER = 0.7  # height of the ruler band above the first row, in rows
SPEEDS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0)


class FrameAxis(pg.AxisItem):
    """An axis over seconds that labels frame numbers."""

    def __init__(self, orientation: str = "top"):
        super().__init__(orientation)
        self.frame_time = 1.0

    def tickStrings(self, values, scale, spacing):  # noqa: N802 - pyqtgraph API
        return [str(round(v / self.frame_time)) for v in values]


class ScrubViewBox(pg.ViewBox):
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
            self._timeline.select_row_at(p.y())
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


class Timeline(QWidget):
    """Transport, ruler and goal rows. See the module docstring.

    Signals: `goalSelected(c, g)` (double click on a row), `timingDragStarted(c, g)`,
    `timingDragMoved(c, g, timing)` and `timingDragFinished(c, g, timing)` with `timing` a
    4-tuple of seconds in order.
    """

    goalSelected = Signal(int, int)  # noqa: N815 - Qt signal name
    timingDragStarted = Signal(int, int)  # noqa: N815 - Qt signal name
    timingDragMoved = Signal(int, int, tuple)  # noqa: N815 - Qt signal name
    timingDragFinished = Signal(int, int, tuple)  # noqa: N815 - Qt signal name
    playingChanged = Signal(bool)  # noqa: N815 - Qt signal name

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        self.rows: list[tuple[int, int]] = []
        self._row_items: list[pg.ImageItem] = []
        self._handles: list[list[TimingHandle]] = []
        self._drag: tuple[int, int, tuple[float, float, float, float]] | None = None
        self.speed = 1.0
        self._shown_duration = -1.0
        self._drag_timing: tuple[float, float, float, float] | None = None
        self._build()
        self._timer = QTimer(self)
        self._timer.setTimerType(Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._tick)
        self._play_origin = (0.0, 0)
        doc.subscribe(self._on_doc)
        self.refresh_all()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 2, 4, 2)
        layout.setSpacing(2)
        bar = QHBoxLayout()
        bar.setSpacing(3)

        icons = QStyle.StandardPixmap

        def button(icon: QStyle.StandardPixmap, tip: str, slot) -> QToolButton:
            b = QToolButton(self)
            b.setIcon(self.style().standardIcon(icon))
            b.setToolTip(tip)
            b.setAutoRaise(True)
            b.clicked.connect(slot)
            bar.addWidget(b)
            return b

        self.first_button = button(
            icons.SP_MediaSkipBackward, "Go to the first frame (Home)", self.go_first
        )
        self.back_button = button(
            icons.SP_MediaSeekBackward,
            "Step back one frame (←; Shift+← for ten)",
            lambda: self.step(-1),
        )
        self.play_button = button(icons.SP_MediaPlay, "Play or pause (Space)", self.toggle_play)
        self.play_button.setCheckable(True)
        self.forward_button = button(
            icons.SP_MediaSeekForward,
            "Step forward one frame (→; Shift+→ for ten)",
            lambda: self.step(1),
        )
        self.last_button = button(
            icons.SP_MediaSkipForward, "Go to the last frame (End)", self.go_last
        )
        self.loop_box = QCheckBox("loop", self)
        self.loop_box.setChecked(True)
        self.loop_box.setToolTip("Play the clip round and round instead of stopping at the end")
        bar.addWidget(self.loop_box)
        self.speed_box = QComboBox(self)
        for s in SPEEDS:
            self.speed_box.addItem(f"{s:g}×", s)
        self.speed_box.setCurrentIndex(SPEEDS.index(1.0))
        self.speed_box.setToolTip("Playback speed: slow it down to study a fast move")
        self.speed_box.currentIndexChanged.connect(self._speed_changed)
        bar.addWidget(self.speed_box)
        bar.addSpacing(12)
        bar.addWidget(QLabel("frame", self))
        self.frame_box = QSpinBox(self)
        self.frame_box.setToolTip("The current frame; type a number to jump there")
        self.frame_box.setKeyboardTracking(False)
        self.frame_box.valueChanged.connect(self.doc.set_frame)
        bar.addWidget(self.frame_box)
        self.count_label = QLabel("/ 0", self)
        bar.addWidget(self.count_label)
        self.time_label = QLabel("0.000 s", self)
        self.time_label.setToolTip("Time of the current frame from the start of the clip")
        self.time_label.setMinimumWidth(70)
        bar.addWidget(self.time_label)
        bar.addStretch(1)
        hint = QLabel("double-click a row to select its goal · drag the handles to retime", self)
        hint.setStyleSheet("color: #8a8f98;")
        bar.addWidget(hint)
        layout.addLayout(bar)

        self.frame_axis = FrameAxis("top")
        self.view_box = ScrubViewBox(self)
        self.plot = pg.PlotWidget(viewBox=self.view_box, axisItems={"top": self.frame_axis})
        self.plot.setToolTip("Click or drag to scrub; double-click a row to select its goal")
        self.plot.setBackground(QColor(30, 31, 34))
        pi = self.plot.getPlotItem()
        pi.showAxis("top")
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.getAxis("bottom").setLabel("time", units="s")
        pi.getAxis("left").setWidth(AXIS_WIDTH)
        self.view_box.invertY(True)
        self.view_box.setMouseEnabled(x=False, y=False)
        self.view_box.setDefaultPadding(0.0)
        self._ruler = QGraphicsRectItem()
        self._ruler.setBrush(QBrush(QColor(48, 50, 56)))
        self._ruler.setPen(QPen(Qt.PenStyle.NoPen))
        self._ruler.setZValue(-10)
        self.plot.addItem(self._ruler)
        self._selected_rect = QGraphicsRectItem()
        # An outline above the row's colours (which would hide a fill), below the handles.
        self._selected_rect.setBrush(QBrush(Qt.BrushStyle.NoBrush))
        self._selected_rect.setPen(pg.mkPen(QColor(120, 190, 255), width=2, cosmetic=True))
        self._selected_rect.setZValue(10)
        self.plot.addItem(self._selected_rect)
        self.cursor = pg.InfiniteLine(
            angle=90,
            movable=True,
            pen=pg.mkPen(QColor(255, 210, 80), width=2),
            hoverPen=pg.mkPen(QColor(255, 240, 160), width=3),
        )
        self.cursor.setZValue(30)
        self.cursor.sigDragged.connect(lambda line: self.scrub_to(line.value()))
        self.plot.addItem(self.cursor)
        layout.addWidget(self.plot, 1)

    # ------------------------------------------------------------------ model -> view
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self.stop()
            self.refresh_all()
        elif event == "set":
            self.refresh_rows()
        elif event == "frame":
            self.refresh_cursor()
        elif event == "selection":
            self.refresh_selection()

    def refresh_all(self) -> None:
        doc = self.doc
        n = doc.n_frames
        with QSignalBlocker(self.frame_box):
            self.frame_box.setRange(0, max(n - 1, 0))
        self.count_label.setText(f"/ {max(n - 1, 0)}")
        self.frame_axis.frame_time = doc.frame_time
        self.refresh_rows()
        self.refresh_cursor()

    def row_order(self) -> list[tuple[int, int]]:
        """(constraint, goal) per row: constraints by priority (then file order), goals in
        order."""
        cs = self.doc.cset.constraints
        order = sorted(range(len(cs)), key=lambda k: (cs[k].priority, k))
        return [(k, g) for k in order for g in range(len(cs[k].goals))]

    def refresh_rows(self) -> None:
        """Rows for the set's goals. When the rows are the same goals as before (a value or a
        timing changed), the items are updated in place, so a handle being dragged survives."""
        doc = self.doc
        rows = self.row_order() if doc.has_clip else []
        times = doc.clip.times if doc.clip is not None else np.zeros(0)
        dt = doc.frame_time
        duration = max(doc.n_frames * dt, dt)
        same = rows == self.rows and len(self._row_items) == len(rows)
        if not same:
            for item in self._row_items:
                self.plot.removeItem(item)
            for handles in self._handles:
                for h in handles:
                    self.plot.removeItem(h)
            self._row_items, self._handles = [], []
        self.rows = rows
        ticks = []
        for r, (k, g) in enumerate(rows):
            c = doc.cset.constraints[k]
            goal = c.goals[g]
            if same:
                item = self._row_items[r]
                item.setImage(self._row_image(goal.timing, times))
            else:
                item = pg.ImageItem(self._row_image(goal.timing, times))
                self.plot.addItem(item)
                self._row_items.append(item)
                self._handles.append([TimingHandle(self, r, which) for which in range(4)])
                for h in self._handles[r]:
                    self.plot.addItem(h)
            item.setRect(QRectF(-dt / 2, r + 0.12, duration, 0.76))
            item.setToolTip(self._row_tip(k, g))
            for which, h in enumerate(self._handles[r]):
                h.setPos(goal.timing[which], r + 0.5)
            label = f"{c.name} · P{c.priority} · {goal.kind}"
            ticks.append((r + 0.5, label if len(c.goals) == 1 else f"{label} {g + 1}"))
        self.plot.getPlotItem().getAxis("left").setTicks([ticks, []])
        if not same or self._shown_duration != duration:
            self._shown_duration = duration
            n_rows = max(len(rows), 1)
            self._ruler.setRect(QRectF(-dt / 2 - duration, -RULER, 3 * duration, RULER))
            vb = self.view_box
            vb.enableAutoRange(x=False, y=False)
            # Limits first: a range set under the previous clip's limits would be clipped.
            vb.setLimits(xMin=-dt / 2 - duration * 0.02, xMax=duration * 1.02)
            vb.setRange(xRange=(-dt / 2, duration - dt / 2), yRange=(-RULER, n_rows), padding=0.0)
            self.plot.setMinimumHeight(int(60 + 24 * n_rows))
        self.refresh_selection()

    def _row_image(self, timing, times: np.ndarray) -> np.ndarray:
        """(F, 1, 4) uint8: the activity colour per frame, fainter where the goal is off."""
        a = activity(times, tuple(timing)) if times.size else np.zeros(1)
        rgba = activity_rgba(a)
        rgba[:, 3] = 0.22 + 0.78 * np.asarray(a)
        return (rgba[:, None, :] * 255).astype(np.uint8)

    def _row_tip(self, k: int, g: int) -> str:
        goal = self.doc.cset.constraints[k].goals[g]
        t = ", ".join(f"{x:.3f}" for x in goal.timing)
        return (
            f"{self.doc.cset.constraints[k].name}: {goal.kind} goal in {goal.frame}, "
            f"timing [{t}] s. Green: off, red: fully on. Double-click to select."
        )

    def refresh_cursor(self) -> None:
        doc = self.doc
        with QSignalBlocker(self.frame_box):
            self.frame_box.setValue(doc.frame)
        self.time_label.setText(f"{doc.time:.3f} s")
        self.cursor.blockSignals(True)
        self.cursor.setValue(doc.time)
        self.cursor.blockSignals(False)

    def refresh_selection(self) -> None:
        s = self.doc.selection
        try:
            r = self.rows.index((s.constraint, s.goal))
        except ValueError:
            self._selected_rect.setVisible(False)
            return
        dt = self.doc.frame_time
        self._selected_rect.setRect(QRectF(-dt / 2, r + 0.06, self.doc.n_frames * dt, 0.88))
        self._selected_rect.setVisible(True)

    def show_drag_timing(self, row: int, timing) -> None:
        """Redraw one row for a timing being dragged (before the command exists)."""
        if not 0 <= row < len(self._row_items) or self.doc.clip is None:
            return
        self._row_items[row].setImage(self._row_image(timing, self.doc.clip.times))
        for which, h in enumerate(self._handles[row]):
            h.setPos(timing[which], row + 0.5)

    # ------------------------------------------------------------------ mouse
    def scrub_to(self, t: float) -> None:
        if self.doc.has_clip:
            self.doc.set_frame(round(t / self.doc.frame_time))

    def select_row_at(self, y: float) -> None:
        r = int(np.floor(y))
        if 0 <= r < len(self.rows):
            self.goalSelected.emit(*self.rows[r])

    def handle_drag_started(self, row: int, which: int) -> None:
        k, g = self.rows[row]
        self._drag = (k, g, self.doc.cset.constraints[k].goals[g].timing)
        self.timingDragStarted.emit(k, g)

    def handle_dragged(self, row: int, which: int, t: float, snap: bool = True) -> None:
        if self._drag is None:
            return
        k, g, start = self._drag
        if snap:
            t = round(t / self.doc.frame_time) * self.doc.frame_time
        timing = list(start)
        timing[which] = t
        new = ordered_timing(timing, moved=which)
        self._drag_timing = new
        self.show_drag_timing(row, new)
        self.timingDragMoved.emit(k, g, new)

    def handle_drag_finished(self, row: int, which: int) -> None:
        if self._drag is None:
            return
        k, g, start = self._drag
        self._drag = None
        timing, self._drag_timing = self._drag_timing or start, None
        self.timingDragFinished.emit(k, g, timing)

    # ------------------------------------------------------------------ transport
    @property
    def playing(self) -> bool:
        return self._timer.isActive()

    def toggle_play(self) -> None:
        if self.playing:
            self.stop()
        else:
            self.play()

    def play(self) -> None:
        if not self.doc.has_clip or self.doc.n_frames < 2:
            return
        if self.doc.frame >= self.doc.n_frames - 1 and not self.loop_box.isChecked():
            self.doc.set_frame(0)
        self._play_origin = (time.monotonic(), self.doc.frame)
        self._timer.start(max(1, int(1000 * self.doc.frame_time / self.speed / 2)))
        self._set_play_button(True)

    def stop(self) -> None:
        self._timer.stop()
        self._set_play_button(False)

    def _set_play_button(self, playing: bool) -> None:
        with QSignalBlocker(self.play_button):
            self.play_button.setChecked(playing)
        pixmaps = QStyle.StandardPixmap
        icon = pixmaps.SP_MediaPause if playing else pixmaps.SP_MediaPlay
        self.play_button.setIcon(self.style().standardIcon(icon))
        self.playingChanged.emit(playing)

    def _tick(self) -> None:
        # Frames follow the wall clock, so playback keeps real time even when a redraw is slow.
        t0, f0 = self._play_origin
        n = self.doc.n_frames
        f = f0 + int((time.monotonic() - t0) * self.speed / self.doc.frame_time)
        if f >= n:
            if self.loop_box.isChecked():
                f %= n
            else:
                f = n - 1
                self.stop()
        self.doc.set_frame(f)

    def _speed_changed(self, index: int) -> None:
        self.speed = float(self.speed_box.itemData(index))
        if self.playing:
            self.play()

    def step(self, delta: int) -> None:
        self.stop()
        self.doc.set_frame(self.doc.frame + delta)

    def go_first(self) -> None:
        self.stop()
        self.doc.set_frame(0)

    def go_last(self) -> None:
        self.stop()
        self.doc.set_frame(self.doc.n_frames - 1)
