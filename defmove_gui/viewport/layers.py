"""What the 3D view draws and how it looks: one batched GL item per role, plus the axis gizmo.

`SceneLayers` owns the items and takes display-frame arrays (Z up; `SkeletonView` has already
turned clip coordinates upright). Sizes are given in logical pixels here and multiplied by the
device pixel ratio, since GL point sizes and line widths are device pixels.

Draw order (pyqtgraph's depth value): floor grid, shadow, the edited skeleton (one opaque,
shaded mesh of octahedral bones and joint spheres, `bone_mesh`), then the ghost and the
trajectories, translucent lines depth-tested against the skeleton (so they pass behind it and
never over it), then the handles (goal lines, effector rings, instantaneous goals, goal discs,
the squares round planted foot points, selection, the joint under the mouse), which are blended
without depth test so a goal behind the torso stays visible and grabbable.
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph.opengl as gl
from OpenGL import GL
from pyqtgraph.opengl import shaders
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from pyqtgraph.Qt import QtCore, QtGui

from defmove_gui import colors
from defmove_gui.viewport import bone_mesh, camera
from defmove_gui.viewport.items import DiscItem, RingItem, SquareItem

EMPTY = np.zeros((0, 3), dtype=np.float32)

_OVERLAY = {
    GL.GL_DEPTH_TEST: False,
    GL.GL_BLEND: True,
    GL.GL_CULL_FACE: False,
    "glBlendFuncSeparate": (
        GL.GL_SRC_ALPHA,
        GL.GL_ONE_MINUS_SRC_ALPHA,
        GL.GL_ONE,
        GL.GL_ONE_MINUS_SRC_ALPHA,
    ),
}
# The skeleton mesh: opaque and closed, so its back faces are culled (half the fragments for
# the software rasteriser to shade).
_SOLID = {GL.GL_DEPTH_TEST: True, GL.GL_BLEND: False, GL.GL_CULL_FACE: True}
# Lines are smoothed by the view's multisampling, not GL_LINE_SMOOTH (which leaves gaps at the
# joins of wide line strips on Mesa).
_LINES = {"mode": "lines", "antialias": False, "glOptions": "translucent"}

# Logical pixels.
SELECTED_PX, GOAL_PX, INSTANT_PX, HOVER_PX = 12.0, 16.0, 11.0, 16.0
EFFECTOR_PX, EFFECTOR_SELECTED_PX = 18.0, 26.0
PLANTED_PX = 30.0  # round the effector ring and goal disc of a planted foot point
WIDTHS_PX = {"shadow": 3.0, "paths": 2.0}
GOAL_LINE_PX = 1.5

# Lit from above left and from the eye (a headlight), so every side of a bone reads and the
# edges of the octahedra stay visible; normals are in eye space (the eye looks down -Z).
_BODY_SHADER = shaders.ShaderProgram(
    "defmove_body",
    [
        shaders.VertexShader(
            """
            uniform mat4 u_mvp;
            uniform mat3 u_normal;
            attribute vec4 a_position;
            attribute vec3 a_normal;
            attribute vec4 a_color;
            varying vec4 v_color;
            varying vec3 v_normal;
            void main() {
                v_normal = normalize(u_normal * a_normal);
                v_color = a_color;
                gl_Position = u_mvp * a_position;
            }
            """
        ),
        shaders.FragmentShader(
            """
            #ifdef GL_ES
            precision mediump float;
            #endif
            varying vec4 v_color;
            varying vec3 v_normal;
            void main() {
                vec3 n = normalize(v_normal);
                float key = max(dot(n, normalize(vec3(-0.45, 0.7, 0.55))), 0.0);
                float head = max(n.z, 0.0);
                float light = 0.22 + 0.5 * key + 0.38 * head;
                gl_FragColor = vec4(v_color.rgb * light, v_color.a);
            }
            """
        ),
    ],
)


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _set(item: gl.GLGraphicsItem, **data) -> None:
    """`item.setData(**data)`, the item hidden while it has nothing to draw (pyqtgraph still
    binds buffers and sets uniforms for an empty item: some 0.3 ms a frame each)."""
    item.setData(**data)
    pos = data.get("pos")
    if pos is not None:
        item.setVisible(len(pos) > 0)


def rgba_qcolor(c: tuple[float, float, float, float]) -> QtGui.QColor:
    return QtGui.QColor.fromRgbF(*c)


class SceneLayers:
    """The GL items of one view; every setter takes display-frame points."""

    def __init__(self, view: GLViewMixin):
        def add(item: gl.GLGraphicsItem) -> gl.GLGraphicsItem:
            item.setDepthValue(len(view.items))
            view.addItem(item)
            return item

        self.grid = add(gl.GLLinePlotItem(width=1.0, **_LINES))
        self.shadow = add(gl.GLLinePlotItem(color=colors.SHADOW, **_LINES))
        self.body = add(gl.GLMeshItem(shader=_BODY_SHADER, smooth=False, glOptions=_SOLID))
        self.body.setVisible(False)
        # the ghost and both trajectories: one item, coloured per vertex (one draw call)
        self.paths = add(gl.GLLinePlotItem(**_LINES))
        self.goal_lines = add(gl.GLLinePlotItem(mode="lines", glOptions=_OVERLAY))
        self.effectors = add(RingItem(glOptions=_OVERLAY))
        self.instant = add(RingItem(color=colors.INSTANTANEOUS_GOAL, glOptions=_OVERLAY))
        self.goals = add(DiscItem(glOptions=_OVERLAY))
        self.planted = add(SquareItem(glOptions=_OVERLAY))
        self.selected = add(DiscItem(color=colors.SELECTED, glOptions=_OVERLAY))
        self.hover = add(RingItem(color=colors.HOVER, glOptions=_OVERLAY))
        for item in (self.grid, self.shadow, self.paths, self.goal_lines):
            _set(item, pos=EMPTY)
        items = (self.effectors, self.instant, self.goals, self.planted, self.hover, self.selected)
        for item in items:
            _set(item, pos=EMPTY)
        self._ghost, self._original, self._edited = EMPTY, EMPTY, EMPTY
        self._ghost_visible = True
        self.floor_level = 0.0
        self.mesh_triangles = 0
        self._ratio = 1.0
        self._effector_data: tuple[np.ndarray, np.ndarray, int] = (EMPTY, np.zeros(0), -1)
        self._goal_data: tuple[np.ndarray, np.ndarray, np.ndarray] = (EMPTY, np.zeros(0), EMPTY)
        self._planted_data: tuple[np.ndarray, np.ndarray] = (EMPTY, np.zeros(0))
        self.set_pixel_ratio(1.0)

    def set_pixel_ratio(self, ratio: float) -> None:
        """Device pixels per logical pixel: rescales every point size and line width."""
        r = self._ratio = float(ratio)
        for name, px in WIDTHS_PX.items():
            getattr(self, name).setData(width=px * r)
        self.goal_lines.setData(width=GOAL_LINE_PX * r)
        self.selected.setData(size=SELECTED_PX * r)
        self.hover.setData(size=HOVER_PX * r)
        self.instant.setData(size=INSTANT_PX * r)
        self.set_effectors(*self._effector_data)
        self.set_goals(*self._goal_data)
        self.set_planted(*self._planted_data)

    def set_floor(self, scale: float, level: float = 0.0, centre=(0.0, 0.0)) -> None:
        """A floor grid on z = `level` for a character about `scale` tall, around `centre`
        (x, y; snapped to the grid so the lines stay put as it moves), fading out at its rim."""
        spacing = camera.nice_step(scale / 4.0)
        ends, is_axis, fade = camera.grid_lines(spacing, max(4, math.ceil(4.0 * scale / spacing)))
        cx, cy = (round(float(c) / spacing) * spacing for c in centre)
        ends = ends + np.array([cx, cy, level])
        is_axis &= abs(cx) < 1e-9 and abs(cy) < 1e-9  # the world axes only where they are
        self.floor_level = float(level)
        col = np.empty((len(is_axis), 4), dtype=np.float32)
        col[:] = colors.GRID
        col[is_axis] = colors.GRID_AXIS
        col = np.repeat(col, 2, axis=0)
        col[:, 3] *= fade
        _set(self.grid, pos=_f32(ends), color=col)

    def set_skeleton(
        self, segments: np.ndarray, joints: np.ndarray, radii: np.ndarray, height: float
    ) -> None:
        """Bone segment ends (2B, 3) and joints (J, 3) with their sphere radii (J,), drawn as
        one shaded mesh for a figure `height` tall; the shadow follows the bones."""
        if len(segments) == 0 and len(joints) == 0:
            self.body.setVisible(False)
            self.mesh_triangles = 0
        else:
            verts, faces, face_colours = bone_mesh.skeleton_mesh(
                segments, joints, radii, height, colors.BONE, colors.JOINT
            )
            self.body.setMeshData(vertexes=verts, faces=faces, faceColors=face_colours)
            self.body.setVisible(True)
            self.mesh_triangles = len(faces)
        # the bones flattened onto the floor: height and foot contact read at a glance
        shadow = _f32(segments).copy()
        shadow[:, 2] = self.floor_level
        _set(self.shadow, pos=shadow)

    def set_hover(self, point: np.ndarray | None) -> None:
        """A ring round the joint under the mouse (None: none)."""
        _set(self.hover, pos=EMPTY if point is None else _f32(np.reshape(point, (1, 3))))

    def set_selected(self, point: np.ndarray | None) -> None:
        _set(self.selected, pos=EMPTY if point is None else _f32(np.reshape(point, (1, 3))))

    def set_ghost(self, segments: np.ndarray) -> None:
        self._ghost = _f32(segments)
        self._update_paths()

    def set_ghost_visible(self, visible: bool) -> None:
        self._ghost_visible = bool(visible)
        self._update_paths()

    @property
    def ghost_visible(self) -> bool:
        return self._ghost_visible

    def _update_paths(self) -> None:
        """The ghost's segments and the two trajectories (polylines as segments) in one item."""
        parts, cols = [], []
        if self._ghost_visible and len(self._ghost):
            parts.append(self._ghost)
            cols.append(np.tile(np.float32(colors.GHOST), (len(self._ghost), 1)))
        for path, colour in (
            (self._original, colors.TRAJECTORY_ORIGINAL),
            (self._edited, colors.TRAJECTORY_EDITED),
        ):
            if len(path) >= 2:
                segs = np.stack([path[:-1], path[1:]], axis=1).reshape(-1, 3)
                parts.append(segs)
                cols.append(np.tile(np.float32(colour), (len(segs), 1)))
        if not parts:
            _set(self.paths, pos=EMPTY)
            return
        _set(self.paths, pos=np.concatenate(parts), color=np.concatenate(cols))

    def set_effectors(self, points: np.ndarray, activities: np.ndarray, selected: int) -> None:
        """Rings (K, 3) in their activity colour (K,); the `selected` one drawn larger."""
        self._effector_data = (points, activities, selected)
        if not len(points):
            _set(self.effectors, pos=EMPTY)
            return
        size = np.full(len(points), EFFECTOR_PX * self._ratio, dtype=np.float32)
        if 0 <= selected < len(size):
            size[selected] = EFFECTOR_SELECTED_PX * self._ratio
        _set(self.effectors, pos=_f32(points), color=colors.activity_rgba(activities), size=size)

    def set_goals(self, points: np.ndarray, activities: np.ndarray, effectors: np.ndarray) -> None:
        """Goal discs (M, 3) in their activity colour (M,), a thin line to the effector (M, 3)
        of each active one."""
        self._goal_data = (points, activities, effectors)
        if not len(points):
            _set(self.goals, pos=EMPTY)
            _set(self.goal_lines, pos=EMPTY)
            return
        size = np.full(len(points), GOAL_PX * self._ratio, dtype=np.float32)
        _set(self.goals, pos=_f32(points), color=colors.activity_rgba(activities), size=size)
        active = np.flatnonzero(np.asarray(activities) > 0.0)
        if not len(active):
            _set(self.goal_lines, pos=EMPTY)
            return
        segs = np.stack([points[active], effectors[active]], axis=1).reshape(-1, 3)
        col = np.repeat(colors.activity_rgba(np.asarray(activities)[active], alpha=0.8), 2, axis=0)
        _set(self.goal_lines, pos=_f32(segs), color=col)

    def set_planted(self, points: np.ndarray, activities: np.ndarray) -> None:
        """Squares round the foot points (P, 3) planted on this frame, in the activity colour of
        the goal planting each (P,): red while fully planted, through yellow on its ramps."""
        self._planted_data = (points, activities)
        if not len(points):
            _set(self.planted, pos=EMPTY)
            return
        size = np.full(len(points), PLANTED_PX * self._ratio, dtype=np.float32)
        _set(self.planted, pos=_f32(points), color=colors.activity_rgba(activities), size=size)

    def set_instantaneous(self, points: np.ndarray) -> None:
        _set(self.instant, pos=_f32(points))

    def set_trajectories(self, original: np.ndarray, edited: np.ndarray) -> None:
        self._original, self._edited = _f32(original), _f32(edited)
        self._update_paths()


