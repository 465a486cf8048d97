"""The editor's main window: assembly of document, views, commands, solver worker and files.

Layout: the 3D view in the middle, the skeleton tree on the left, the constraint inspector on
the right, the timeline and the error plot at the bottom (all docks, their layout remembered).
Every edit goes through `EditActions` into the one `QUndoStack`; messages to the animator go
through `show_error` / `ask_unsaved` so tests can see them without a modal dialog blocking.
"""

from __future__ import annotations

import logging
import os
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
from PySide6.QtCore import QByteArray, Qt, QTimer, QUrl
from PySide6.QtGui import (
    QAction,
    QCloseEvent,
    QDragEnterEvent,
    QDropEvent,
    QKeySequence,
    QUndoCommand,
    QUndoStack,
)
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QProgressBar,
    QSplitter,
    QTextBrowser,
    QWidget,
)

from defmove_gui import autosave, scene
from defmove_gui.actions import EditActions
from defmove_gui.commands import SetEdit
from defmove_gui.document import Document
from defmove_gui.help import QUICK_START_HTML
from defmove_gui.settings import Settings
from defmove_gui.viewport.skeleton_view import GoalMarker, SkeletonView
from defmove_gui.widgets.constraint_panel import ConstraintPanel
from defmove_gui.widgets.error_plot import ErrorPlot, level_index
from defmove_gui.widgets.skeleton_tree import SkeletonTree
from defmove_gui.widgets.timeline import Timeline
from defmove_gui.workers import SolveController
from solver.binding import bind_constraint_set
from solver.bvh import read_bvh, write_bvh
from solver.constraint_model import ConstraintSet
from solver.constraint_set import load_constraint_set, save_constraint_set
from solver.errors import InputError
from solver.kinematics import forward_kinematics
from solver.units import clip_units

log = logging.getLogger(__name__)

BVH_FILTER = "BVH motion (*.bvh);;All files (*)"
SET_FILTER = "DefMove constraint set (*.json);;All files (*)"
AUTOSAVE_DELAY_MS = 2000


class QtCommand(QUndoCommand):
    """A Qt-free `SetEdit` on the QUndoStack (labels for the menu, merging of repeats)."""

    def __init__(self, command: SetEdit):
        super().__init__(command.label)
        self.command = command

    # An exception escaping these Qt virtuals can take PySide down (seen: a recursion in the
    # undo stack's signals); hand it to the excepthook instead (pytest-qt reports it there).
    def redo(self) -> None:
        try:
            self.command.do()
        except Exception:
            sys.excepthook(*sys.exc_info())

    def undo(self) -> None:
        try:
            self.command.undo()
        except Exception:
            sys.excepthook(*sys.exc_info())

    def id(self) -> int:
        key = self.command.merge_key
        return -1 if key is None else (hash(key) & 0x3FFFFFFF)

    def mergeWith(self, other: QUndoCommand) -> bool:  # noqa: N802 - Qt API
        return isinstance(other, QtCommand) and self.command.merge(other.command)


