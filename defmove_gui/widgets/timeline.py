"""The timeline: the transport (`transport.Transport`) above a ruler to scrub and one row per
goal coloured by its activity; a foot point's constraint (`scene.foot_constraints`: the plant
constraints of Edit › Plant feet…) has one row for all its goals, its contact bars side by side
(foot-contacts.md: one row per foot point).

Rows live in a pyqtgraph plot whose x axis is time in seconds (frames on the top axis) and whose
y axis counts rows downwards (`lanes[r]` is the row bar r is drawn in). Each goal is one
`GoalBar` image (1 pixel per frame, RGBA from
`activity_rgba`), with four handles at t0..t3. Dragging a handle moves one time (they keep
their order); dragging the bar shifts all four, kept inside the clip. Either drag is reported as
started / moved / finished so the window can show it live and push one undo command at the
end, or cancelled (`cancel_drag`). The frame cursor moves `Document.frame` directly: moving the
cursor is not an edit.

Once a solve is complete, the frames where the edit adds a jump (the smoothness measure's
`excess_jumps`: a joint's rotation changing by more than the bound beyond the original's own
jerk, `solver.ik.smoothness`) are marked on the ruler by red triangles; hovering one says which
joints jump and by how much. Hovering a goal row says its activity at that frame.
"""

from __future__ import annotations