def paint_axis_gizmo(widget: QtGui.QPaintDevice, eye_from_clip: np.ndarray) -> None:
    """Clip-world axes (X red, Y green, Z blue, as in every DCC tool) in the bottom-left corner
    of `widget`, turning with the camera; `eye_from_clip` (3, 3) maps clip axes to eye space."""
    origin = QtCore.QPointF(42.0, widget.height() - 42.0)
    length = 28.0
    axis_colors = (colors.AXIS_X, colors.AXIS_Y, colors.AXIS_Z)
    painter = QtGui.QPainter(widget)
    try:
        painter.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        font = painter.font()
        font.setBold(True)
        font.setPointSizeF(8.5)
        painter.setFont(font)
        for i in np.argsort(eye_from_clip[2]):  # farthest first, so the nearest is on top
            x, y = eye_from_clip[0, i], -eye_from_clip[1, i]  # eye y is up, widget y is down
            painter.setPen(QtGui.QPen(rgba_qcolor(axis_colors[i]), 2.0))
            painter.drawLine(origin, origin + QtCore.QPointF(x * length, y * length))
            label = origin + QtCore.QPointF(x * (length + 9), y * (length + 9))
            painter.drawText(
                QtCore.QRectF(label.x() - 6, label.y() - 7, 12, 14),
                QtCore.Qt.AlignmentFlag.AlignCenter,
                "XYZ"[i],
            )
    finally:
        painter.end()
