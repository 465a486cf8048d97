"""The link between the document and the 3D view: what the view shows, and what its mouse does.

The document's events schedule a redraw of the current frame (coalesced: one per event-loop
turn) and, less often, of the selected effector's whole-clip trajectories (a full FK). Clicks
select; a goal drag is shown live and becomes one undo command on release (`EditActions`'
live edits), or nothing at all when cancelled.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QObject, QTimer

from defmove_gui import scene
from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.viewport.skeleton_view import GoalMarker, SkeletonView
from solver.files.units import ClipUnits, clip_units
from solver.kinematics import Pose, forward_kinematics

TRAJECTORY_INTERVAL_MS = 250  # the whole-clip trajectory costs a full FK: a few times a second


class ViewLink(QObject):
    """Keeps `view` showing `doc` and turns the view's mouse into selections and edits."""

    def __init__(self, doc: Document, view: SkeletonView, actions: EditActions):
        super().__init__(view)
        self.doc, self.view, self.actions = doc, view, actions
        self.units: ClipUnits | None = None
        self._edited_pose: Pose | None = None  # full edited Pose, for the trajectories
        self._view_timer = _single_shot(self, 0, self.refresh_view)
        self._traj_timer = _single_shot(self, 150, self.refresh_trajectories)
        doc.subscribe(self._on_doc)
        view.jointClicked.connect(self._joint_clicked)
        view.goalClicked.connect(lambda k, g: doc.select(constraint=k, goal=g))
        view.effectorClicked.connect(self._effector_clicked)
        view.goalDragStarted.connect(self._goal_drag_started)
        view.goalDragMoved.connect(self.actions.live_goal_world)
        view.goalDragFinished.connect(self._goal_drag_finished)

    # ------------------------------------------------------------------ document -> view
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self._on_new_clip()
        if event in ("clip", "set", "frame", "selection", "solution"):
            self._view_timer.start()
        if event in ("clip", "selection"):
            self._traj_timer.start(0)
        elif event == "solution" and not self._traj_timer.isActive():
            self._traj_timer.start(TRAJECTORY_INTERVAL_MS)

    def _on_new_clip(self) -> None:
        clip = self.doc.clip
        self.units = clip_units(clip, self.doc.clip_units_override)
        self.view.set_skeleton(clip.skeleton, self.units.up, self.units.height)
        self._edited_pose = None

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
        view.set_goal_markers(
            [
                GoalMarker(m.constraint, m.goal, m.position, m.activity, m.effector_position)
                for m in st.markers
            ]
        )
        view.set_instantaneous_goals(st.instantaneous if len(st.instantaneous) else None)

    def refresh_trajectories(self) -> None:
        """The selected effector's original and edited paths over the whole clip."""
        doc = self.doc
        k = doc.selection.constraint
        if doc.clip is None or not 0 <= k < len(doc.cset.constraints):
            self.view.set_trajectories(None, None)
            return
        self._edited_pose = forward_kinematics(doc.clip.skeleton, doc.edited_channels)
        original, edited = scene.trajectories(doc, k, self._edited_pose)
        self.view.set_trajectories(original, edited)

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

    def _goal_drag_finished(self, k: int, g: int, world: np.ndarray) -> None:
        self.actions.live_goal_world(k, g, world)
        self.actions.end_live()


def _single_shot(parent: QObject, msecs: int, slot) -> QTimer:
    timer = QTimer(parent)
    timer.setSingleShot(True)
    timer.setInterval(msecs)
    timer.timeout.connect(slot)
    return timer
