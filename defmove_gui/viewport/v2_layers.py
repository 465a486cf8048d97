"""What the 3D view draws for the constraints of set version 2 (issue 10), beside the rotate
gizmo (`rotate_gizmo`): aims and centres of mass. Display-frame arrays, as `layers`.

- An aim: its axis as a line from the effector point along the aim axis (as long as the way to
  its target, so a met aim ends on the target's disc), in the aim colour; where the solver
  pulls it, a thin white line along the wanted direction ending in a small white ring (the
  instantaneous goal, as for point goals).
- A centre of mass: a disc with a dark rim at the centre of mass in its activity colour, a
  plumb line down to the floor and a ring where it meets the floor (its ground projection), the
  original's ground point as a faint ring; a balance goal (a line along up) is drawn on the
  floor, joined to the ground projection.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph.opengl as gl
from pyqtgraph.opengl.GLViewWidget import GLViewMixin

from defmove_gui import colors
from defmove_gui.viewport.items import DiscItem, RingItem

EMPTY = np.zeros((0, 3), dtype=np.float32)
AIM_RGBA = (0.35, 0.85, 1.0, 0.95)  # the aim axis: a cyan no activity colour takes
WANTED_RGBA = (1.0, 1.0, 1.0, 0.75)
PLUMB_RGBA = (0.85, 0.85, 0.9, 0.55)
ORIGINAL_GROUND_RGBA = (0.75, 0.75, 0.8, 0.5)
COM_PX, GROUND_PX = 13.0, 20.0


def _f32(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(-1, 3))


class V2Layers:
    """The GL items of aims and centres of mass (drawn over the skeleton, like handles)."""

    def __init__(self, view: GLViewMixin, glOptions) -> None:
        def add(item):
            item.setDepthValue(len(view.items))
            view.addItem(item)
            item.setVisible(False)
            return item

        self.lines = add(gl.GLLinePlotItem(mode="lines", width=2.0, glOptions=glOptions))
        self.ground = add(RingItem(glOptions=glOptions))
        self.com = add(DiscItem(glOptions=glOptions))
        self.ratio = 1.0
        self.aim_segments = EMPTY  # (2A, 3) the aim axes drawn, for tests
        self.ground_points = EMPTY  # (C, 3) the centres of mass on the floor, for tests

    def set_data(self, aims, coms, floor: float) -> None:
        """`aims`: (origin, axis end, wanted end or None) display points per aim; `coms`:
        (position, original, activity, floor goals (G, 3)) per centre of mass; `floor` the
        floor's display height."""
        segs, cols = [], []
        aim_segs = []
        for origin, end, wanted in aims:
            if wanted is not None:  # under the axis: a met aim shows its axis
                segs += [origin, wanted]
                cols += [WANTED_RGBA, WANTED_RGBA]
            segs += [origin, end]
            aim_segs += [origin, end]
            cols += [AIM_RGBA, AIM_RGBA]
        ground, ground_cols, discs, disc_cols = [], [], [], []
        for position, original, act, goals in coms:
            p = np.asarray(position, float)
            g = np.array([p[0], p[1], floor])
            segs += [p, g]
            cols += [PLUMB_RGBA, PLUMB_RGBA]
            ground.append(g)
            ground_cols.append(tuple(colors.activity_rgba(act)[0]))
            o = np.asarray(original, float)
            ground.append([o[0], o[1], floor])
            ground_cols.append(ORIGINAL_GROUND_RGBA)
            discs.append(p)
            disc_cols.append(tuple(colors.activity_rgba(act)[0]))
            for q in np.asarray(goals, float).reshape(-1, 3):
                segs += [g, [q[0], q[1], floor]]
                c = tuple(colors.activity_rgba(act, alpha=0.8)[0])
                cols += [c, c]
        self.aim_segments = _f32(aim_segs) if aim_segs else EMPTY
        self.ground_points = _f32(ground[::2]) if ground else EMPTY
        self._set(self.lines, segs, cols, width=2.0 * self.ratio)
        self._set(self.ground, ground, ground_cols, size=GROUND_PX * self.ratio)
        self._set(self.com, discs, disc_cols, size=COM_PX * self.ratio)

    @staticmethod
    def _set(item, points, cols, **kw) -> None:
        if not len(points):
            item.setVisible(False)
            return
        item.setData(pos=_f32(points), color=np.asarray(cols, dtype=np.float32), **kw)
        item.setVisible(True)
