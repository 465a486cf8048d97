"""The rotate gizmo of an orientation goal (issue 10): three rings about the goal's own axes,
centred on the effector joint; a drag on one ring turns the goal about that axis.

Pure numpy for the geometry (ring points, picking a ring under the mouse, the angle a drag has
turned), and one batched GL line item (`GizmoLayer`) to draw the rings. `SkeletonView` owns
both; the angle goes out as `gizmoDragMoved(constraint, goal, axis, radians)` and the receiver
turns the goal's rotation with `turned_about_own_axis` (live), one undo command on release.
Ring colours are the axis colours of every DCC tool (X red, Y green, Z blue).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyqtgraph.opengl as gl
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from scipy.spatial.transform import Rotation

from defmove_gui import colors
from defmove_gui.viewport import picking

RING_SEGMENTS = 64
RING_PICK_PX = 8.0  # how far off a ring a press may land, widget pixels
GIZMO_SIZE = 0.12  # ring radius as a fraction of the figure's height
EDGE_ON = 0.25  # |ray . normal| below which a ring is seen nearly edge-on


def turned_about_own_axis(
    start, axis: int, angle: float, q0: np.ndarray | None = None
) -> tuple[float, float, float, float]:
    """The rotation [x, y, z, w] of a goal whose target is turned by `angle` radians about its
    own axis `axis` (0 x, 1 y, 2 z) from rotation `start` [x, y, z, w].

    An "orientation" goal's target is its rotation T: the result is T · R_axis(angle). A "turn"
    goal (`q0` (3, 3) the effector's original orientation in the goal's frame on the frame
    shown) has the target T · q0... as its target: the result turns that target and gives back
    the turn that reaches it. Turning about an own axis is a right product, so it does not
    depend on the goal's frame."""
    R = Rotation.from_quat(np.asarray(start, dtype=float)).as_matrix()
    target = R if q0 is None else R @ q0
    e = np.zeros(3)
    e[int(axis)] = float(angle)
    turned = target @ Rotation.from_rotvec(e).as_matrix()
    value = turned if q0 is None else turned @ np.asarray(q0).T
    q = Rotation.from_matrix(value).as_quat()
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def ring_points(centre: np.ndarray, axes: np.ndarray, radius: float, n: int = RING_SEGMENTS):
    """Three closed polylines (n + 1, 3): ring i lies in the plane normal to column i of
    `axes` (3, 3), through `centre` (3,), of `radius`."""
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    rings = []
    for i in range(3):
        u, v = axes[:, (i + 1) % 3], axes[:, (i + 2) % 3]
        rings.append(np.asarray(centre, float) + radius * (c * u + s * v))
    return rings


def _segment_distance(px: np.ndarray, xy: np.ndarray) -> float:
    """Least distance from point `xy` (2,) to the polyline `px` (N, 2)."""
    a, b = px[:-1], px[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum((ab * ab).sum(axis=1), 1e-12), 0, 1)
    d = a + t[:, None] * ab - xy
    return float(np.sqrt((d * d).sum(axis=1)).min())


def pick_ring(rings, xy, view, proj, vp, radius_px: float = RING_PICK_PX) -> int:
    """The ring (0, 1, 2) whose projected polyline passes nearest widget pixel `xy`, within
    `radius_px`; -1 for none. Rings behind the camera are skipped."""
    best, best_d = -1, radius_px
    p = np.asarray(xy, dtype=float)
    for i, ring in enumerate(rings):
        px, _depth = picking.project(ring, view, proj, vp)
        if not np.isfinite(px).all():
            continue
        d = _segment_distance(px, p)
        if d <= best_d:
            best, best_d = i, d
    return best


