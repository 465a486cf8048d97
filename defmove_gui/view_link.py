"""The link between the document and the 3D view: what the view shows, and what its mouse does.

The document's events schedule a redraw of the current frame (coalesced: one per event-loop
turn) and, less often, of the selected effector's whole-clip trajectories (a full FK of the
clip: 90-180 ms on a long clip, so computed on a worker thread, the newest request only). Clicks
select; a goal drag is shown live and becomes one undo command on release (`EditActions`'
live edits), or nothing at all when cancelled. During the drag the solver previews the
current frame for the newest goal position and re-solves the rest after the release
(`SolveController.begin_drag` / `end_drag`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from defmove_gui import scene
from defmove_gui.actions import EditActions
from defmove_gui.clip_orientation import show_skeleton
from defmove_gui.document import Document
from defmove_gui.viewport.skeleton_view import GoalMarker, SkeletonView
from defmove_gui.workers import NewestOnlyThread
from solver.files.units import ClipUnits
from solver.kinematics import Pose, forward_kinematics, point_in_joint
from solver.skeleton import Skeleton

if TYPE_CHECKING:
    from defmove_gui.workers import SolveController

TRAJECTORY_INTERVAL_MS = 250  # the whole-clip trajectory costs a full FK: a few times a second


@dataclass(frozen=True, eq=False)
class PathsRequest:
    """Request `number`: the paths of the point `offset` (3,) in joint `effector`, over the
    original `pose` and over the edited `channels` (F, C) of `skeleton`."""

    number: int
    skeleton: Skeleton
    channels: np.ndarray
    original: Pose
    effector: int
    offset: np.ndarray
    com: object = None  # a centre-of-mass BoundConstraint: its path instead (v2)


class ViewLink(QObject):
    """Keeps `view` showing `doc` and turns the view's mouse into selections and edits."""

    _paths_ready = Signal(int, object, object)

    def __init__(
        self,
        doc: Document,
        view: SkeletonView,
        actions: EditActions,
        solver: SolveController | None = None,
    ):
        super().__init__(view)
        self.doc, self.view, self.actions, self.solver = doc, view, actions, solver
        self.units: ClipUnits | None = None
        self._view_timer = _single_shot(self, 0, self.refresh_view)
        self._traj_timer = _single_shot(self, 150, self.refresh_trajectories)
        self._paths_asked = 0  # number of the newest trajectory request
        self._paths = NewestOnlyThread(self._compute_paths, "trajectories")
        self._paths_ready.connect(self._show_paths)
        doc.subscribe(self._on_doc)
        view.jointClicked.connect(self._joint_clicked)
        view.goalClicked.connect(lambda k, g: doc.select(constraint=k, goal=g))
        view.effectorClicked.connect(self._effector_clicked)
        view.goalDragStarted.connect(self._goal_drag_started)
        view.goalDragMoved.connect(self.actions.live_goal_world)
        view.goalDragFinished.connect(self._goal_drag_finished)
        # v2 (issue 10): the rotate gizmo and the joint's context menu
        self._gizmo_start: tuple | None = None
        self.context_menu = None  # the last joint menu shown (tests trigger its actions)
        view.gizmoDragStarted.connect(self._gizmo_drag_started)
        view.gizmoDragMoved.connect(self._gizmo_drag_moved)
        view.gizmoDragFinished.connect(self._gizmo_drag_finished)
        view.jointContextMenu.connect(self.show_joint_menu)

    # ------------------------------------------------------------------ document -> view
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self._on_new_clip()
        if event == "set" and self._preview_coming():
            pass  # the preview's redraw shows this set: one frame drawn per move, not two
        elif event == "preview" and self.solver is not None and self.solver.dragging:
            # a drag's pose, which the view's paint is waiting for: handed over at once
            self._view_timer.stop()
            with self.view.painting_at_once():
                self.refresh_view()
        elif event in ("clip", "set", "frame", "selection", "solution", "preview"):
            self._view_timer.start()
        if event in ("clip", "selection"):
            self._traj_timer.start(0)
        elif event == "solution" and not self._traj_timer.isActive():
            self._traj_timer.start(TRAJECTORY_INTERVAL_MS)

    def _preview_coming(self) -> bool:
        """A goal drag's set change whose preview of the current frame is on its way."""
        s, doc = self.solver, self.doc
        return s is not None and s.dragging and s.is_ready and bool(doc.pending[doc.frame])

    def _on_new_clip(self) -> None:
        clip = self.doc.clip
        self.units = self.doc.units()  # detected, or chosen for this clip (clip_orientation)
        show_skeleton(self.view, clip.skeleton, self.units)  # a signed up axis
        pose = self.doc.original_pose
        if pose is not None:  # the floor at the feet: every joint on up to 200 frames
            frames = np.unique(
                np.linspace(0, clip.n_frames - 1, min(clip.n_frames, 200)).astype(int)
            )
            self.view.set_ground(pose.p_world[frames])

    def refresh_view(self) -> None:
        """Push the current frame's pose, effectors and goals to the 3D view."""
        doc = self.doc
        if doc.clip is None:
            return
        st = scene.view_state(doc)
        view = self.view
        view.set_pose(st.pose, st.end_sites)
        view.set_ghost_pose(st.ghost)
        view.set_selected_joint(doc.selection.joint)
        view.set_effectors(st.effectors, st.effector_activity, doc.selection.constraint)
        markers = [
            GoalMarker(m.constraint, m.goal, m.position, m.activity, m.effector_position)
            for m in st.markers
        ]
        markers = self._balance_markers_on_floor(st, markers)
        markers = self._line_plane_markers_near_effector(st, markers)
        view.set_goal_markers(markers)
        inst = [st.instantaneous] if len(st.instantaneous) else []
        for a in st.aims:  # where an aim is pulled: a white ring, as a point goal's
            if a.wanted is not None and a.activity > 0:
                inst.append((a.origin + a.wanted * a.length)[None])
        view.set_instantaneous_goals(np.concatenate(inst) if inst else None)
        view.set_rotate_gizmo(st.gizmo)
        view.set_v2(st.aims, st.centres_of_mass)
        view.set_planted(st.planted, st.planted_activity)

    def _balance_markers_on_floor(self, st, markers: list[GoalMarker]) -> list[GoalMarker]:
        """A balance goal (the centre of mass on a line along up) counts only by its ground
        point: its marker is drawn there, joined to the centre of mass's ground projection."""
        ground = {c.constraint: c for c in st.centres_of_mass if self.view.balance_on_floor(c)}
        if not ground:
            return markers
        out = []
        for m in markers:
            c = ground.get(m.constraint)
            if c is None:
                out.append(m)
                continue
            pos, eff = self.view.on_floor(np.stack([m.position, c.position]))
            out.append(GoalMarker(m.constraint, m.goal, pos, m.activity, eff))
        return out

    def _line_plane_markers_near_effector(self, st, markers: list[GoalMarker]) -> list[GoalMarker]:
        """A line or plane goal counts only across its line or along its normal: its marker is
        drawn at the equivalent point nearest the effector (a wrist-height goal sits by the
        wrist, not at the far-off x = z = 0 written in the file). A drag of it gives a goal of
        the same meaning."""
        doc = self.doc
        out = []
        for m in markers:
            c = doc.cset.constraints[m.constraint]
            bc = doc.bound.constraints[m.constraint]  # type: ignore[union-attr]
            if bc.task != "point":
                out.append(m)
                continue
            pos = scene.nearest_equivalent(c, m.effector_position, m.position)
            out.append(GoalMarker(m.constraint, m.goal, pos, m.activity, m.effector_position))
        return out

    # ------------------------------------------------------------------ v2 (issue 10)
    def show_joint_menu(self, joint: int, global_pos=None):
        """The joint's context menu: add a point, orientation, aim or centre-of-mass
        constraint on it; selects the joint first (as a left click would)."""
        from defmove_gui.widgets.add_constraint_menu import constraint_menu, show_menu

        doc = self.doc
        if doc.clip is None:
            return None
        if joint >= 0:
            doc.select(joint=joint)
        name = doc.clip.skeleton.names[joint] if joint >= 0 else None
        add = self.actions.add_kind_constraint
        self.context_menu = constraint_menu(self.view.widget, joint, name, add)
        show_menu(self.context_menu, global_pos)
        return self.context_menu

    def _gizmo_drag_started(self, k: int, g: int, axis: int) -> None:
        doc = self.doc
        doc.select(constraint=k, goal=g)
        goal = doc.cset.constraints[k].goals[g]
        self._gizmo_start = (k, g, tuple(goal.value))
        name = doc.cset.constraints[k].name
        self.actions.begin_live(f"Turn goal {g + 1} of {name} about its {'xyz'[axis]} axis")
        if self.solver is not None:
            self.solver.begin_drag()

    def _gizmo_drag_moved(self, k: int, g: int, axis: int, angle: float) -> None:
        if self._gizmo_start is None or self._gizmo_start[:2] != (k, g):
            return
        self.actions.live_goal_rotation(k, g, self._gizmo_start[2], axis, angle)

    def _gizmo_drag_finished(self, k: int, g: int, axis: int, angle: float) -> None:
        self._gizmo_drag_moved(k, g, axis, angle)
        self._gizmo_start = None
        self.actions.end_live()
        if self.solver is not None:
            self.solver.end_drag()

    def refresh_trajectories(self) -> None:
        """The selected effector's original and edited paths over the whole clip, drawn once
        the worker thread has them (an older request's paths are never drawn)."""
        doc = self.doc
        k = doc.selection.constraint
        self._paths_asked += 1
        if doc.clip is None or not 0 <= k < len(doc.cset.constraints):
            self.view.set_trajectories(None, None)
            return
        bc = doc.bound.constraints[k]  # type: ignore[union-attr]
        self._paths.request(
            PathsRequest(
                self._paths_asked,
                doc.clip.skeleton,
                np.array(doc.edited_channels),
                doc.original_pose,  # type: ignore[arg-type]
                bc.effector,
                np.asarray(bc.offset, dtype=float),
                bc if bc.task == "com" else None,
            )
        )

    def _compute_paths(self, req: PathsRequest) -> None:  # on the worker thread
        if req.com is not None:
            from solver.sets.goals import effector_trajectory

            edited_pose = forward_kinematics(req.skeleton, req.channels)
            edited = effector_trajectory(req.com, edited_pose)  # type: ignore[arg-type]
            original = effector_trajectory(req.com, req.original)  # type: ignore[arg-type]
            with contextlib.suppress(RuntimeError):
                self._paths_ready.emit(req.number, original, edited)
            return
        edited = point_in_joint(
            forward_kinematics(req.skeleton, req.channels), req.effector, req.offset
        )
        original = point_in_joint(req.original, req.effector, req.offset)
        with contextlib.suppress(RuntimeError):  # the window closed meanwhile
            self._paths_ready.emit(req.number, original, edited)

    def _show_paths(self, number: int, original: np.ndarray, edited: np.ndarray) -> None:
        if number == self._paths_asked:
            self.view.set_trajectories(original, edited)

    def shutdown(self, timeout: float = 2.0) -> None:
        """Stop the trajectory thread (at exit)."""
        self._paths.stop(timeout)

    # ------------------------------------------------------------------ view -> document
    def _joint_clicked(self, joint: int) -> None:
        if joint >= 0:
            self.doc.select(joint=joint)

    def _effector_clicked(self, k: int) -> None:
        if 0 <= k < len(self.doc.cset.constraints):
            self.doc.select(constraint=k)

    def _goal_drag_started(self, k: int, g: int) -> None:
        self.doc.select(constraint=k, goal=g)
        self.actions.begin_live(f"Move goal {g + 1} of {self.doc.cset.constraints[k].name}")
        if self.solver is not None:
            self.solver.begin_drag()

    def _goal_drag_finished(self, k: int, g: int, world: np.ndarray) -> None:
        self.actions.live_goal_world(k, g, world)
        self.actions.end_live()
        if self.solver is not None:
            self.solver.end_drag()

    def cancel_drag(self) -> None:
        """Esc during a goal drag: the solver leaves its drag mode (the caller puts the set
        back)."""
        self._gizmo_start = None
        if self.solver is not None:
            self.solver.end_drag()


def _single_shot(parent: QObject, msecs: int, slot) -> QTimer:
    timer = QTimer(parent)
    timer.setSingleShot(True)
    timer.setInterval(msecs)
    timer.timeout.connect(slot)
    return timer
