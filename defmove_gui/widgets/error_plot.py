"""Each constraint's error over time, one line per constraint, coloured by its priority level.

A met constraint lies on zero; a low-priority constraint that gives way to a higher one rises
where it does. The x axis is linked to the timeline's, so both scroll and zoom together.

The plot tells the truth at a glance rather than autoscaling to noise: an error below the
solver's tolerance (`SolverSettings.tolerance`, a fraction of the figure's size) is drawn as 0,
the y range never shrinks below `FLOOR_FRACTION` of the figure's size (so residuals of 4e-5 on a
met constraint are a flat line at the bottom, not 0-40 spikes, and a zero curve does not get a
+-400 axis), the axis has no SI multiplier, its unit is in words ("cm", "CMU units (~ 5.6 cm)"),
and hovering shows each constraint's exact error at that frame.

The legend is not on the curves: it is a list in the left-hand column, where the timeline
above has its row labels (the plot's left axis keeps the rest of that column, so both time axes
still line up), one entry per constraint in its curve's colour and line style, scrolling when
the set has more constraints than the plot's height shows.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, QSize, Qt, QTimer
from PySide6.QtGui import QColor, QFont, QIcon, QPainter, QPen, QPixmap
from PySide6.QtWidgets import (
    QAbstractItemView,
    QHBoxLayout,
    QListWidget,
    QListWidgetItem,
    QWidget,
)

from defmove_gui.colors import priority_color
from defmove_gui.document import Document
from defmove_gui.widgets.linked_view import ScreenViewBox
from solver.files.units import CMU_UNIT_METRES, skeleton_size
from solver.ik.problem import SolverSettings

ANGLE_FLOOR_DEG = 1.0  # the angle axis (orientation and aim errors) covers at least 1 degree
ANGLE_AXIS_LABEL = "angle error (°)"
AXIS_WIDTH = 190  # legend + left axis: the timeline's axis width, so both time axes line up
LEGEND_WIDTH = 128  # of AXIS_WIDTH: the rest is the left axis (ticks and its label)
LEGEND_SPACING = 2
SWATCH = QSize(18, 10)  # a legend entry's line sample
FLOOR_FRACTION = 0.01  # the y range covers at least 1 % of the figure's size
HEADROOM = 1.12  # above the highest curve

UNIT_WORDS = {
    "m": "m",
    "cm": "cm",
    "mm": "mm",
    "in": "inches",
    "cmu": f"CMU units (≈ {CMU_UNIT_METRES * 100:.1f} cm)",
    "clip": "clip units",
}


def unit_words(unit: str) -> str:
    """A length unit as the axis says it: "cm", "inches", "CMU units (≈ 5.6 cm)"."""
    return UNIT_WORDS.get(unit, unit)


def shown_errors(errors: np.ndarray, tolerance: float) -> np.ndarray:
    """Errors as drawn: below `tolerance` (met, to the solver) exactly 0."""
    e = np.asarray(errors, dtype=np.float64)
    return np.where(np.abs(e) < tolerance, 0.0, e)


def y_range(shown: np.ndarray, floor: float) -> tuple[float, float]:
    """0 to the highest shown error with some headroom, never less than `floor`."""
    finite = shown[np.isfinite(shown)] if shown.size else shown
    top = float(finite.max()) if finite.size else 0.0
    return 0.0, max(floor, top * HEADROOM)


def is_angle(constraint) -> bool:
    """True for the constraints whose error is an angle in degrees (orientation, aim: v2)."""
    return constraint.constrain in ("orientation", "aim")


def angle_tolerance_deg() -> float:
    """The angle below which an orientation or aim is met, degrees: the solver's tolerance
    over the length one radian weighs like (`SolverSettings.angle_length`)."""
    st = SolverSettings()
    return float(np.degrees(st.tolerance / st.angle_length))


def level_index(priorities: list[int]) -> dict[int, int]:
    """priority -> 0-based level index (1 and 3 in a set with priorities {1, 3} are 0 and 1)."""
    return {p: i for i, p in enumerate(sorted(set(priorities)))}


class ErrorPlot(QWidget):
    """Per-constraint error curves of the document's current solution."""

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        layout = QHBoxLayout(self)
        layout.setContentsMargins(4, 0, 4, 2)
        layout.setSpacing(LEGEND_SPACING)
        self.legend = _legend_list(self)
        layout.addWidget(self.legend)
        self.plot = pg.PlotWidget(viewBox=ScreenViewBox())
        self.plot.setBackground(QColor(30, 31, 34))
        self.plot.setToolTip(
            "Distance between each effector and its goal over time, in the "
            "set's units. A constraint that is met lies on zero; one that "
            "gives way to a higher priority rises. Orientation and aim errors are "
            "angles, in degrees on the right axis (dotted lines)."
        )
        pi = self.plot.getPlotItem()
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.getViewBox().setMouseEnabled(x=False, y=False)
        # x follows the timeline (linked); y is set from the curves with a floor (refresh_data)
        pi.getViewBox().enableAutoRange(x=False, y=False)
        pi.getViewBox().setDefaultPadding(0.0)
        pi.getAxis("left").setWidth(AXIS_WIDTH - LEGEND_WIDTH - LEGEND_SPACING)
        pi.getAxis("left").enableAutoSIPrefix(False)  # no "x1e-06" to be cut off
        pi.showGrid(x=False, y=True, alpha=0.15)
        pi.getAxis("left").setLabel("error")
        self._unit = ""
        self.tolerance = 0.0  # set units: below it an error is drawn as 0
        self.floor = 1.0  # set units: the least y range
        self.hover_text = ""
        self.hover = pg.TextItem(
            "", color=(230, 232, 236), anchor=(0.0, 0.0), fill=(30, 31, 34, 220)
        )
        self.hover.setZValue(50)
        self.hover.setVisible(False)
        self.plot.addItem(self.hover, ignoreBounds=True)
        self.hover_line = pg.InfiniteLine(angle=90, pen=pg.mkPen(QColor(200, 200, 210, 90)))
        self.hover_line.setVisible(False)
        self.plot.addItem(self.hover_line, ignoreBounds=True)
        self.plot.scene().sigMouseMoved.connect(self._mouse_moved)
        self._build_angle_axis(pi)
        pi.getViewBox().sigResized.connect(self.follow_linked_x)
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

    def _build_angle_axis(self, pi) -> None:
        """A second y axis on the right, in degrees, for orientation and aim errors (v2): its
        own view box sharing the time axis, shown only when the set has such constraints."""
        self.angle_vb = ScreenViewBox(enableMouse=False)
        self.angle_vb.setDefaultPadding(0.0)
        pi.scene().addItem(self.angle_vb)
        right = pi.getAxis("right")
        right.linkToView(self.angle_vb)
        right.enableAutoSIPrefix(False)
        right.setLabel(ANGLE_AXIS_LABEL)
        self.angle_vb.setXLink(pi)
        pi.showAxis("right", False)

        def follow() -> None:
            self.angle_vb.setGeometry(pi.getViewBox().sceneBoundingRect())
            self.angle_vb.linkedViewChanged(pi.getViewBox(), self.angle_vb.XAxis)

        pi.getViewBox().sigResized.connect(follow)
        self.angle_tolerance = angle_tolerance_deg()
        self.angle_curves: dict[int, pg.PlotDataItem] = {}

    def follow_linked_x(self) -> None:
        """Line the time axis up with the plot it is linked to (the timeline's) again after this
        plot changed size (the angle axis shown, a layout): pyqtgraph aligns linked views on
        the screen (`linked_view`), but only when the linked view's range or size changes."""
        vb = self.plot.getPlotItem().getViewBox()
        other = vb.linkedView(vb.XAxis)
        if other is not None:
            vb.linkedViewChanged(other, vb.XAxis)

    def angle_view_range(self) -> tuple[float, float]:
        """The angle axis's range (degrees)."""
        lo, hi = self.angle_vb.viewRange()[1]
        return float(lo), float(hi)

    def _on_doc(self, event: str) -> None:
        if event == "clip" or (event == "set" and self._key() != self._built_for):
            self.rebuild()
        elif event == "solution" and not self._throttle.isActive():
            self._throttle.start()
        elif event == "frame":
            self.cursor.setValue(self.doc.time)

    def set_unit(self, unit: str) -> None:
        """The length unit the errors are in (the set's: a key of UNIT_METRES), shown in words
        on the axis."""
        if unit != self._unit:
            self._unit = unit
            label = f"error ({unit_words(unit)})" if unit else "error"
            self.plot.getPlotItem().getAxis("left").setLabel(label)

    def _scale(self) -> None:
        """Tolerance and floor in the set's units, from the figure's size."""
        doc = self.doc
        size = skeleton_size(doc.clip.skeleton) / doc.set_to_clip  # type: ignore[union-attr]
        if not np.isfinite(size) or size <= 0.0:
            size = 1.0
        self.tolerance = SolverSettings().tolerance * size
        self.floor = FLOOR_FRACTION * size

    def _key(self) -> tuple:
        """What the curves depend on: names and priorities (a goal edit keeps them)."""
        return tuple((c.name, c.priority, is_angle(c)) for c in self.doc.cset.constraints)

    def rebuild(self) -> None:
        """New curves for the set's constraints (names, colours)."""
        self._built_for = self._key()
        for k, c in enumerate(self.curves):
            if k in self.angle_curves:
                self.angle_vb.removeItem(c)
            else:
                self.plot.removeItem(c)
        self.legend.clear()
        self.curves = []
        self.angle_curves = {}
        cs = self.doc.cset.constraints
        levels = level_index([c.priority for c in cs])
        for k, c in enumerate(cs):
            r, g, b = priority_color(levels[c.priority])
            style = Qt.PenStyle.SolidLine if levels[c.priority] < 6 else Qt.PenStyle.DashLine
            if is_angle(c):  # degrees, on the right axis; dotted so it reads as another unit
                style = Qt.PenStyle.DotLine
                pen = pg.mkPen(QColor.fromRgbF(r, g, b), width=1.8, style=style)
                curve = pg.PlotDataItem([], [], pen=pen, connect="finite")
                self.angle_vb.addItem(curve)
                self.angle_curves[k] = curve
                label = f"{c.name} · P{c.priority} (°)"
            else:
                pen = pg.mkPen(QColor.fromRgbF(r, g, b), width=1.6, style=style)
                curve = self.plot.plot([], [], pen=pen)
                label = f"{c.name} · P{c.priority}"
            self.curves.append(curve)
            self._add_legend_entry(label, pen)
        self.plot.getPlotItem().showAxis("right", bool(self.angle_curves))
        self.refresh_data()

    def _add_legend_entry(self, label: str, pen: QPen) -> None:
        swatch = QPixmap(SWATCH)
        swatch.fill(Qt.GlobalColor.transparent)
        painter = QPainter(swatch)
        line = QPen(pen)
        line.setWidthF(2.0)
        painter.setPen(line)
        painter.drawLine(1, SWATCH.height() // 2, SWATCH.width() - 1, SWATCH.height() // 2)
        painter.end()
        item = QListWidgetItem(QIcon(swatch), label)
        item.setToolTip(label)
        item.setFlags(Qt.ItemFlag.ItemIsEnabled)
        self.legend.addItem(item)

    def legend_labels(self) -> list[str]:
        """The legend's entries, in the set's order."""
        return [self.legend.item(i).text() for i in range(self.legend.count())]

    def refresh_data(self) -> None:
        doc = self.doc
        if doc.clip is None:
            return
        self._scale()
        times = doc.clip.times
        shown = shown_errors(doc.errors, self.tolerance)
        angles = [k for k in self.angle_curves if k < shown.shape[1]]
        if angles:
            shown[:, angles] = shown_errors(doc.errors[:, angles], self.angle_tolerance)
        lengths = [k for k in range(shown.shape[1]) if k not in self.angle_curves]
        for k, curve in enumerate(self.curves):
            if k < shown.shape[1]:
                curve.setData(times, shown[:, k])
        lo, hi = y_range(shown[:, lengths], self.floor)
        self.plot.getPlotItem().getViewBox().setYRange(lo, hi, padding=0.0)
        if angles:
            lo, hi = y_range(shown[:, angles], ANGLE_FLOOR_DEG)
            self.angle_vb.setYRange(lo, hi, padding=0.0)
        self.cursor.setValue(doc.time)

    def y_view_range(self) -> tuple[float, float]:
        """The y range shown (set units)."""
        lo, hi = self.plot.getPlotItem().getViewBox().viewRange()[1]
        return float(lo), float(hi)

    # ------------------------------------------------------------------ hover
    def _mouse_moved(self, scene_pos: QPointF) -> None:
        vb = self.plot.getPlotItem().getViewBox()
        if self.doc.clip is None or not vb.sceneBoundingRect().contains(scene_pos):
            self.hover.setVisible(False)
            self.hover_line.setVisible(False)
            return
        p = vb.mapSceneToView(scene_pos)
        self.show_hover(p.x())
        (x0, x1), (_y0, y1) = vb.viewRange()
        # the box on the side of the cursor with room, at the top
        self.hover.setAnchor((1.0, 0.0) if p.x() > 0.5 * (x0 + x1) else (0.0, 0.0))
        self.hover.setPos(p.x(), y1)

    def show_hover(self, t: float) -> str:
        """The exact errors at the frame nearest time `t` (also shown by the mouse)."""
        doc = self.doc
        if doc.clip is None or not self.curves:
            self.hover_text = ""
            return ""
        f = int(np.clip(round(t / doc.frame_time), 0, doc.n_frames - 1))
        unit = unit_words(self._unit) if self._unit else ""
        lines = [f"frame {f}  ({f * doc.frame_time:.3f} s)"]
        for k, c in enumerate(doc.cset.constraints):
            if k >= doc.errors.shape[1]:
                break
            e = float(doc.errors[f, k])
            if is_angle(c):
                if not np.isfinite(e):
                    lines.append(f"{c.name} · P{c.priority}: no direction (target on the joint)")
                    continue
                met = "  met" if abs(e) < self.angle_tolerance else ""
                lines.append(f"{c.name} · P{c.priority}: {e:.4g}°{met}")
                continue
            met = "  met" if abs(e) < self.tolerance else ""
            lines.append(f"{c.name} · P{c.priority}: {e:.4g} {unit}{met}")
        if doc.pending[f]:
            lines.append("(solving…)")
        self.hover_text = "\n".join(lines)
        self.hover.setText(self.hover_text)
        self.hover.setVisible(True)
        self.hover_line.setValue(f * doc.frame_time)
        self.hover_line.setVisible(True)
        return self.hover_text

    def leaveEvent(self, ev) -> None:  # noqa: N802 - Qt API
        self.hover.setVisible(False)
        self.hover_line.setVisible(False)
        super().leaveEvent(ev)


def _legend_list(parent: QWidget) -> QListWidget:
    """The legend: a list that takes no focus or selection, under the timeline's row labels,
    long names elided in the middle (the whole name in the entry's tooltip)."""
    legend = QListWidget(parent)
    legend.setFixedWidth(LEGEND_WIDTH)
    legend.setFocusPolicy(Qt.FocusPolicy.NoFocus)
    legend.setSelectionMode(QAbstractItemView.SelectionMode.NoSelection)
    legend.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
    legend.setTextElideMode(Qt.TextElideMode.ElideMiddle)
    legend.setIconSize(SWATCH)
    legend.setUniformItemSizes(True)
    legend.setSpacing(0)
    font = QFont(legend.font())
    font.setPointSizeF(8.0)
    legend.setFont(font)
    legend.setStyleSheet(
        "QListWidget { background: transparent; border: none; color: #c8ccd4; }"
        "QListWidget::item { padding: 0px 2px; }"
    )
    legend.setToolTip("Each constraint's curve: its colour is its priority level")
    return legend