@dataclass
class RingDrag:
    """A ring grabbed by the left button: turning goal `goal` of `constraint` about its own
    axis `axis`; display-frame `centre` and `normal` (the ring's axis, unit)."""

    constraint: int
    goal: int
    axis: int
    press_xy: tuple[float, float]
    centre: np.ndarray
    normal: np.ndarray
    start_vector: np.ndarray | None  # centre -> first hit on the ring's plane (None: edge-on)
    tangent_px: np.ndarray  # (2,) screen pixels per radian at the grabbed point
    started: bool = False
    angle: float = 0.0

    def angle_for(self, xy, origin: np.ndarray, direction: np.ndarray) -> float:
        """The angle (radians, right-handed about `normal`) the mouse at `xy` has turned the
        ring: on the ring's plane where the camera sees it well, else along the grabbed
        point's screen tangent."""
        if self.start_vector is not None:
            v = _plane_vector(self.centre, self.normal, origin, direction)
            if v is not None:
                a = math.atan2(
                    float(self.normal @ np.cross(self.start_vector, v)),
                    float(self.start_vector @ v),
                )
                return a
        t = self.tangent_px
        n2 = float(t @ t)
        if n2 < 1e-9:
            return 0.0
        d = np.asarray(xy, float) - np.asarray(self.press_xy, float)
        return float(d @ t) / n2


def _plane_vector(centre, normal, origin, direction) -> np.ndarray | None:
    """centre -> where the ray (origin, direction) meets the plane (centre, normal); None when
    the plane is seen edge-on or behind."""
    direction = np.asarray(direction, float)
    denom = float(direction @ normal)
    if abs(denom) < EDGE_ON * float(np.linalg.norm(direction)):
        return None
    s = float((np.asarray(centre) - origin) @ normal) / denom
    if s <= 0:
        return None
    return origin + s * direction - centre


def start_ring_drag(
    constraint: int, goal: int, axis: int, xy, rings, centre, axes, view, proj, vp
) -> RingDrag:
    """A `RingDrag` for the press at `xy` on ring `axis` (display frame `rings`, `centre`,
    `axes` (3, 3) columns)."""
    normal = np.asarray(axes[:, axis], float)
    normal = normal / np.linalg.norm(normal)
    origin, direction = picking.unproject_ray(xy, view, proj, vp)
    start = _plane_vector(np.asarray(centre, float), normal, origin, direction)
    # the grabbed point: the ring point nearest the mouse on screen; its tangent on screen
    ring = rings[axis]
    px, _ = picking.project(ring, view, proj, vp)
    i = int(np.argmin(((px - np.asarray(xy, float)) ** 2).sum(axis=1)))
    p = ring[i]
    tangent = np.cross(normal, p - centre)
    eps = 1e-3
    a, _ = picking.project(np.stack([p, p + eps * tangent]), view, proj, vp)
    return RingDrag(
        constraint,
        goal,
        axis,
        (float(xy[0]), float(xy[1])),
        np.asarray(centre, float),
        normal,
        start,
        (a[1] - a[0]) / eps,
    )


AXIS_COLOURS = (colors.AXIS_X, colors.AXIS_Y, colors.AXIS_Z)


def ring_colours(active: int, n: int = RING_SEGMENTS) -> np.ndarray:
    """(3 * 2n, 4) per-vertex colours of the rings drawn as segments; ring `active` (hovered
    or dragged) bright and opaque, the others a little transparent; -1 for none."""
    out = []
    for i, c in enumerate(AXIS_COLOURS):
        rgba = np.array(c, dtype=np.float32)
        if i == active:
            rgba[:3] = 0.55 * rgba[:3] + 0.45
            rgba[3] = 1.0
        else:
            rgba[3] = 0.8
        out.append(np.tile(rgba, (2 * n, 1)))
    return np.concatenate(out)


class GizmoLayer:
    """The rings' GL item (segments, per-vertex colours, drawn over everything)."""

    def __init__(self, view: GLViewMixin, glOptions) -> None:
        self.item = gl.GLLinePlotItem(mode="lines", width=2.5, glOptions=glOptions)
        self.item.setDepthValue(len(view.items) + 10)
        view.addItem(self.item)
        self.item.setVisible(False)
        self.rings: list[np.ndarray] = []

    def set_rings(self, rings, active: int = -1, ratio: float = 1.0) -> None:
        """Draw `rings` (three (n + 1, 3) display polylines), or nothing for an empty list."""
        self.rings = list(rings)
        if not self.rings:
            self.item.setVisible(False)
            return
        segs = np.concatenate(
            [np.stack([r[:-1], r[1:]], axis=1).reshape(-1, 3) for r in self.rings]
        )
        n = len(self.rings[0]) - 1
        self.item.setData(
            pos=np.ascontiguousarray(segs, dtype=np.float32),
            color=ring_colours(active, n),
            width=2.5 * ratio,
        )
        self.item.setVisible(True)