class MainWindow(QMainWindow):
    """The DefMove editor window."""

    def __init__(self, settings: Settings | None = None, parent: QWidget | None = None):
        super().__init__(parent)
        self.setObjectName("DefMoveMainWindow")
        self.settings = settings or Settings()
        self.doc = Document()
        self.undo_stack = QUndoStack(self)
        self._clean = True
        self.actions = EditActions(self.doc, self.push)
        self.solver = SolveController(self.doc, parent=self)
        self.errors_shown: list[tuple[str, str]] = []
        self._pending_export: str | None = None
        self._units_text = ""
        self._clip_unit = ""
        self._edited_pose = None  # full edited Pose, for the trajectories

        self.setAcceptDrops(True)
        self.resize(1400, 860)
        self._build_autosave()
        self._build_view()
        self._build_docks()
        self._build_actions()
        self._build_menus()
        self._build_status()
        self._connect()
        self._restore_layout()
        self.update_title()

    # ------------------------------------------------------------------ construction
    def _build_autosave(self) -> None:
        self._autosave_timer = QTimer(self)
        self._autosave_timer.setSingleShot(True)
        self._autosave_timer.setInterval(AUTOSAVE_DELAY_MS)
        self._autosave_timer.timeout.connect(self.autosave_now)

    def _build_view(self) -> None:
        self.view = SkeletonView(self)
        self.view.setToolTip("")
        self.setCentralWidget(self.view)
        self._view_timer = QTimer(self)
        self._view_timer.setSingleShot(True)
        self._view_timer.setInterval(0)
        self._view_timer.timeout.connect(self.refresh_view)
        self._traj_timer = QTimer(self)
        self._traj_timer.setSingleShot(True)
        self._traj_timer.setInterval(150)
        self._traj_timer.timeout.connect(self.refresh_trajectories)

    def _dock(self, title: str, name: str, widget: QWidget, area: Qt.DockWidgetArea) -> QDockWidget:
        dock = QDockWidget(title, self)
        dock.setObjectName(name)
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    def _build_docks(self) -> None:
        self.tree = SkeletonTree(self.doc, self)
        self.panel = ConstraintPanel(self.doc, self.actions, self)
        self.timeline = Timeline(self.doc, self)
        self.error_plot = ErrorPlot(self.doc, self)
        self.error_plot.plot.setXLink(self.timeline.plot)
        self.timeline.refresh_rows()  # the link copied the error plot's range: set it back
        # One dock, one time axis: the error curves sit right under the goal rows.
        bottom = QSplitter(Qt.Orientation.Vertical, self)
        bottom.setObjectName("timeline_splitter")
        bottom.addWidget(self.timeline)
        bottom.addWidget(self.error_plot)
        bottom.setStretchFactor(0, 3)
        bottom.setStretchFactor(1, 2)
        bottom.setChildrenCollapsible(False)
        area = Qt.DockWidgetArea
        self.tree_dock = self._dock("Skeleton", "skeleton_dock", self.tree, area.LeftDockWidgetArea)
        self.panel_dock = self._dock(
            "Constraints", "constraints_dock", self.panel, area.RightDockWidgetArea
        )
        self.timeline_dock = self._dock(
            "Timeline and error", "timeline_dock", bottom, area.BottomDockWidgetArea
        )
        self.setCorner(Qt.Corner.BottomLeftCorner, area.LeftDockWidgetArea)
        self.setCorner(Qt.Corner.BottomRightCorner, area.RightDockWidgetArea)
        self.resizeDocks([self.tree_dock, self.panel_dock], [300, 400], Qt.Orientation.Horizontal)
        self.resizeDocks([self.timeline_dock], [330], Qt.Orientation.Vertical)
        self._default_state = self.saveState()

    def _action(
        self,
        text: str,
        tip: str,
        slot,
        shortcut: QKeySequence | str | None = None,
        checkable: bool = False,
    ) -> QAction:
        a = QAction(text, self)
        a.setToolTip(tip)
        a.setStatusTip(tip)
        if shortcut is not None:
            a.setShortcut(QKeySequence(shortcut))
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
        a.setCheckable(checkable)
        (a.toggled if checkable else a.triggered).connect(slot)
        self.addAction(a)
        return a

    def _build_actions(self) -> None:
        A = self._action
        self.open_clip_action = A(
            "&Open clip…",
            "Open a BVH motion clip",
            self.open_clip_dialog,
            QKeySequence.StandardKey.Open,
        )
        self.open_set_action = A(
            "Open constraint &set…",
            "Load a constraint set (JSON) onto this clip",
            self.open_set_dialog,
            "Ctrl+Shift+O",
        )
        self.save_set_action = A(
            "&Save constraint set",
            "Save the constraints to their file",
            self.save_set,
            QKeySequence.StandardKey.Save,
        )
        self.save_set_as_action = A(
            "Save constraint set &as…",
            "Save the constraints to a new file",
            self.save_set_as,
            "Ctrl+Shift+S",
        )
        self.export_action = A(
            "&Export clip…",
            "Write the edited motion as a BVH file",
            self.export_clip_dialog,
            "Ctrl+E",
        )
        self.quit_action = A("&Quit", "Close DefMove", self.close, QKeySequence.StandardKey.Quit)
        self.undo_action = self.undo_stack.createUndoAction(self, "&Undo")
        self.undo_action.setShortcut(QKeySequence("Ctrl+Z"))
        self.undo_action.setToolTip("Undo the last edit (Ctrl+Z)")
        self.redo_action = self.undo_stack.createRedoAction(self, "&Redo")
        self.redo_action.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        self.redo_action.setToolTip("Redo the edit you undid (Ctrl+Shift+Z)")
        self.addAction(self.undo_action)
        self.addAction(self.redo_action)
        self.add_constraint_action = A(
            "Add &constraint on selected joint",
            "Make the selected joint an effector (Ctrl+K)",
            self.add_constraint,
            "Ctrl+K",
        )
        self.add_goal_action = A(
            "Add position &goal",
            "Add a goal at the effector's current position, on around the current frame (Ctrl+G)",
            lambda: self.add_goal("position"),
            "Ctrl+G",
        )
        self.add_offset_goal_action = A(
            "Add &offset goal",
            "Add a goal that shifts the effector from its original motion",
            lambda: self.add_goal("offset"),
            "Ctrl+Shift+G",
        )
        self.duplicate_action = A(
            "&Duplicate constraint",
            "Copy the selected constraint (Ctrl+D)",
            self.duplicate_selected,
            "Ctrl+D",
        )
        self.delete_action = A(
            "De&lete",
            "Delete the selected goal, or the selected constraint when no goal is selected (Del)",
            self.delete_selected,
            QKeySequence.StandardKey.Delete,
        )
        self.ghost_action = A(
            "Show &original (ghost)",
            "Show the unedited motion as a faint ghost",
            self.view.set_ghost_visible,
            None,
            checkable=True,
        )
        self.ghost_action.setChecked(True)
        self.follow_action = A(
            "&Follow the root",
            "Keep the camera moving with the character",
            self.view.set_follow_root,
            None,
            checkable=True,
        )
        self.frame_action = A(
            "F&rame the character",
            "Fit the character in the view (F)",
            lambda: self.view.frame_character(None),
            "F",
        )
        self.reset_layout_action = A(
            "Reset &layout", "Put the panels back where they started", self.reset_layout
        )
        self.play_action = A(
            "&Play / pause", "Play or pause (Space)", self.timeline.toggle_play, "Space"
        )
        self.step_back_action = A(
            "Step &back", "One frame back (←)", lambda: self.timeline.step(-1), "Left"
        )
        self.step_forward_action = A(
            "Step &forward", "One frame on (→)", lambda: self.timeline.step(1), "Right"
        )
        self.jump_back_action = A(
            "Back ten frames",
            "Ten frames back (Shift+←)",
            lambda: self.timeline.step(-10),
            "Shift+Left",
        )
        self.jump_forward_action = A(
            "Forward ten frames",
            "Ten frames on (Shift+→)",
            lambda: self.timeline.step(10),
            "Shift+Right",
        )
        self.first_action = A(
            "First frame", "Go to the first frame (Home)", self.timeline.go_first, "Home"
        )
        self.last_action = A(
            "Last frame", "Go to the last frame (End)", self.timeline.go_last, "End"
        )
        self.quick_start_action = A(
            "&Quick start",
            "The five steps of a first edit",
            self.show_quick_start,
            QKeySequence.StandardKey.HelpContents,
        )
        self.about_action = A("&About DefMove", "What DefMove is", self.show_about)

    def _build_menus(self) -> None:
        mb = self.menuBar()
        m = mb.addMenu("&File")
        for a in (self.open_clip_action, self.open_set_action):
            m.addAction(a)
        self.recent_menu = m.addMenu("Open &recent")
        m.addSeparator()
        for a in (self.save_set_action, self.save_set_as_action, self.export_action):
            m.addAction(a)
        m.addSeparator()
        m.addAction(self.quit_action)
        m = mb.addMenu("&Edit")
        m.addAction(self.undo_action)
        m.addAction(self.redo_action)
        m.addSeparator()
        for a in (
            self.add_constraint_action,
            self.duplicate_action,
            self.add_goal_action,
            self.add_offset_goal_action,
            self.delete_action,
        ):
            m.addAction(a)
        m = mb.addMenu("&View")
        for a in (self.ghost_action, self.follow_action, self.frame_action):
            m.addAction(a)
        m.addSeparator()
        for dock in (self.tree_dock, self.panel_dock, self.timeline_dock):
            m.addAction(dock.toggleViewAction())
        m.addAction(self.reset_layout_action)
        m = mb.addMenu("&Playback")
        for a in (
            self.play_action,
            self.step_back_action,
            self.step_forward_action,
            self.jump_back_action,
            self.jump_forward_action,
            self.first_action,
            self.last_action,
        ):
            m.addAction(a)
        m = mb.addMenu("&Help")
        m.addAction(self.quick_start_action)
        m.addAction(self.about_action)
        tb = self.addToolBar("Main")
        tb.setObjectName("main_toolbar")
        tb.setMovable(False)
        for a in (self.open_clip_action, self.save_set_action, self.export_action):
            tb.addAction(a)
        tb.addSeparator()
        tb.addAction(self.undo_action)
        tb.addAction(self.redo_action)
        tb.addSeparator()
        for a in (self.add_constraint_action, self.add_goal_action):
            tb.addAction(a)
        tb.addSeparator()
        tb.addAction(self.play_action)
        tb.addAction(self.ghost_action)
        self.add_constraint_action.setIconText("+ Constraint")
        self.add_goal_action.setIconText("+ Goal")
        self.open_clip_action.setIconText("Open")
        self.save_set_action.setIconText("Save set")
        self.export_action.setIconText("Export")
        self.play_action.setIconText("▶ Play")
        self.ghost_action.setIconText("Ghost")
        self._rebuild_recent_menu()

    def _build_status(self) -> None:
        sb = self.statusBar()
        self.solve_label = QLabel("", self)
        self.solve_label.setToolTip("What the solver is doing")
        self.solve_bar = QProgressBar(self)
        self.solve_bar.setMaximumWidth(160)
        self.solve_bar.setToolTip("Share of the changed frames solved so far")
        self.solve_bar.setVisible(False)
        self.set_label = QLabel("", self)
        self.set_label.setToolTip("Constraints in the set and the number of priority levels")
        self.units_label = QLabel("", self)
        self.units_label.setToolTip(
            "The clip's length unit and up axis (detected from the skeleton)"
        )
        sb.addWidget(self.solve_label)
        sb.addWidget(self.solve_bar)
        sb.addPermanentWidget(self.set_label)
        sb.addPermanentWidget(self.units_label)

    def _connect(self) -> None:
        self.doc.subscribe(self._on_doc)
        self.undo_stack.cleanChanged.connect(self._clean_changed)
        self.undo_stack.indexChanged.connect(self._schedule_autosave)
        self.solver.progress.connect(self._on_progress)
        self.solver.idle.connect(self._on_solver_idle)
        self.solver.failed.connect(lambda msg: self.show_error("The solver failed", msg))
        v = self.view
        v.jointClicked.connect(self._joint_clicked)
        v.goalClicked.connect(lambda k, g: self.doc.select(constraint=k, goal=g))
        v.effectorClicked.connect(self._effector_clicked)
        v.goalDragStarted.connect(self._goal_drag_started)
        v.goalDragMoved.connect(self._goal_drag_moved)
        v.goalDragFinished.connect(self._goal_drag_finished)
        self.tree.jointSelected.connect(lambda j: self.doc.select(joint=j))
        self.tree.recruitTicked.connect(self._recruit_ticked)
        t = self.timeline
        t.goalSelected.connect(lambda k, g: self.doc.select(constraint=k, goal=g))
        t.timingDragStarted.connect(self._timing_drag_started)
        t.timingDragMoved.connect(self.actions.live_goal_timing)
        t.timingDragFinished.connect(self._timing_drag_finished)
        t.playingChanged.connect(
            lambda playing: self.play_action.setIconText("❚❚ Pause" if playing else "▶ Play")
        )

    # ------------------------------------------------------------------ commands
    def push(self, command: SetEdit) -> None:
        """The one way an edit enters the undo stack (and so the document)."""
        self.undo_stack.push(QtCommand(command))

    @property
    def dirty(self) -> bool:
        """Unsaved constraint edits (the undo stack is away from its clean state)."""
        return not self._clean

    def _clean_changed(self, clean: bool) -> None:
        self._clean = bool(clean)
        self.update_title()

    # ------------------------------------------------------------------ autosave
    def _schedule_autosave(self, _index: int) -> None:
        self._autosave_timer.start()

    def autosave_now(self) -> None:
        """Keep unsaved edits on disk (or drop the autosave once nothing is unsaved)."""
        folder, clip = self.settings.autosave_dir(), self.doc.clip_path
        if clip is None:
            return
        if self.dirty:
            try:
                autosave.write_autosave(folder, clip, self.doc.set_path, self.doc.cset)
            except OSError as exc:
                log.warning("autosave failed: %s", exc)
        else:
            autosave.remove_autosave(folder, clip)

    def _offer_autosave(self) -> None:
        """After opening a clip: bring back edits autosaved on it and never saved."""
        saved = autosave.read_autosave(self.settings.autosave_dir(), self.doc.clip_path or "")
        if saved is None or saved.cset == self.doc.cset:
            return
        if not self.ask_restore(saved):
            autosave.remove_autosave(self.settings.autosave_dir(), self.doc.clip_path)
            return
        try:
            self.doc.bind(saved.cset)
        except InputError as exc:
            self.show_error("The autosaved edits do not fit this clip", _describe(exc))
            return
        self.push(
            SetEdit(
                self.doc,
                "Restore autosaved edits",
                self.doc.cset,
                saved.cset,
                self.doc.selection,
                self.doc.selection,
            )
        )

    def ask_restore(self, saved: autosave.Autosave) -> bool:
        when = datetime.fromtimestamp(saved.mtime).strftime("%Y-%m-%d %H:%M")
        answer = QMessageBox.question(
            self,
            "Unsaved edits found",
            f"DefMove kept constraint edits on this clip that were never saved ({when}). "
            "Bring them back?",
            QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No,
            QMessageBox.StandardButton.Yes,
        )
        return answer == QMessageBox.StandardButton.Yes

    # ------------------------------------------------------------------ document events
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self._on_new_clip()
        if event in ("clip", "set", "frame", "selection", "solution"):
            self._view_timer.start()
        if event in ("clip", "selection"):
            self._traj_timer.start(0)
        elif event == "solution" and not self._traj_timer.isActive():
            # the whole-clip trajectory costs a full FK: only a few times a second
            self._traj_timer.start(250)
        if event in ("clip", "set"):
            self._update_set_label()
        if event == "paths":
            self.update_title()

    def _on_new_clip(self) -> None:
        clip = self.doc.clip
        units = clip_units(clip, self.doc.clip_units_override)
        self._clip_unit = units.name
        self._units_text = f"{units.name} · {units.up}-up"
        self.units_label.setText(self._units_text)
        self.view.set_skeleton(clip.skeleton, units.up, units.height)
        self._edited_pose = None

    def _update_set_label(self) -> None:
        units = self.doc.cset.units
        self.error_plot.set_unit(self._clip_unit if units == "clip" else units)
        cs = self.doc.cset.constraints
        levels = len(level_index([c.priority for c in cs]))
        self.set_label.setText(
            f"{len(cs)} constraint{'s' if len(cs) != 1 else ''}, "
            f"{levels} level{'s' if levels != 1 else ''}"
        )

    def refresh_view(self) -> None:
        """Push the current frame's pose, effectors and goals to the 3D view."""
        doc = self.doc
        if doc.clip is None:
            return
        st = scene.view_state(doc)
        self.view.set_pose(st.pose, st.end_sites)
        self.view.set_ghost_pose(st.ghost)
        self.view.set_selected_joint(doc.selection.joint)
        self.view.set_effectors(st.effectors, st.effector_activity, doc.selection.constraint)
        self.view.set_goal_markers(
            [
                GoalMarker(m.constraint, m.goal, m.position, m.activity, m.effector_position)
                for m in st.markers
            ]
        )
        self.view.set_instantaneous_goals(st.instantaneous if len(st.instantaneous) else None)

    def refresh_trajectories(self) -> None:
        doc = self.doc
        k = doc.selection.constraint
        if doc.clip is None or not 0 <= k < len(doc.cset.constraints):
            self.view.set_trajectories(None, None)
            return
        self._edited_pose = forward_kinematics(doc.clip.skeleton, doc.edited_channels)
        original, edited = scene.trajectories(doc, k, self._edited_pose)
        self.view.set_trajectories(original, edited)

    def _on_progress(self, done: int, total: int, first: int, last: int) -> None:
        if done >= total:
            return
        self.solve_bar.setVisible(True)
        self.solve_bar.setMaximum(max(total, 1))
        self.solve_bar.setValue(done)
        self.solve_label.setText(f"solving frames {first}–{last}")

    def _on_solver_idle(self) -> None:
        self.solve_bar.setVisible(False)
        self.solve_label.setText("solved")
        if self._pending_export is not None:
            path, self._pending_export = self._pending_export, None
            self._write_clip(path)

    # ------------------------------------------------------------------ selection and edits
    def _joint_clicked(self, joint: int) -> None:
        if joint >= 0:
            self.doc.select(joint=joint)

    def _effector_clicked(self, k: int) -> None:
        if 0 <= k < len(self.doc.cset.constraints):
            self.doc.select(constraint=k)

    def add_constraint(self) -> None:
        j = self.doc.selection.joint
        if self.doc.clip is None:
            return
        if j < 0:
            self.statusBar().showMessage(
                "Select a joint first (click it in the view or the skeleton tree)", 4000
            )
            return
        self.actions.add_constraint(j)

    def add_goal(self, kind: str) -> None:
        k = self.doc.selection.constraint
        if self.doc.clip is None:
            return
        if k < 0:
            self.statusBar().showMessage("Select or add a constraint first (Ctrl+K)", 4000)
            return
        self.actions.add_goal(k, kind)

    def duplicate_selected(self) -> None:
        k = self.doc.selection.constraint
        if k >= 0:
            self.actions.duplicate_constraint(k)

    def delete_selected(self) -> None:
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.remove_goal(s.constraint, s.goal)
        elif s.constraint >= 0:
            self.actions.remove_constraint(s.constraint)

    def _recruit_ticked(self, names: list[str]) -> None:
        k = self.doc.selection.constraint
        if k >= 0 and names:
            self.actions.set_recruit(k, tuple(names))

    def _goal_drag_started(self, k: int, g: int) -> None:
        self.doc.select(constraint=k, goal=g)
        self.actions.begin_live(f"Move goal {g + 1} of {self.doc.cset.constraints[k].name}")

    def _goal_drag_moved(self, k: int, g: int, world: np.ndarray) -> None:
        self.actions.live_goal_world(k, g, world)

    def _goal_drag_finished(self, k: int, g: int, world: np.ndarray) -> None:
        self.actions.live_goal_world(k, g, world)
        self.actions.end_live()

    def _timing_drag_started(self, k: int, g: int) -> None:
        self.doc.select(constraint=k, goal=g)
        self.actions.begin_live(f"Retime goal {g + 1} of {self.doc.cset.constraints[k].name}")

    def _timing_drag_finished(self, k: int, g: int, timing: tuple) -> None:
        self.actions.live_goal_timing(k, g, timing)
        self.actions.end_live()

    # ------------------------------------------------------------------ messages
    def show_error(self, title: str, message: str) -> None:
        """Tell the animator something went wrong (non-modal; recorded in `errors_shown`)."""
        self.errors_shown.append((title, message))
        log.warning("%s: %s", title, message)
        box = QMessageBox(
            QMessageBox.Icon.Warning, title, message, QMessageBox.StandardButton.Ok, self
        )
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.setModal(False)
        box.show()
        self._last_box = box

    def ask_unsaved(self, doing: str) -> QMessageBox.StandardButton:
        """Save / Discard / Cancel before `doing` would lose unsaved constraint edits."""
        return QMessageBox.question(
            self,
            "Unsaved changes",
            f"The constraint set has unsaved changes. Save them before {doing}?",
            QMessageBox.StandardButton.Save
            | QMessageBox.StandardButton.Discard
            | QMessageBox.StandardButton.Cancel,
            QMessageBox.StandardButton.Save,
        )

    def maybe_save(self, doing: str) -> bool:
        """True when it is fine to go on (nothing unsaved, saved, or discarded)."""
        if not self.dirty:
            return True
        answer = self.ask_unsaved(doing)
        if answer == QMessageBox.StandardButton.Save:
            return self.save_set()
        if answer == QMessageBox.StandardButton.Discard:
            autosave.remove_autosave(self.settings.autosave_dir(), self.doc.clip_path)
            return True
        return False

    def show_quick_start(self) -> None:
        box = QTextBrowser()
        box.setWindowTitle("DefMove — Quick start")
        box.setHtml(QUICK_START_HTML)
        box.resize(620, 520)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.show()
        self._quick_start = box

    def show_about(self) -> None:
        QMessageBox.about(
            self,
            "About DefMove",
            "DefMove edits motion-capture clips with prioritized inverse "
            "kinematics (after Boulic et al.): set goals on joints, rank them, "
            "and the rest of the motion keeps its life.",
        )

    # ------------------------------------------------------------------ files
    def update_title(self) -> None:
        doc = self.doc
        clip = Path(doc.clip_path).name if doc.clip_path else "no clip"
        cset = Path(doc.set_path).name if doc.set_path else "untitled set"
        star = "*" if self.dirty else ""
        self.setWindowTitle(f"{clip} — {cset}{star} — DefMove")

    def load(
        self, clip_path: str | os.PathLike[str], set_path: str | os.PathLike[str] | None = None
    ) -> bool:
        """Open a clip (and a set) without asking; False (and a message) when a file is bad,
        with the open document left exactly as it was."""
        try:
            clip = read_bvh(clip_path)
            cset = load_constraint_set(set_path) if set_path is not None else ConstraintSet()
        except (InputError, OSError) as exc:
            self.show_error("Cannot open file", _describe(exc))
            return False
        except UnicodeDecodeError as exc:
            self.show_error("Cannot open file", f"{clip_path}: not a text file ({exc.reason})")
            return False
        try:
            bound = bind_constraint_set(
                cset,
                clip,
                clip_units=self.doc.clip_units_override,
                path=None if set_path is None else str(set_path),
            )
        except InputError as exc:
            self.show_error("The constraint set does not fit this clip", _describe(exc))
            return False
        self.timeline.stop()
        self.doc.load(
            clip,
            cset,
            clip_path=str(clip_path),
            set_path=None if set_path is None else str(set_path),
            bound=bound,
        )
        self.undo_stack.clear()
        self.undo_stack.setClean()
        self._remember(str(clip_path))
        if set_path is not None:
            self._remember(str(set_path))
        self.update_title()
        self._offer_autosave()
        return True

    def open_clip(self, path: str | os.PathLike[str]) -> bool:
        """Open a BVH clip (asking first about unsaved edits); starts with an empty set."""
        if not self.maybe_save("opening another clip"):
            return False
        return self.load(path)

    def open_set(self, path: str | os.PathLike[str]) -> bool:
        """Load a constraint set onto the open clip; a bad or unfitting set changes nothing."""
        if self.doc.clip is None:
            self.show_error("No clip", "Open a clip before loading a constraint set onto it.")
            return False
        if not self.maybe_save("loading another constraint set"):
            return False
        try:
            cset = load_constraint_set(path)
            bound = bind_constraint_set(
                cset, self.doc.clip, clip_units=self.doc.clip_units_override, path=str(path)
            )
        except (InputError, OSError, UnicodeDecodeError) as exc:
            self.show_error("Cannot open constraint set", _describe(exc))
            return False
        self.doc.replace_set(cset, set_path=str(path), bound=bound)
        self.doc.select(constraint=0 if cset.constraints else -1)
        self.undo_stack.clear()
        self.undo_stack.setClean()
        self._remember(str(path))
        self.update_title()
        return True

    def save_set(self) -> bool:
        if self.doc.set_path is None:
            return self.save_set_as()
        return self.save_set_to(self.doc.set_path)

    def save_set_to(self, path: str | os.PathLike[str]) -> bool:
        try:
            save_constraint_set(self.doc.cset, path)
        except (InputError, OSError) as exc:
            self.show_error("Cannot save the constraint set", _describe(exc))
            return False
        self.doc.set_paths(set_path=str(path))
        self.undo_stack.setClean()
        autosave.remove_autosave(self.settings.autosave_dir(), self.doc.clip_path)
        self._remember(str(path))
        self.update_title()
        self.statusBar().showMessage(f"Saved the constraint set to {path}", 5000)
        return True

    def save_set_as(self) -> bool:
        start = self.doc.set_path or _sibling(self.doc.clip_path, ".json")
        path, _ = QFileDialog.getSaveFileName(self, "Save constraint set", start, SET_FILTER)
        return bool(path) and self.save_set_to(path)

    def export_clip(self, path: str | os.PathLike[str]) -> None:
        """Write the edited clip to `path` (atomically), once every changed frame is solved."""
        if self.doc.clip is None:
            return
        if self.solver.busy or self.doc.pending.any():
            self._pending_export = str(path)
            self.statusBar().showMessage(f"Will export to {path} when solving finishes", 5000)
            if not self.solver.busy:
                self.solver.restart()
            return
        self._write_clip(str(path))

    def _write_clip(self, path: str) -> None:
        try:
            write_bvh(self.doc.edited_clip(), path)
        except (InputError, OSError) as exc:
            self.show_error("Cannot export the clip", _describe(exc))
            return
        self.statusBar().showMessage(f"Exported {self.doc.n_frames} frames to {path}", 8000)

    def export_clip_dialog(self) -> None:
        if self.doc.clip is None:
            return
        start = _sibling(self.doc.clip_path, "_edited.bvh")
        path, _ = QFileDialog.getSaveFileName(self, "Export edited clip", start, BVH_FILTER)
        if path:
            self.export_clip(path)

    def open_clip_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self, "Open clip", _folder(self.doc.clip_path), BVH_FILTER
        )
        if path:
            self.open_clip(path)

    def open_set_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(
            self,
            "Open constraint set",
            _folder(self.doc.set_path or self.doc.clip_path),
            SET_FILTER,
        )
        if path:
            self.open_set(path)

    def open_path(self, path: str) -> bool:
        """Open a dropped or recent file by its kind: .json is a constraint set, else a clip."""
        if path.lower().endswith(".json"):
            return self.open_set(path)
        return self.open_clip(path)

    def _remember(self, path: str) -> None:
        self.settings.add_recent_file(path)
        self._rebuild_recent_menu()

    def _rebuild_recent_menu(self) -> None:
        self.recent_menu.clear()
        files = self.settings.recent_files()
        for f in files:
            a = self.recent_menu.addAction(Path(f).name)
            a.setToolTip(f)
            a.setStatusTip(f)
            a.triggered.connect(lambda _checked=False, f=f: self.open_path(f))
        self.recent_menu.setEnabled(bool(files))

    # ------------------------------------------------------------------ drag and drop
    def dragEnterEvent(self, event: QDragEnterEvent) -> None:  # noqa: N802 - Qt API
        if _dropped_paths(event.mimeData().urls()):
            event.acceptProposedAction()
        else:
            event.ignore()

    def dragMoveEvent(self, event) -> None:  # noqa: N802 - Qt API
        if _dropped_paths(event.mimeData().urls()):
            event.acceptProposedAction()

    def dropEvent(self, event: QDropEvent) -> None:  # noqa: N802 - Qt API
        paths = _dropped_paths(event.mimeData().urls())
        if not paths:
            event.ignore()
            return
        event.acceptProposedAction()
        # A clip first, then a set, whatever order they were dropped in.
        for p in sorted(paths, key=lambda p: p.lower().endswith(".json")):
            if not self.open_path(p):
                break

    # ------------------------------------------------------------------ layout and closing
    def _restore_layout(self) -> None:
        g, s = self.settings.geometry(), self.settings.state()
        if g is not None:
            self.restoreGeometry(g)
        if s is not None:
            self.restoreState(s)

    def reset_layout(self) -> None:
        self.restoreState(self._default_state)
        for dock in (self.tree_dock, self.panel_dock, self.timeline_dock):
            dock.setVisible(True)

    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802 - Qt API
        if not self.maybe_save("closing"):
            event.ignore()
            return
        self.timeline.stop()
        self.settings.save_window(QByteArray(self.saveGeometry()), QByteArray(self.saveState()))
        self.settings.sync()
        self._autosave_timer.stop()
        # saved or knowingly discarded: nothing to offer back next time
        autosave.remove_autosave(self.settings.autosave_dir(), self.doc.clip_path)
        self.solver.shutdown()
        event.accept()


def _describe(exc: BaseException) -> str:
    """The message for a refused file: InputError already names the file and the place."""
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


def _dropped_paths(urls: list[QUrl]) -> list[str]:
    out = []
    for url in urls:
        if url.isLocalFile():
            path = url.toLocalFile()
            if path.lower().endswith((".bvh", ".json")):
                out.append(path)
    return out


def _folder(path: str | None) -> str:
    return str(Path(path).parent) if path else str(Path.home())


def _sibling(path: str | None, suffix: str) -> str:
    if not path:
        return str(Path.home() / f"untitled{suffix}")
    p = Path(path)
    return str(p.with_name(p.stem + suffix))
