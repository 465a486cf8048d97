"""The 3D view of the editor: the edited skeleton, its ghost, effectors, goals and trajectories.

`SkeletonView` is a pyqtgraph GL view (a native GL window: see below) with one batched GL item
per role (bones, joints, ghost, goal markers, ...), each fed an (N, 3) float32 array, never one
item per bone. Everything passed in is in clip/world coordinates and clip units; the view turns
Z-up or Y-up clips upright for display itself (`camera.display_rotation`) and undoes that in
every position it reports.

Mouse (Maya conventions, plus right-drag orbit for laptop users): left selects a goal marker,
an effector or a joint and drags goals; Alt+left or right orbits; middle or Alt+middle pans;
the wheel or Alt+right zooms. A dragged goal moves on the plane through it facing the camera;
holding X, Y or Z (or Shift for the last axis used) keeps it on that clip-world axis.
`F` frames the character (about 80 % of the view's height); `set_view_preset` turns the camera
to the front, side, top or three-quarter "camera" view of the character (numpad 1 / 3 / 7 / 0
in the window, as in Blender). The joint under the mouse is ringed and named; a click picks
the joint whose drawn sphere is nearest the mouse, so the large joints (a wrist) win over the
small ones crowded round them (the fingers).

The floor grid lies at the character's feet (`set_ground`), not at up = 0.

The view is a `QOpenGLWindow` (pyqtgraph's `GLViewMixin`), a native child window put among
widgets by `QWidget.createWindowContainer`: `view.widget` is that container, what layouts, docks
and focus hold. It swaps on its own, the rest of the window staying raster; as a
`QOpenGLWidget` every frame of the view made Qt compose the whole top-level window with GL
(about 10 ms a frame under software GL: benchmarks/bench_compose.py). So nothing can be laid
over it: widgets that sit on the view go beside it (the notice bar is above it), text on it is
painted in `paintGL` (the joint name, the axis gizmo), and `QWidget.grab()` of the window
leaves the view blank (`grab_window` puts the framebuffer in). Drag-and-drop events that reach
the view are handed to the nearest widget holding it that accepts drops (the main window).

Anti-aliasing only when still: a still frame is drawn into a 4× multisampled framebuffer of the
view's own and resolved into the window; while a drag (of a goal, a gizmo ring or the camera) is
live, frames go straight into the window without multisampling (the resolve was most of a
frame's swap under software GL), until the release or the mouse has rested `STILL_MS`. Grabs
(`grabFramebuffer`, screenshots) are always multisampled.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np
from OpenGL import GL
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from pyqtgraph.Qt import QtCore, QtGui, QtWidgets
from PySide6.QtOpenGL import (
    QOpenGLFramebufferObject,
    QOpenGLFramebufferObjectFormat,
    QOpenGLPaintDevice,
    QOpenGLWindow,
)

from defmove_gui import colors
from defmove_gui.viewport import bone_mesh, camera, picking
from defmove_gui.viewport.goal_drag import AxisKeys, GoalDrag
from defmove_gui.viewport.layers import _OVERLAY, SceneLayers, paint_axis_gizmo, rgba_qcolor
from defmove_gui.viewport.layers import EMPTY as _EMPTY
from defmove_gui.viewport.rotate_gizmo import (
    GIZMO_SIZE,
    GizmoLayer,
    RingDrag,
    pick_ring,
    ring_points,
    start_ring_drag,
)
from defmove_gui.viewport.v2_layers import V2Layers
from solver.names.hanim import hanim_names
from solver.skeleton import Skeleton

Qt = QtCore.Qt

PICK_RADIUS_PX = 9.0  # beyond a joint's drawn sphere: how far off a click may land
FRAME_FILL = 0.8  # F: the character's share of the view's height
# During a goal drag a move's repaint waits up to this long for the pose the move asks for: the
# preview thread solves the frame in a few ms, while a frame of this view takes about 20 ms
# under software GL, so painting the moved marker at once put the new pose a frame later.
POSE_WAIT_MS = 15
SAMPLES = 4  # multisampling of a still frame: smooth lines that stay joined (GL_LINE_SMOOTH
# leaves gaps at the joints of wide line strips on Mesa)
STILL_MS = 250  # a drag's mouse at rest this long: the frame is drawn anti-aliased again
_DRAG_EVENTS = {  # a drag over the view's window, handed to the widgets (`_pass_drag`)
    QtCore.QEvent.Type.DragEnter: QtGui.QDragEnterEvent,
    QtCore.QEvent.Type.DragMove: QtGui.QDragMoveEvent,
    QtCore.QEvent.Type.DragLeave: QtGui.QDragLeaveEvent,
    QtCore.QEvent.Type.Drop: QtGui.QDropEvent,
}


@dataclass(frozen=True, eq=False)
class GoalMarker:
    """One goal as the view draws it: where it is, how active, and the effector it pulls.

    `position` and `effector_position` are (3,) clip-world points in clip units.
    """

    constraint: int
    goal: int
    position: np.ndarray
    activity: float
    effector_position: np.ndarray


class SkeletonView(GLViewMixin, QOpenGLWindow):
    """Interactive 3D view of one skeleton (see the module docstring for mouse and keys).

    A `QOpenGLWindow`; `widget` is the QWidget that holds it (give that to a layout, a dock or
    `setCentralWidget`; `parent` is its parent). `setFocus` and `hasFocus` are the widget's.

    Signals: `jointClicked(joint)` on a left click (-1 for empty space); `effectorClicked(k)`
    when the click also hits effector ring k (an index into `set_effectors`' points);
    `goalClicked(constraint, goal)` on a left press on a goal marker, then, once the mouse has
    moved a few pixels, `goalDragStarted(c, g)`, `goalDragMoved(c, g, position)` per move and
    `goalDragFinished(c, g, position)` on release, `position` an np.ndarray (3,) in clip-world
    coordinates and clip units (the display turn undone). One drag is one undo step for the
    receiver: apply Moved live, commit on Finished.
    """

    jointClicked = QtCore.Signal(int)  # noqa: N815 (Qt naming)
    effectorClicked = QtCore.Signal(int)  # noqa: N815
    goalClicked = QtCore.Signal(int, int)  # noqa: N815
    goalDragStarted = QtCore.Signal(int, int)  # noqa: N815
    goalDragMoved = QtCore.Signal(int, int, object)  # noqa: N815
    goalDragFinished = QtCore.Signal(int, int, object)  # noqa: N815
    # the rotate gizmo of an orientation goal (v2): (constraint, goal, axis 0-2, radians)
    gizmoDragStarted = QtCore.Signal(int, int, int)  # noqa: N815
    gizmoDragMoved = QtCore.Signal(int, int, int, float)  # noqa: N815
    gizmoDragFinished = QtCore.Signal(int, int, int, float)  # noqa: N815
    # a right click (no drag) on a joint, or on nothing (-1): (joint, global position)
    jointContextMenu = QtCore.Signal(int, object)  # noqa: N815

    def __init__(self, parent: QtWidgets.QWidget | None = None):
        super().__init__()
        # A depth buffer (a QOpenGLWidget's has one, a window's only when asked), no
        # multisampling in the window itself: a still frame is drawn multisampled into a
        # framebuffer of the view's own (`_antialiased_target`), a frame during a drag straight
        # into the window. Before the native window exists.
        fmt = self.format()
        fmt.setSamples(0)
        fmt.setDepthBufferSize(24)
        fmt.setStencilBufferSize(8)
        self.setFormat(fmt)
        self.widget = QtWidgets.QWidget.createWindowContainer(self, parent)
        # The container owns the window (its QObject parent is the container's holder window)
        # and deletes it with itself. PySide does not know: it would delete the window itself
        # when this object is collected or at exit, before the container, and Qt then crashes
        # destroying the container (QWindowContainer::toplevelAboutToBeDestroyed). Tell it,
        # through QObject's parent() (QWindow.parent() would make the holder our child: a
        # cycle PySide then loops on).
        QtCore.QObject.setParent(self, QtCore.QObject.parent(self))
        self.widget.setObjectName("skeleton_view")
        self.widget.setMinimumSize(200, 150)
        self.widget.setFocusPolicy(Qt.FocusPolicy.ClickFocus)  # as a GLViewWidget's
        self.setBackgroundColor(rgba_qcolor(colors.BACKGROUND))
        self.setCameraPosition(distance=400.0, elevation=12.0, azimuth=-60.0)
        self.opts["fov"] = 45.0

        self._R = np.eye(3)  # clip -> display
        self._skeleton: Skeleton | None = None
        self._scale = 100.0
        self._bones = np.zeros((0, 2), dtype=np.int64)  # into [joints, end sites]
        self._pose = _EMPTY  # (J, 3) display
        self._ends = _EMPTY  # (E, 3) display
        self._selected = -1
        self._hover = -1
        self._radii = np.zeros(0)  # (J,) joint sphere radii, clip units
        self._sides = (-1, -1)  # left and right joints (hips or shoulders) for the facing
        self._effectors = _EMPTY
        self._markers: list[GoalMarker] = []
        self._marker_pos = _EMPTY  # (M, 3) display, follows a drag locally
        self._follow_root = False
        self._frame_on_next_pose = True
        self._keep_framed = False  # re-frame on resize until the user moves the camera

        self._drag: GoalDrag | None = None
        self._nav: str | None = None
        self._last_xy = (0.0, 0.0)
        self._axis_keys = AxisKeys()

        self._layers = SceneLayers(self)
        self._layers.set_pixel_ratio(self.devicePixelRatioF())
        self._layers.set_floor(self._scale)
        # v2 (issue 10): the rotate gizmo, aims and centres of mass
        self._gizmo = GizmoLayer(self, _OVERLAY)
        self._gizmo_state = None  # (constraint, goal, centre (3,), axes (3, 3)) display
        self._gizmo_hover = -1
        self._ring_drag: RingDrag | None = None
        self._v2 = V2Layers(self, _OVERLAY)
        self._v2_data: tuple = ((), ())
        self._right_press: tuple[float, float] | None = None
        self._pose_wait = QtCore.QTimer(self)
        self._pose_wait.setSingleShot(True)
        self._pose_wait.setInterval(POSE_WAIT_MS)
        self._pose_wait.timeout.connect(self._end_pose_wait)
        self._paint_held = False  # a repaint was asked for while waiting for the pose
        self._at_once = False  # a frame being set for `painting_at_once`
        # Anti-aliasing only when still: while a drag (of a goal, a gizmo ring or the camera)
        # is live, frames skip the multisampling, whose resolve is most of a frame's swap
        # under software GL; the frame after the release, or once the mouse has rested
        # STILL_MS, is multisampled again.
        self._live = False
        self._still = QtCore.QTimer(self)
        self._still.setSingleShot(True)
        self._still.setInterval(STILL_MS)
        self._still.timeout.connect(self._end_live)
        self._msaa: QOpenGLFramebufferObject | None = None
        self.last_frame_samples = 0  # samples per pixel of the last frame drawn (tests)

    # ------------------------------------------------------------ the widget's side
    def setFocus(self, reason: Qt.FocusReason = Qt.FocusReason.OtherFocusReason) -> None:  # noqa: N802
        """Give the keyboard focus to the view (its container widget passes it on)."""
        self.widget.setFocus(reason)

    def hasFocus(self) -> bool:  # noqa: N802
        """True when the view's window has the keyboard focus (its keys come here)."""
        return QtGui.QGuiApplication.focusWindow() is self

    def grabFramebuffer(self) -> QtGui.QImage:  # noqa: N802
        """The view as it is now, drawn afresh (as a QOpenGLWidget's grab does: a
        QOpenGLWindow's only reads the back buffer, which holds the last frame drawn, or nothing
        after a swap). Draws into the back buffer without swapping; an empty image when the
        window has no GL context yet (not shown)."""
        if not self.isValid():
            return QtGui.QImage()
        live, self._live = self._live, False  # a picture is always anti-aliased
        try:
            self._draw()
        finally:
            self._live = live
        return super().grabFramebuffer()

    def _draw(self) -> None:
        """Draw a frame into the window's back buffer now (no swap): outside Qt's paint."""
        self.makeCurrent()
        GL.glViewport(0, 0, self.deviceWidth(), self.deviceHeight())
        self.paintGL()

    # ------------------------------------------------------------ anti-aliasing when still
    @property
    def antialiasing(self) -> bool:
        """True when the next frame is drawn multisampled (no drag live)."""
        return not self._live

    def _begin_live(self) -> None:
        """A drag's move: draw without multisampling until the release or a rest."""
        self._live = True
        self._still.start()

    def _end_live(self) -> None:
        """The drag released or resting: the next frame is anti-aliased again."""
        self._still.stop()
        if self._live:
            self._live = False
            self.update()

    def _antialiased_target(self) -> QOpenGLFramebufferObject | None:
        """The multisampled framebuffer of the view's size (made when needed), or None when
        this GL cannot make one (then frames are drawn without anti-aliasing)."""
        size = QtCore.QSize(self.deviceWidth(), self.deviceHeight())
        if self._msaa is None or self._msaa.size() != size:
            self._msaa = None
            fmt = QOpenGLFramebufferObjectFormat()
            fmt.setAttachment(QOpenGLFramebufferObject.Attachment.CombinedDepthStencil)
            fmt.setSamples(SAMPLES)
            fbo = QOpenGLFramebufferObject(size, fmt)
            if fbo.isValid():
                self._msaa = fbo
        return self._msaa

    # ------------------------------------------------------------ repaint during a drag
    def update(self, *args) -> None:
        """Qt's update(), held while a goal drag's move waits for its pose (`_wait_for_pose`)
        or while a frame is set for `painting_at_once`."""
        wait = getattr(self, "_pose_wait", None)  # pyqtgraph's __init__ updates before ours
        if not args and (
            getattr(self, "_at_once", False) or (wait is not None and wait.isActive())
        ):
            self._paint_held = True
            return
        super().update(*args)

    @contextlib.contextmanager
    def painting_at_once(self):
        """Set a frame inside the block; it is drawn and swapped as the block ends, not after
        Qt's requestUpdate() wait (QT_QPA_UPDATE_IDLE_TIME, 5 ms): for the pose a drag's move
        waited for. Repaints asked for inside the block are that frame."""
        self._at_once = True
        try:
            yield
        finally:
            self._at_once = False
            self._pose_wait.stop()
            if self._paint_held:
                self._paint_held = False
                self._paint_now()

    def _paint_now(self) -> None:
        if not (self.isExposed() and self.isValid()):
            super().update()
            return
        self._draw()
        self.context().swapBuffers(self)
        self.frameSwapped.emit()

    def _wait_for_pose(self) -> None:
        """Hold repaints until the next pose arrives (`set_pose`) or POSE_WAIT_MS pass, so that
        a drag's move and the pose solved for it are drawn in one frame."""
        if not self._pose_wait.isActive():
            self._pose_wait.start()

    def _end_pose_wait(self) -> None:
        if self._at_once:
            return  # the block's end draws the frame
        self._pose_wait.stop()
        if self._paint_held:
            self._paint_held = False
            super().update()

    # ------------------------------------------------------------ frames
    def _to_display(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        return p @ self._R.T

    def _to_clip(self, d: np.ndarray) -> np.ndarray:
        return np.asarray(d, dtype=np.float64) @ self._R

    # ---------------------------------------------------------- public API
    def set_skeleton(self, skeleton: Skeleton, up_axis: str, scale_hint: float) -> None:
        """Show `skeleton` (drawn once a pose arrives); `scale_hint` ~ its height in clip units.

        Clears pose, ghost, selection, effectors, goals and trajectories; the next pose is framed.
        """
        self._R = camera.display_rotation(up_axis)
        self._skeleton = skeleton
        self._scale = float(scale_hint) if scale_hint > 0 and math.isfinite(scale_hint) else 100.0
        self._radii = bone_mesh.joint_radii(skeleton, self._scale)
        self._sides = _left_right(list(skeleton.names))
        self._hover = -1
        n_j = skeleton.n_joints
        owners = [j for j, joint in enumerate(skeleton.joints) for _ in joint.end_sites]
        end_bones = np.stack([np.array(owners), n_j + np.arange(len(owners))], axis=1)
        self._bones = np.concatenate([skeleton.bones, end_bones.reshape(-1, 2)]).astype(np.int64)
        self._pose = self._ends = self._effectors = _EMPTY
        self._markers, self._marker_pos = [], _EMPTY
        self._selected = -1
        self._drag = None
        self._ring_drag = None
        self._end_pose_wait()
        self.set_rotate_gizmo(None)
        self.set_v2(None, None)
        self._frame_on_next_pose = True
        self._layers.set_floor(self._scale)
        self._update_skeleton()
        self._layers.set_ghost(_EMPTY)
        self._layers.set_effectors(_EMPTY, np.zeros(0), -1)
        self._update_goals()
        self.set_planted(None)
        self.set_instantaneous_goals(None)
        self.set_trajectories(None, None)

    def set_pose(self, p_world: np.ndarray, end_sites: np.ndarray | None = None) -> None:
        """Joint positions (J, 3) and End Site positions (E, 3) of the pose to draw."""
        pose = self._to_display(p_world)
        if self._skeleton is not None and len(pose) != self._skeleton.n_joints:
            raise ValueError(f"pose has {len(pose)} joints, skeleton {self._skeleton.n_joints}")
        ends = _EMPTY if end_sites is None else self._to_display(end_sites)
        if self._follow_root and len(self._pose) and len(pose):
            # keep the camera's offset from the root: the character stays put on screen
            c = self.opts["center"]
            d = pose[0] - self._pose[0]
            self.opts["center"] = QtGui.QVector3D(c.x() + d[0], c.y() + d[1], c.z() + d[2])
        self._pose, self._ends = pose, ends
        self._end_pose_wait()
        self._update_skeleton()
        if self._frame_on_next_pose and len(pose):
            self._frame_on_next_pose = False
            self.frame_character(None)

    def set_ground(self, points_world: np.ndarray) -> None:
        """Put the floor under the character: `points_world` (F, N, 3) clip-world points over
        the clip (e.g. every joint on sampled frames). The floor is at the 5th percentile of the
        frames' lowest points (a glitch or a jump does not lift it), centred under the first
        frame's points."""
        p = np.asarray(points_world, dtype=np.float64)
        if p.ndim != 3 or p.shape[0] == 0 or p.shape[1] == 0:
            return
        d = p @ self._R.T
        lowest = np.nanmin(d[..., 2], axis=1)
        lowest = lowest[np.isfinite(lowest)]
        if not len(lowest):
            return
        level = float(np.percentile(lowest, 5.0))
        centre = np.nanmean(d[0, :, :2], axis=0)
        self._layers.set_floor(self._scale, level, centre if np.isfinite(centre).all() else (0, 0))
        self._update_skeleton()

    @property
    def floor_level(self) -> float:
        """The floor's height in the display frame (up = display z)."""
        return self._layers.floor_level

    def set_ghost_pose(self, p_world: np.ndarray | None) -> None:
        """The original pose (J, 3) drawn as a faint ghost, or None for none."""
        ghost = _EMPTY if p_world is None else self._to_display(p_world)
        bones = self._bones[self._bones.max(axis=1) < len(ghost)] if len(ghost) else []
        self._layers.set_ghost(ghost[bones].reshape(-1, 3) if len(bones) else _EMPTY)

    def set_ghost_visible(self, visible: bool) -> None:
        self._layers.set_ghost_visible(visible)

    def set_selected_joint(self, joint: int) -> None:
        """Highlight joint `joint` (-1 for none)."""
        self._selected = int(joint)
        self._update_selected()

    def set_effectors(self, points: np.ndarray, activities: np.ndarray, selected: int) -> None:
        """Effector points (K, 3) as rings in their activity colour (K,); `selected` is larger."""
        pts = self._to_display(points)
        act = np.asarray(activities, dtype=np.float64).reshape(-1)
        if len(act) != len(pts):
            raise ValueError(f"{len(pts)} effectors but {len(act)} activities")
        self._effectors = pts
        self._layers.set_effectors(pts, act, int(selected))

    def set_goal_markers(self, markers: list[GoalMarker]) -> None:
        """Goals as solid discs in their activity colour, joined to their effector when active."""
        self._markers = list(markers)
        self._marker_pos = (
            self._to_display(np.array([m.position for m in markers])) if markers else _EMPTY
        )
        if self._drag is not None and self._drag.current_display is not None:
            # the document may lag a drag by a solve: keep the grabbed goal under the mouse
            i = self._marker_index(self._drag.constraint, self._drag.goal)
            if i >= 0:
                self._marker_pos[i] = self._drag.current_display
        self._update_goals()

    def set_planted(self, points: np.ndarray | None, activities: np.ndarray | None = None) -> None:
        """Foot points planted on this frame (P, 3), drawn as squares in the activity colour
        (P,) of the goal planting each; None for none."""
        if points is None or not len(points):
            self._layers.set_planted(_EMPTY, np.zeros(0))
            return
        act = np.asarray(activities, dtype=np.float64).reshape(-1)
        if len(act) != len(points):
            raise ValueError(f"{len(points)} planted points but {len(act)} activities")
        self._layers.set_planted(self._to_display(points), act)

    def set_instantaneous_goals(self, points: np.ndarray | None) -> None:
        """Where each effector is pulled on this frame (K, 3), as small white rings."""
        self._layers.set_instantaneous(_EMPTY if points is None else self._to_display(points))

    def set_trajectories(self, original: np.ndarray | None, edited: np.ndarray | None) -> None:
        """The selected effector's path over the clip, original (F, 3) dim, edited (F, 3) bright."""
        self._layers.set_trajectories(
            *(_EMPTY if path is None else self._to_display(path) for path in (original, edited))
        )

    # ---------------------------------------------------------- v2 (issue 10)
    def set_rotate_gizmo(self, gizmo) -> None:
        """The rotate gizmo of an orientation goal (`scene.GizmoState`: clip-world centre and
        target axes), or None for none: three rings about the target's axes."""
        if gizmo is None:
            self._gizmo_state = None
            self._gizmo.set_rings([])
            return
        centre = self._to_display(gizmo.centre)[0]
        axes = self._R @ np.asarray(gizmo.axes, dtype=np.float64)
        self._gizmo_state = (int(gizmo.constraint), int(gizmo.goal), centre, axes)
        self._update_gizmo()

    def _update_gizmo(self) -> None:
        st = self._gizmo_state
        if st is None:
            return
        rings = ring_points(st[2], st[3], GIZMO_SIZE * self._scale)
        active = self._ring_drag.axis if self._ring_drag is not None else self._gizmo_hover
        self._gizmo.set_rings(rings, active, self.devicePixelRatioF())

    @property
    def gizmo_rings(self) -> list[np.ndarray]:
        """The rings drawn (three (n + 1, 3) clip-world polylines; empty: no gizmo)."""
        return [self._to_clip(r) for r in self._gizmo.rings]

    def set_v2(self, aims, coms) -> None:
        """Aims (`scene.AimState`s) and centres of mass (`scene.ComState`s) of this frame (None:
        none). A centre of mass's balance goals (a line along up) are drawn on the floor."""
        self._v2_data = (tuple(aims or ()), tuple(coms or ()))
        self._update_v2()

    def _update_v2(self) -> None:
        aims, coms = self._v2_data
        draw_aims = []
        for a in aims:
            o = self._to_display(a.origin)[0]
            end = o + self._R @ (np.asarray(a.axis) * a.length)
            wanted = None
            if a.wanted is not None and a.activity > 0:
                wanted = o + self._R @ (np.asarray(a.wanted) * a.length)
            draw_aims.append((o, end, wanted))
        draw_coms = []
        for c in coms:
            goals = self._to_display(c.goals) if len(c.goals) else np.zeros((0, 3))
            draw_coms.append(
                (
                    self._to_display(c.position)[0],
                    self._to_display(c.original)[0],
                    c.activity,
                    goals if self.balance_on_floor(c) else np.zeros((0, 3)),
                )
            )
        self._v2.ratio = self.devicePixelRatioF()
        self._v2.set_data(draw_aims, draw_coms, self.floor_level)

    def balance_on_floor(self, com) -> bool:
        """True when a centre of mass holds a line along the up axis (only its ground point
        counts): its goals are shown on the floor."""
        if com.line is None:
            return False
        up = self._R.T @ np.array([0.0, 0.0, 1.0])
        return abs(float(np.asarray(com.line) @ up)) > 0.99

    def on_floor(self, points: np.ndarray) -> np.ndarray:
        """Clip-world points (N, 3) dropped onto the floor along the up axis (clip-world)."""
        d = self._to_display(points)
        d[:, 2] = self.floor_level
        return self._to_clip(d)

    def frame_character(self, points: np.ndarray | None = None, fill: float = FRAME_FILL) -> None:
        """Aim the camera at `points` (N, 3) clip world, or the current pose, and fit them in:
        `fill` of the view's height (at most 90 % of its width), from where the camera is."""
        pts = (
            np.concatenate([self._pose, self._ends]) if points is None else self._to_display(points)
        )
        if len(pts) == 0 or not np.isfinite(pts).any():
            return
        aspect = self.width() / max(self.height(), 1)
        view = np.array(self.viewMatrix().copyDataTo(), dtype=np.float64).reshape(4, 4)
        centre, distance = camera.fit_to_view(
            pts, view[:3, :3], self.opts["fov"], aspect, fill=fill, min_extent=0.05 * self._scale
        )
        self.setCameraPosition(pos=QtGui.QVector3D(*centre.tolist()), distance=distance)
        self._keep_framed = points is None

    def set_view_preset(self, name: str) -> None:
        """Look at the character from its front, its right side, above, or the three-quarter
        "camera" view (`camera.PRESETS`), and frame it."""
        left, right = self._sides
        pts = self._pose
        ok = len(pts) and max(left, right) < len(pts)
        forward = camera.facing(pts, left, right) if ok else np.array([0.0, -1.0, 0.0])
        elevation, azimuth = camera.preset_angles(name, forward)
        self.setCameraPosition(elevation=elevation, azimuth=azimuth)
        self.frame_character(None)

    def character_screen_extent(self) -> tuple[float, float]:
        """The current pose's projected (width, height) as fractions of the view's (tests)."""
        pts = np.concatenate([self._pose, self._ends]) if len(self._pose) else _EMPTY
        if not len(pts):
            return 0.0, 0.0
        view, proj, vp = self.view_matrices()
        px = picking.project(pts, view, proj, vp)[0]
        return float(np.ptp(px[:, 0]) / vp[2]), float(np.ptp(px[:, 1]) / vp[3])

    def set_follow_root(self, follow: bool) -> None:
        """When on, the camera moves with the root so the character stays centred on screen."""
        self._follow_root = bool(follow)

    # ---------------------------------------------------- matrices for picking
    def view_matrices(self) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]:
        """(view (4, 4), projection (4, 4), viewport) as drawn; viewport in widget pixels.

        Widget pixels are logical (device-independent) pixels: the projection depends only on
        the aspect ratio, so mouse positions pick correctly at any device pixel ratio.
        """
        vp = (0.0, 0.0, float(self.width()), float(self.height()))
        view = np.array(self.viewMatrix().copyDataTo(), dtype=np.float64).reshape(4, 4)
        proj = self.projectionMatrix(vp, vp)
        return view, np.array(proj.copyDataTo(), dtype=np.float64).reshape(4, 4), vp

    def project_clip_points(self, points: np.ndarray) -> np.ndarray:
        """Clip-world points (N, 3) -> widget pixels (N, 2), top-left origin (for tests, tools)."""
        view, proj, vp = self.view_matrices()
        return picking.project(self._to_display(points), view, proj, vp)[0]

    # ------------------------------------------------------------- drawing
    def _update_skeleton(self) -> None:
        pts = np.concatenate([self._pose, self._ends]) if len(self._pose) else _EMPTY
        ok = len(pts) and len(self._bones) and self._bones.max() < len(pts)
        radii = self._radii if len(self._radii) == len(self._pose) else np.zeros(len(self._pose))
        segments = pts[self._bones].reshape(-1, 3) if ok else _EMPTY
        self._layers.set_skeleton(segments, self._pose, radii, self._scale)
        self._update_selected()
        self._update_hover()

    def _update_hover(self) -> None:
        ok = 0 <= self._hover < len(self._pose)
        self._layers.set_hover(self._pose[self._hover] if ok else None)

    @property
    def hovered_joint(self) -> int:
        """The joint under the mouse (-1 for none)."""
        return self._hover

    def _update_selected(self) -> None:
        ok = 0 <= self._selected < len(self._pose)
        self._layers.set_selected(self._pose[self._selected] if ok else None)

    def _update_goals(self) -> None:
        m = self._markers
        act = np.array([g.activity for g in m], dtype=np.float64)
        eff = self._to_display(np.array([g.effector_position for g in m])) if m else _EMPTY
        self._layers.set_goals(self._marker_pos, act, eff)

    def paintGL(self) -> None:  # noqa: N802 (Qt's name)
        target = None if self._live else self._antialiased_target()
        device: QtGui.QPaintDevice = self
        if target is not None:
            target.bind()
            GL.glViewport(0, 0, target.width(), target.height())
            device = _TargetPaintDevice(self, target)
        super().paintGL()
        view = np.array(self.viewMatrix().copyDataTo(), dtype=np.float64).reshape(4, 4)
        paint_axis_gizmo(device, view[:3, :3] @ self._R)
        if 0 <= self._hover < len(self._pose) and self._skeleton is not None:
            xy = self.project_clip_points(self._to_clip(self._pose[self._hover]))[0]
            if np.isfinite(xy).all():
                paint_label(device, xy, self._skeleton.names[self._hover])
        if target is not None:
            # resolve the samples into the window's framebuffer
            QOpenGLFramebufferObject.blitFramebuffer(None, target)
            QOpenGLFramebufferObject.bindDefault()
        self.last_frame_samples = 0 if target is None else target.format().samples()

    # --------------------------------------------------------------- picking
    def _marker_index(self, constraint: int, goal: int) -> int:
        for i, m in enumerate(self._markers):
            if m.constraint == constraint and m.goal == goal:
                return i
        return -1

    def _pick(self, points: np.ndarray, xy: tuple[float, float]) -> int:
        if len(points) == 0:
            return -1
        view, proj, vp = self.view_matrices()
        return picking.pick_nearest(points, xy, view, proj, vp, PICK_RADIUS_PX)

    def pick_joint(self, xy: tuple[float, float]) -> int:
        """The joint whose drawn sphere is nearest the mouse at widget pixel `xy` (-1: none)."""
        if len(self._pose) == 0:
            return -1
        view, proj, vp = self.view_matrices()
        radii = self._radii if len(self._radii) == len(self._pose) else np.zeros(len(self._pose))
        return picking.pick_sphere(self._pose, radii, xy, view, proj, vp, PICK_RADIUS_PX)

    def _drag_position(
        self, d: GoalDrag, xy: tuple[float, float], modifiers: QtCore.Qt.KeyboardModifier
    ) -> np.ndarray:
        """Where the grabbed goal is for the mouse at `xy`, in the display frame."""
        view, proj, vp = self.view_matrices()
        origin, direction = picking.unproject_ray(xy, view, proj, vp)
        axis = self._axis_keys.axis(modifiers)
        return d.position(origin, direction, None if axis is None else self._R[:, axis])

    # ----------------------------------------------------------------- mouse
    def mousePressEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        if not self.hasFocus():
            self.setFocus(Qt.FocusReason.MouseFocusReason)  # click focus, as a widget's
        xy = (ev.position().x(), ev.position().y())
        self._last_xy = xy
        alt = bool(ev.modifiers() & Qt.KeyboardModifier.AltModifier)
        button = ev.button()
        if button == Qt.MouseButton.LeftButton and not alt:
            self._nav = None
            self._left_press(xy)
        elif button == Qt.MouseButton.LeftButton or (
            button == Qt.MouseButton.RightButton and not alt
        ):
            self._nav = "orbit"
            # a right click that does not move opens the joint's menu on release
            self._right_press = xy if button == Qt.MouseButton.RightButton else None
        elif button == Qt.MouseButton.RightButton:
            self._nav = "zoom"
        elif button == Qt.MouseButton.MiddleButton:
            self._nav = "pan"
        ev.accept()

    def _left_press(self, xy: tuple[float, float]) -> None:
        if self._gizmo_press(xy):
            return
        g = self._pick(self._marker_pos, xy)
        if g >= 0:
            m = self._markers[g]
            view, proj, vp = self.view_matrices()
            forward = picking.camera_forward(view)
            start = self._marker_pos[g].astype(np.float64)
            origin, direction = picking.unproject_ray(xy, view, proj, vp)
            hit = picking.drag_on_camera_plane(start, origin, direction, forward)
            self._drag = GoalDrag(m.constraint, m.goal, xy, start, start - hit, forward)
            self.goalClicked.emit(m.constraint, m.goal)
            return
        self._drag = None
        joint = self.pick_joint(xy)
        self.jointClicked.emit(joint)
        k = self._pick(self._effectors, xy)
        if k >= 0:
            self.effectorClicked.emit(k)

    def mouseMoveEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        xy = (ev.position().x(), ev.position().y())
        dx, dy = xy[0] - self._last_xy[0], xy[1] - self._last_xy[1]
        self._last_xy = xy
        if self._ring_drag is not None and ev.buttons() & Qt.MouseButton.LeftButton:
            self._gizmo_move(xy)
            ev.accept()
            return
        if (
            self._right_press is not None
            and math.hypot(xy[0] - self._right_press[0], xy[1] - self._right_press[1])
            >= QtWidgets.QApplication.startDragDistance() / 2
        ):
            self._right_press = None  # a right drag orbits: no context menu
        if not ev.buttons() and self._gizmo_state is not None:
            self._set_gizmo_hover(self._pick_gizmo(xy))
        d = self._drag
        if d is not None and ev.buttons() & Qt.MouseButton.LeftButton:
            if not d.started:
                moved = math.hypot(xy[0] - d.press_xy[0], xy[1] - d.press_xy[1])
                if moved < QtWidgets.QApplication.startDragDistance() / 2:
                    return
                d.started = True
                self.goalDragStarted.emit(d.constraint, d.goal)
            self._wait_for_pose()
            self._begin_live()
            self._move_drag(d, self._drag_position(d, xy, ev.modifiers()))
            self.goalDragMoved.emit(d.constraint, d.goal, self._to_clip(d.current_display))
        elif self._nav is not None:
            self._navigate(dx, dy)
        elif not ev.buttons():
            self._set_hover(self.pick_joint(xy))
        ev.accept()

    def _set_hover(self, joint: int) -> None:
        if joint != self._hover:
            self._hover = joint
            self._update_hover()
            self.update()

    def _navigate(self, dx: float, dy: float) -> None:
        self._keep_framed = False
        self._begin_live()
        if self._nav == "orbit":
            self.orbit(-dx * 0.5, dy * 0.5)
        elif self._nav == "pan":
            self.pan(dx, dy, 0, relative="view")
        elif self._nav == "zoom":
            self.opts["distance"] *= math.exp(-(dx - dy) * 0.005)
            self.update()

    def _move_drag(self, d: GoalDrag, p_display: np.ndarray) -> None:
        d.current_display = p_display
        i = self._marker_index(d.constraint, d.goal)
        if i >= 0:
            self._marker_pos = self._marker_pos.copy()
            self._marker_pos[i] = p_display
            self._update_goals()

    def mouseReleaseEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        if ev.button() == Qt.MouseButton.LeftButton and self._ring_drag is not None:
            self._gizmo_release((ev.position().x(), ev.position().y()))
        if ev.button() == Qt.MouseButton.RightButton and self._right_press is not None:
            xy = self._right_press
            self._right_press = None
            self.jointContextMenu.emit(
                self.pick_joint(xy), self.mapToGlobal(QtCore.QPoint(int(xy[0]), int(xy[1])))
            )
        d = self._drag
        if ev.button() == Qt.MouseButton.LeftButton and d is not None:
            self._drag = None
            if d.started:
                xy = (ev.position().x(), ev.position().y())
                p = self._drag_position(d, xy, ev.modifiers())
                self.goalDragFinished.emit(d.constraint, d.goal, self._to_clip(p))
        if not ev.buttons():
            self._nav = None
            self._end_live()
        ev.accept()

    def cancel_drag(self) -> None:
        """Forget a goal drag in progress: no more drag signals until the next press (the
        receiver puts the goal back; the next `set_goal_markers` draws it there)."""
        self._drag = None
        self._ring_drag = None
        self._end_live()

    # ------------------------------------------------------------ gizmo mouse
    def _pick_gizmo(self, xy: tuple[float, float]) -> int:
        if self._gizmo_state is None or not self._gizmo.rings:
            return -1
        view, proj, vp = self.view_matrices()
        return pick_ring(self._gizmo.rings, xy, view, proj, vp)

    def _set_gizmo_hover(self, axis: int) -> None:
        if axis != self._gizmo_hover:
            self._gizmo_hover = axis
            self._update_gizmo()
            self.update()

    def _gizmo_press(self, xy: tuple[float, float]) -> bool:
        """A press on a ring starts a ring drag (True)."""
        axis = self._pick_gizmo(xy)
        if axis < 0:
            return False
        k, g, centre, axes = self._gizmo_state  # type: ignore[misc]
        view, proj, vp = self.view_matrices()
        self._drag = None
        self._ring_drag = start_ring_drag(
            k, g, axis, xy, self._gizmo.rings, centre, axes, view, proj, vp
        )
        self._update_gizmo()
        self.goalClicked.emit(k, g)
        return True

    def _ring_angle(self, xy: tuple[float, float]) -> float:
        d = self._ring_drag
        view, proj, vp = self.view_matrices()
        origin, direction = picking.unproject_ray(xy, view, proj, vp)
        return d.angle_for(xy, origin, direction)  # type: ignore[union-attr]

    def _gizmo_move(self, xy: tuple[float, float]) -> None:
        d = self._ring_drag
        if d is None:
            return
        if not d.started:
            moved = math.hypot(xy[0] - d.press_xy[0], xy[1] - d.press_xy[1])
            if moved < QtWidgets.QApplication.startDragDistance() / 2:
                return
            d.started = True
            self.gizmoDragStarted.emit(d.constraint, d.goal, d.axis)
        d.angle = self._ring_angle(xy)
        self._begin_live()
        self.gizmoDragMoved.emit(d.constraint, d.goal, d.axis, float(d.angle))

    def _gizmo_release(self, xy: tuple[float, float]) -> None:
        d = self._ring_drag
        if d is not None and d.started:
            d.angle = self._ring_angle(xy)
        self._ring_drag = None
        if d is not None and d.started:
            self.gizmoDragFinished.emit(d.constraint, d.goal, d.axis, float(d.angle))
        self._update_gizmo()

    def wheelEvent(self, ev: QtGui.QWheelEvent) -> None:  # noqa: N802
        delta = ev.angleDelta().y() or ev.angleDelta().x()
        self._keep_framed = False
        self.opts["distance"] *= 0.999**delta
        self.update()
        ev.accept()

    # ------------------------------------------------------------------ keys
    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802
        key = ev.key()
        if self._axis_keys.press(key, ev.isAutoRepeat()):
            ev.accept()
        elif key == Qt.Key.Key_F and not ev.modifiers():
            self.frame_character(None)
            ev.accept()
        else:
            # arrows, space, ...: the window's transport shortcuts own them
            ev.ignore()

    def keyReleaseEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802
        if self._axis_keys.release(ev.key(), ev.isAutoRepeat()):
            ev.accept()
        else:
            ev.ignore()

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802
        super().resizeEvent(ev)
        if self._keep_framed:
            # a first layout or a dock resize must not leave the character cut off
            self.frame_character(None)

    def focusOutEvent(self, ev: QtGui.QFocusEvent) -> None:  # noqa: N802
        self._axis_keys.clear()  # a key released elsewhere must not stick
        super().focusOutEvent(ev)

    def event(self, ev: QtCore.QEvent) -> bool:
        t = ev.type()
        if t == QtCore.QEvent.Type.Leave:
            self._set_hover(-1)
        elif t == QtCore.QEvent.Type.DevicePixelRatioChange:
            self._layers.set_pixel_ratio(self.devicePixelRatioF())
        elif t in _DRAG_EVENTS:
            return self._pass_drag(ev)
        return super().event(ev)

    # --------------------------------------------------------------- drops
    def _pass_drag(self, ev: QtCore.QEvent) -> bool:
        """A drag over the view (or a drop on it) as if over its widget: handed to the nearest
        widget holding the view that accepts drops, at the same place; refused with none. (The
        container itself accepts drops only to hand them to this window: Qt's window
        container forwards every drag over it to the embedded window, where they would stop.)"""
        target = self.widget.parentWidget()
        while target is not None and not target.acceptDrops():
            target = target.parentWidget()
        if target is None:
            ev.ignore()
            return True
        if ev.type() == QtCore.QEvent.Type.DragLeave:
            QtWidgets.QApplication.sendEvent(target, QtGui.QDragLeaveEvent())
            return True
        pos = QtCore.QPointF(self.widget.mapTo(target, ev.position().toPoint()))
        kind = _DRAG_EVENTS[ev.type()]
        passed = kind(pos, ev.possibleActions(), ev.mimeData(), ev.buttons(), ev.modifiers())
        QtWidgets.QApplication.sendEvent(target, passed)
        ev.setDropAction(passed.dropAction())
        ev.setAccepted(passed.isAccepted())
        return True


class _TargetPaintDevice(QOpenGLPaintDevice):
    """A QPainter's device for `view`'s multisampled framebuffer `target` (bound): it paints
    into whatever framebuffer is bound, and measures in logical pixels as the view does."""

    def __init__(self, view: SkeletonView, target: QOpenGLFramebufferObject):
        super().__init__(target.size())
        self.setDevicePixelRatio(view.devicePixelRatioF())
        self._logical = (view.width(), view.height())

    def metric(self, m: QtGui.QPaintDevice.PaintDeviceMetric) -> int:
        if m == QtGui.QPaintDevice.PaintDeviceMetric.PdmWidth:
            return self._logical[0]
        if m == QtGui.QPaintDevice.PaintDeviceMetric.PdmHeight:
            return self._logical[1]
        return super().metric(m)


def grab_window(window: QtWidgets.QWidget, view: SkeletonView) -> QtGui.QPixmap:
    """What `window` shows, `view` included: `QWidget.grab()` leaves a native GL window blank,
    so the view's framebuffer is drawn in where its widget is."""
    pixmap = window.grab()
    picture = view.grabFramebuffer()
    if picture.isNull():
        return pixmap
    at = view.widget.mapTo(window, QtCore.QPoint(0, 0))
    painter = QtGui.QPainter(pixmap)
    try:
        painter.drawImage(
            QtCore.QRectF(QtCore.QPointF(at), QtCore.QSizeF(view.widget.size())), picture
        )
    finally:
        painter.end()
    return pixmap


def paint_label(widget: QtGui.QPaintDevice, xy: np.ndarray, text: str) -> None:
    """`text` in a small dark box just above and right of pixel `xy` of `widget` (a view)."""
    painter = QtGui.QPainter(widget)
    try:
        painter.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        font = painter.font()
        font.setPointSizeF(9.0)
        painter.setFont(font)
        metrics = QtGui.QFontMetricsF(font)
        w, h = metrics.horizontalAdvance(text) + 10.0, metrics.height() + 4.0
        x = min(float(xy[0]) + 10.0, widget.width() - w - 2.0)
        y = max(float(xy[1]) - h - 8.0, 2.0)
        box = QtCore.QRectF(x, y, w, h)
        painter.setPen(QtCore.Qt.PenStyle.NoPen)
        painter.setBrush(QtGui.QColor(20, 21, 24, 215))
        painter.drawRoundedRect(box, 3.0, 3.0)
        painter.setPen(QtGui.QColor(240, 242, 245))
        painter.drawText(box, QtCore.Qt.AlignmentFlag.AlignCenter, text)
    finally:
        painter.end()


def _left_right(names: list[str]) -> tuple[int, int]:
    """Indices of the left and right hips (else shoulders) by their H-Anim names, or -1s."""
    hanim = hanim_names(names)
    for left, right in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder")):
        if left in hanim and right in hanim:
            return hanim.index(left), hanim.index(right)
    return -1, -1