import contextlib
import itertools
import threading

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt, QTimer, Signal
from PySide6.QtGui import QBrush, QColor, QFontMetrics, QPen
from PySide6.QtWidgets import (
    QGraphicsRectItem,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.colors import activity_rgba, activity_words
from defmove_gui.commands import ordered_timing
from defmove_gui.document import Document
from defmove_gui.scene import foot_constraints, only_goal_values_differ
from defmove_gui.widgets.timeline_items import FrameAxis, GoalBar, ScrubViewBox, TimingHandle
from defmove_gui.widgets.transport import Transport
from solver.ik.smoothness import edit_smoothness
from solver.sets.goals import activity

AXIS_WIDTH = 190  # room for "name · P1 · kind" row labels; the error plot uses the same
RULER = 0.7  # height of the ruler band above the first row, in rows
JUMP_COLOR = QColor(255, 70, 90)
SMOOTHNESS_DELAY_MS = 200  # after the last solved chunk


class Timeline(QWidget):
    """Transport, ruler and goal rows (`transport` is the playback bar). See the module
    docstring.

    Signals: `goalSelected(c, g)` (double click on a row), `timingDragStarted(c, g)`,
    `timingDragMoved(c, g, timing)` and `timingDragFinished(c, g, timing)` with `timing` a
    4-tuple of seconds in order.
    """

    goalSelected = Signal(int, int)  # noqa: N815 - Qt signal name
    timingDragStarted = Signal(int, int)  # noqa: N815 - Qt signal name
    timingDragMoved = Signal(int, int, tuple)  # noqa: N815 - Qt signal name
    timingDragFinished = Signal(int, int, tuple)  # noqa: N815 - Qt signal name
    _jumpsMeasured = Signal(object, object)  # noqa: N815 - (the solution measured, its jumps)

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        self.rows: list[tuple[int, int]] = []  # (constraint, goal) per bar
        self.lanes: list[int] = []  # the row each bar is drawn in
        self._shared: set[int] = set()  # rows of foot points: their contacts side by side
        self._lane_items: list[QGraphicsRectItem] = []
        self._row_items: list[GoalBar] = []
        self._handles: list[list[TimingHandle]] = []
        self._drag: tuple[int, int, tuple[float, float, float, float]] | None = None
        self._shown_duration = -1.0
        self._rows_drawn: tuple = (None, None)  # (clip, set) the rows were last drawn for
        self._drag_timing: tuple[float, float, float, float] | None = None
        self._bar_drag: tuple[int, float] | None = None  # (row, time pressed)
        self.jumps: dict[int, list[tuple[str, float]]] = {}  # frame -> [(joint, degrees)]
        self._smooth_timer = QTimer(self)
        self._smooth_timer.setSingleShot(True)
        self._smooth_timer.setInterval(SMOOTHNESS_DELAY_MS)
        self._smooth_timer.timeout.connect(self.refresh_jumps)
        self._jumpsMeasured.connect(self._on_jumps_measured)
        self._measures = itertools.count()
        self._measuring = (-1, -1)  # (measure number, document revision) asked for last
        self._build()
        doc.subscribe(self._on_doc)
        self.refresh_all()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 2, 4, 2)
        layout.setSpacing(2)
        self.transport = Transport(self.doc, self)
        layout.addWidget(self.transport)

        self.frame_axis = FrameAxis("top")
        self.view_box = ScrubViewBox(self)
        self.plot = pg.PlotWidget(viewBox=self.view_box, axisItems={"top": self.frame_axis})
        self.plot.setToolTip("Click or drag to scrub; double-click a row to select its goal")
        self.plot.setBackground(QColor(30, 31, 34))
        pi = self.plot.getPlotItem()
        pi.showAxis("top")
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.getAxis("bottom").setLabel("time (s)")
        pi.getAxis("bottom").enableAutoSIPrefix(False)  # seconds, as on the error plot
        self._no_goals = pg.TextItem(
            "No goals yet: select a constraint and press Ctrl+G to add one at the current frame",
            color=(154, 160, 170),
            anchor=(0.0, 0.5),
        )
        self._no_goals.setZValue(5)
        self.plot.addItem(self._no_goals)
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
        self.jump_marks = pg.ScatterPlotItem(
            symbol="t",  # a triangle pointing down, into the rows
            size=11,
            pen=pg.mkPen(QColor(20, 20, 24), width=1),
            brush=pg.mkBrush(JUMP_COLOR),
            hoverable=True,
            tip=lambda x, y, data: data,
        )
        self.jump_marks.setZValue(25)
        self.plot.addItem(self.jump_marks)
        layout.addWidget(self.plot, 1)

    # ------------------------------------------------------------------ model -> view
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self.refresh_all()
            self.set_jumps({})
        elif event == "set":
            clip, cset = self._rows_drawn
            if clip is self.doc.clip and only_goal_values_differ(cset, self.doc.cset):
                # only goals' values changed (a goal dragged in the view): the rows show none
                self._rows_drawn = (clip, self.doc.cset)
            else:
                self.refresh_rows()
        elif event == "solution":
            if not self.doc.pending.any():
                self._smooth_timer.start()
        elif event == "frame":
            self.refresh_cursor()
        elif event == "selection":
            self.refresh_selection()

    def refresh_all(self) -> None:
        doc = self.doc
        self.frame_axis.frame_time = doc.frame_time
        self.refresh_rows()
        self.refresh_cursor()

    def row_order(self) -> list[tuple[int, int]]:
        """(constraint, goal) per row: constraints by priority (then file order), goals in
        order."""
        cs = self.doc.cset.constraints
        order = sorted(range(len(cs)), key=lambda k: (cs[k].priority, k))
        return [(k, g) for k in order for g in range(len(cs[k].goals))]

    def lane_order(self, rows: list[tuple[int, int]]) -> tuple[list[int], set[int]]:
        """The row each of `rows`' bars is drawn in, and the rows of foot points: one row per
        goal, except a foot point's constraint (`scene.foot_constraints`) whose goals are all
        world-frame positions (its contacts): those share one row."""
        cs = self.doc.cset.constraints
        feet = {
            k
            for k in (foot_constraints(self.doc) if rows else ())
            if all(g.kind == "position" and g.frame == "world" for g in cs[k].goals)
        }
        lanes: list[int] = []
        lane_of: dict[int, int] = {}
        n = 0
        for k, _g in rows:
            if k in feet and k in lane_of:
                lanes.append(lane_of[k])
                continue
            lane_of[k] = n
            lanes.append(n)
            n += 1
        return lanes, {lane_of[k] for k in feet if k in lane_of}

    def refresh_rows(self) -> None:
        """Rows for the set's goals. When the rows are the same goals as before (a value or a
        timing changed), the items are updated in place, so a handle being dragged survives."""
        doc = self.doc
        self._rows_drawn = (doc.clip, doc.cset)
        rows = self.row_order() if doc.has_clip else []
        lanes, shared = self.lane_order(rows)
        times = doc.clip.times if doc.clip is not None else np.zeros(0)
        dt = doc.frame_time
        duration = max(doc.n_frames * dt, dt)
        same = (
            rows == self.rows
            and lanes == self.lanes
            and shared == self._shared
            and len(self._row_items) == len(rows)
        )
        if not same:
            for item in self._row_items + self._lane_items:
                self.plot.removeItem(item)
            for handles in self._handles:
                for h in handles:
                    self.plot.removeItem(h)
            self._row_items, self._handles, self._lane_items = [], [], []
        self.rows, self.lanes = rows, lanes
        self._shared = shared
        n_lanes = max(lanes, default=-1) + 1
        if not same:
            off = activity_rgba(0.0)[0]
            for n in sorted(self._shared):  # the row's background where no bar is
                lane = QGraphicsRectItem(QRectF(-dt / 2, n + 0.12, duration, 0.76))
                lane.setBrush(QBrush(QColor.fromRgbF(off[0], off[1], off[2], 0.22)))
                lane.setPen(QPen(Qt.PenStyle.NoPen))
                lane.setZValue(-5)
                self.plot.addItem(lane)
                self._lane_items.append(lane)
        for item in self._lane_items:
            rect = item.rect()
            item.setRect(QRectF(-dt / 2, rect.y(), duration, 0.76))
        labels: dict[int, str] = {}
        axis = self.plot.getPlotItem().getAxis("left")
        for r, (k, g) in enumerate(rows):
            c = doc.cset.constraints[k]
            goal = c.goals[g]
            lane = lanes[r]
            alone = lane not in self._shared
            if same:
                item = self._row_items[r]
                item.setImage(self._row_image(goal.timing, times, alone))
            else:
                item = GoalBar(self, r, self._row_image(goal.timing, times, alone))
                self.plot.addItem(item)
                self._row_items.append(item)
                self._handles.append([TimingHandle(self, r, which) for which in range(4)])
                for h in self._handles[r]:
                    self.plot.addItem(h)
            item.setRect(QRectF(-dt / 2, lane + 0.12, duration, 0.76))
            item.set_span(None if alone else self._span_pixels(goal.timing))
            item.setToolTip(self._row_tip(k, g))
            for which, h in enumerate(self._handles[r]):
                h.setPos(goal.timing[which], lane + 0.5)
            tail = f" · P{c.priority} · {goal.kind}"
            if not alone:
                n = len(c.goals)
                tail = f" · P{c.priority} · {n} contact{'s' if n != 1 else ''}"
            elif len(c.goals) != 1:
                tail = f"{tail} {g + 1}"
            labels[lane] = self._fitted(axis, c.name, tail)
        ticks = [(n + 0.5, labels[n]) for n in sorted(labels)]
        axis.setTicks([ticks, []])
        self._no_goals.setVisible(doc.has_clip and not rows)
        self._no_goals.setPos(0.0, 0.5)
        if not same or self._shown_duration != duration:
            self._shown_duration = duration
            n_rows = max(n_lanes, 1)
            self._ruler.setRect(QRectF(-dt / 2 - duration, -RULER, 3 * duration, RULER))
            vb = self.view_box
            vb.enableAutoRange(x=False, y=False)
            # Limits first: a range set under the previous clip's limits would be clipped.
            vb.setLimits(xMin=-dt / 2 - duration * 0.02, xMax=duration * 1.02)
            vb.setRange(xRange=(-dt / 2, duration - dt / 2), yRange=(-RULER, n_rows), padding=0.0)
            self.plot.setMinimumHeight(int(60 + 24 * n_rows))
        self.refresh_selection()

    def _row_image(self, timing, times: np.ndarray, alone: bool = True) -> np.ndarray:
        """(F, 1, 4) uint8: the activity colour per frame, fainter where the goal is off (on a
        row shared with other bars, transparent outside the goal's [t0, t3]: the row's own
        background shows there)."""
        a = activity(times, tuple(timing)) if times.size else np.zeros(1)
        rgba = activity_rgba(a)
        rgba[:, 3] = 0.22 + 0.78 * np.asarray(a)
        if not alone and times.size:
            slack = self.doc.frame_time / 2
            rgba[(times < timing[0] - slack) | (times > timing[3] + slack), 3] = 0.0
        return (rgba[:, None, :] * 255).astype(np.uint8)

    def _span_pixels(self, timing) -> tuple[float, float]:
        """A goal's [t0, t3] in its bar image's pixels (pixel i is frame i, centred on it)."""
        dt = self.doc.frame_time
        return (timing[0] / dt, timing[3] / dt + 1.0)

    @staticmethod
    def _fitted(axis: pg.AxisItem, name: str, tail: str) -> str:
        """The row label `name` + `tail` (" · P3 · position"), the name shortened at its end
        ("look at the l… · P3 · position") to fit the row-label axis: the axis drops a label
        wider than itself, and a long constraint name would leave its row unnamed."""
        metrics = QFontMetrics(axis.style.get("tickFont") or axis.font())
        room = AXIS_WIDTH - 16 - metrics.horizontalAdvance(tail)  # 16: the offset and ticks
        return metrics.elidedText(name, Qt.TextElideMode.ElideRight, max(room, 0)) + tail

    def _row_tip(self, k: int, g: int) -> str:
        goal = self.doc.cset.constraints[k].goals[g]
        t = ", ".join(f"{x:.3f}" for x in goal.timing)
        off, on = activity_words()
        return (
            f"{self.doc.cset.constraints[k].name}: {goal.kind} goal in {goal.frame}, "
            f"timing [{t}] s. {off.capitalize()}: off, {on}: fully on. Double-click to select."
        )

    # ------------------------------------------------------------------ jumps
    def refresh_jumps(self) -> None:
        """Measure the solved edit's smoothness and mark its jumps (nothing while frames are
        still being solved: a half-solved clip jumps where old and new solutions meet). The
        measure reads every frame of the clip (tens of milliseconds on a long one), so it runs
        on a thread of its own; its result is shown only if the solution is still the same."""
        doc = self.doc
        if doc.clip is None or doc.pending.any():
            return
        if not doc.cset.constraints:
            self.set_jumps({})
            return
        clip = doc.clip  # a copy of the solution: the document writes into its own in place
        edited = clip.with_channels(np.array(doc.edited_channels))
        key = (next(self._measures), doc.revision)
        self._measuring = key

        def measure() -> None:
            jumps: dict[int, list[tuple[str, float]]] = {}
            for j in edit_smoothness(clip, edited).excess_jumps():
                jumps.setdefault(j.frame, []).append((j.joint, j.value))
            with contextlib.suppress(RuntimeError):  # the window closed meanwhile
                self._jumpsMeasured.emit(key, jumps)

        threading.Thread(target=measure, daemon=True, name="smoothness-marks").start()

    def _on_jumps_measured(self, key: object, jumps: dict) -> None:
        doc = self.doc
        if key != self._measuring or doc.pending.any() or doc.revision != key[1]:
            return  # the edit changed while it was measured: a newer measure follows
        self.set_jumps(jumps)

    def set_jumps(self, jumps: dict[int, list[tuple[str, float]]]) -> None:
        """Mark `jumps` (frame -> [(joint, degrees)]) on the ruler."""
        self.jumps = jumps
        dt = self.doc.frame_time
        frames = sorted(jumps)
        tips = []
        for f in frames:
            worst = sorted(jumps[f], key=lambda jv: -jv[1])
            named = ", ".join(f"{name} {deg:.1f}°" for name, deg in worst[:4])
            more = f" and {len(worst) - 4} more" if len(worst) > 4 else ""
            tips.append(f"Jump at frame {f}: {named}{more} in one frame (beyond the original's)")
        self.jump_marks.setData(x=[f * dt for f in frames], y=[-RULER / 2] * len(frames), data=tips)

    def row_activity_at(self, row: int, t: float) -> tuple[int, float]:
        """(frame, activity) of row's goal at the frame nearest time `t`."""
        k, g = self.rows[row]
        doc = self.doc
        f = int(np.clip(round(t / doc.frame_time), 0, max(doc.n_frames - 1, 0)))
        timing = doc.cset.constraints[k].goals[g].timing
        return f, float(activity(np.array([f * doc.frame_time]), tuple(timing))[0])

    def row_hover_tip(self, row: int, t: float) -> str:
        """What a goal row's tooltip says with the mouse at time `t`: the activity there."""
        f, a = self.row_activity_at(row, t)
        k, g = self.rows[row]
        return f"activity {a:.2f} at frame {f} ({100 * a:.0f} % on)\n" + self._row_tip(k, g)

    def refresh_cursor(self) -> None:
        doc = self.doc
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
        lane = self.lanes[r]
        if lane in self._shared:  # the goal's own bar, its neighbours beside it
            k, g = self.rows[r]
            t0, _t1, _t2, t3 = self.doc.cset.constraints[k].goals[g].timing
            rect = QRectF(t0 - dt / 2, lane + 0.06, t3 - t0 + dt, 0.88)
        else:
            rect = QRectF(-dt / 2, lane + 0.06, self.doc.n_frames * dt, 0.88)
        self._selected_rect.setRect(rect)
        self._selected_rect.setVisible(True)

    def show_drag_timing(self, row: int, timing) -> None:
        """Redraw one row for a timing being dragged (before the command exists)."""
        if not 0 <= row < len(self._row_items) or self.doc.clip is None:
            return
        lane = self.lanes[row]
        alone = lane not in self._shared
        item = self._row_items[row]
        item.setImage(self._row_image(timing, self.doc.clip.times, alone))
        item.set_span(None if alone else self._span_pixels(timing))
        for which, h in enumerate(self._handles[row]):
            h.setPos(timing[which], lane + 0.5)

    # ------------------------------------------------------------------ mouse
    def scrub_to(self, t: float) -> None:
        if self.doc.has_clip:
            self.doc.set_frame(round(t / self.doc.frame_time))

    def select_row_at(self, y: float, t: float | None = None) -> None:
        """Select the goal of the row at height `y`; on a row of several bars, the bar at time
        `t` (or the nearest one)."""
        lane = int(np.floor(y))
        bars = [r for r, n in enumerate(self.lanes) if n == lane]
        if not bars:
            return
        if len(bars) > 1 and t is not None:

            def distance(r: int) -> float:
                k, g = self.rows[r]
                timing = self.doc.cset.constraints[k].goals[g].timing
                return max(timing[0] - t, 0.0, t - timing[3])

            bars.sort(key=distance)
        self.goalSelected.emit(*self.rows[bars[0]])

    def handle_drag_started(self, row: int, which: int) -> None:
        self._start_drag(row)

    def _start_drag(self, row: int) -> None:
        k, g = self.rows[row]
        self._drag = (k, g, self.doc.cset.constraints[k].goals[g].timing)
        self.timingDragStarted.emit(k, g)

    def handle_dragged(self, row: int, which: int, t: float, snap: bool = True) -> None:
        if self._drag is None:
            return
        start = self._drag[2]
        if snap:
            t = round(t / self.doc.frame_time) * self.doc.frame_time
        timing = list(start)
        timing[which] = t
        self._drag_to(row, ordered_timing(timing, moved=which))

    def handle_drag_finished(self, row: int, which: int) -> None:
        self._finish_drag()

    def _drag_to(self, row: int, timing: tuple[float, float, float, float]) -> None:
        """Show a timing being dragged and report it (no command yet)."""
        k, g, _start = self._drag  # type: ignore[misc]
        self._drag_timing = timing
        self.show_drag_timing(row, timing)
        self.timingDragMoved.emit(k, g, timing)

    def _finish_drag(self) -> None:
        self._bar_drag = None
        if self._drag is None:
            return
        k, g, start = self._drag
        self._drag = None
        timing, self._drag_timing = self._drag_timing or start, None
        self.timingDragFinished.emit(k, g, timing)

    def handle_near(self, row: int, scene_pos) -> TimingHandle | None:
        """Row's timing handle whose drawn box (in pixels) holds the scene point, if any."""
        if not 0 <= row < len(self._handles):
            return None
        for h in reversed(self._handles[row]):  # t3 first: drawn last, on top
            d = scene_pos - h.scenePos()
            if abs(d.x()) <= TimingHandle.W / 2 + 1 and abs(d.y()) <= TimingHandle.H / 2 + 1:
                return h
        return None

    def bar_contains(self, row: int, t: float) -> bool:
        """Whether time `t` is on row's goal bar (between its t0 and t3, half a frame slack)."""
        if not 0 <= row < len(self.rows):
            return False
        k, g = self.rows[row]
        timing = self.doc.cset.constraints[k].goals[g].timing
        slack = self.doc.frame_time / 2
        return timing[0] - slack <= t <= timing[3] + slack

    def bar_drag_started(self, row: int, t: float) -> None:
        self._bar_drag = (row, t)
        self._start_drag(row)

    def bar_dragged(self, t: float, snap: bool = True) -> None:
        """Shift all four times by the mouse's travel, kept inside the clip."""
        if self._drag is None or self._bar_drag is None:
            return
        start = self._drag[2]
        row, t_press = self._bar_drag
        delta = t - t_press
        if snap:
            delta = round(delta / self.doc.frame_time) * self.doc.frame_time
        end = self.doc.clip.duration if self.doc.clip is not None else start[3]
        # Clipped as a whole so the shape of the ramp survives hitting either end.
        delta = min(max(delta, min(0.0, -start[0])), max(0.0, end - start[3]))
        self._drag_to(row, tuple(x + delta for x in start))

    def bar_drag_finished(self) -> None:
        self._finish_drag()

    def cancel_drag(self) -> None:
        """Forget a handle or bar drag in progress (the window puts the goal back); the rest
        of that mouse drag does nothing."""
        self._drag = self._bar_drag = self._drag_timing = None
        self.refresh_rows()
