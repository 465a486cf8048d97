"""The editor's main window: assembly of document, views, commands, solver worker and files.

Layout: the 3D view in the middle, the skeleton tree on the left, the constraint inspector on
the right, the timeline and the error plot at the bottom (all docks, their layout remembered).
The parts live in their own modules: `file_actions` (open, save, export, drops, prompts,
autosave), `menus` (actions, menus, toolbar), `view_link` (document <-> 3D view), `edit_slots`
(edits on the selection), `status` (status bar). Every edit goes through `EditActions` into the
one `QUndoStack`; messages to the animator go through `show_error` so tests can see them
without a modal dialog blocking.
"""

from __future__ import annotations

import logging
from pathlib import Path

from PySide6.QtCore import QByteArray, Qt, QTimer
from PySide6.QtGui import QCloseEvent, QDragEnterEvent, QDragMoveEvent, QDropEvent, QUndoStack
from PySide6.QtWidgets import (
    QDockWidget,
    QMainWindow,
    QMessageBox,
    QSplitter,
    QVBoxLayout,
    QWidget,
)

from defmove_gui.clip_orientation import ClipOrientation
from defmove_gui.commands import SetEdit
from defmove_gui.document import Document
from defmove_gui.edit_slots import SelectionEdits
from defmove_gui.field_keys import FieldKeys
from defmove_gui.file_actions import FileActions, dropped_paths
from defmove_gui.first_edit import FirstEditActions
from defmove_gui.help import ABOUT_TEXT, show_quick_start
from defmove_gui.menus import WindowActions, build_menus
from defmove_gui.messages import MessageBox
from defmove_gui.notices import WindowNotices
from defmove_gui.settings import Settings
from defmove_gui.status import SolveStatus
from defmove_gui.ui_gc import collect_in_ui_thread
from defmove_gui.undo_bridge import QtCommand
from defmove_gui.view_link import ViewLink
from defmove_gui.viewport.skeleton_view import SkeletonView
from defmove_gui.widgets.constraint_panel import ConstraintPanel
from defmove_gui.widgets.error_plot import ErrorPlot
from defmove_gui.widgets.skeleton_tree import SkeletonTree
from defmove_gui.widgets.timeline import Timeline
from defmove_gui.workers import SolveController

log = logging.getLogger(__name__)

# Default dock sizes (pixels): side panels wide enough for their labels (the tree scrolls
# sideways for long names), and a timeline tall enough for a few goal rows above the error
# plot; the 3D view, in the middle, takes the rest of the (maximised) window.
TREE_WIDTH, PANEL_WIDTH, TIMELINE_HEIGHT = 280, 380, 330


class MainWindow(QMainWindow):
    """The DefMove editor window."""

    def __init__(self, settings: Settings | None = None, parent: QWidget | None = None):
        super().__init__(parent)
        collect_in_ui_thread()  # never in a worker thread: see defmove_gui.ui_gc
        self.setObjectName("DefMoveMainWindow")
        self.settings = settings or Settings()
        self.doc = Document()
        self.undo_stack = QUndoStack(self)
        self._clean = True
        self._carried_unsaved = False  # a kept set's unsaved edits, from before the last clip
        self.errors_shown: list[tuple[str, str]] = []
        self.messages = MessageBox(self)
        self.actions = FirstEditActions(self.doc, self.push)  # limb recruits, hold both feet
        self.solver = SolveController(self.doc, parent=self)
        self.status = SolveStatus(self.statusBar())
        self.edits = SelectionEdits(self.doc, self.actions, lambda m: self.status.tell(m, 4000))
        self.files = FileActions(self)

        self.setAcceptDrops(True)
        self.resize(1400, 860)
        # The 3D view is a native GL window in `view.widget`; the column holds it and, above
        # it, the notice bar (nothing can be laid over a native window).
        self.view = SkeletonView()
        self.view_column = QVBoxLayout()
        self.view_column.setContentsMargins(0, 0, 0, 0)
        self.view_column.setSpacing(0)
        self.view_column.addWidget(self.view.widget)
        centre = QWidget(self)
        centre.setLayout(self.view_column)
        self.setCentralWidget(centre)
        self.view_link = ViewLink(self.doc, self.view, self.actions, self.solver)
        self._build_docks()
        self.menus = WindowActions(self)
        self.files.recent_menu = build_menus(self, self.menus)
        self.files.rebuild_recent_menu()
        self.field_keys = FieldKeys(self, self.view.widget)  # menu shortcuts work in every field
        self._connect()
        self.orientation, self.notices = ClipOrientation(self), WindowNotices(self)
        self._restore_layout()
        self.update_title()

    # ------------------------------------------------------------------ construction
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
        self._default_dock_sizes()
        self._default_state = self.saveState()

    def _default_dock_sizes(self) -> None:
        self.resizeDocks(
            [self.tree_dock, self.panel_dock], [TREE_WIDTH, PANEL_WIDTH], Qt.Orientation.Horizontal
        )
        self.resizeDocks([self.timeline_dock], [TIMELINE_HEIGHT], Qt.Orientation.Vertical)

    def _connect(self) -> None:
        # After the view link's subscription, so its units are the new clip's (in order).
        self.doc.subscribe(self._on_doc)
        self.undo_stack.cleanChanged.connect(self._clean_changed)
        self.undo_stack.indexChanged.connect(self.files.schedule_autosave)
        if not self.solver.is_ready:
            self.status.show_preparing()
        self.solver.ready.connect(self.status.show_ready)
        self.solver.previewing.connect(self.status.show_previewing)
        self.solver.progress.connect(self.status.show_progress)
        self.solver.idle.connect(self.status.show_idle)
        self.solver.idle.connect(self.files.solver_idle)
        self.solver.failed.connect(lambda msg: self.show_error("The solver failed", msg))
        self.solver.gave_up.connect(self.files.solver_gave_up)
        self.tree.jointSelected.connect(lambda j: self.doc.select(joint=j))
        self.tree.recruitTicked.connect(self.edits.recruit_ticked)
        self.tree.jointMenuRequested.connect(self.view_link.show_joint_menu)  # v2 kinds
        t = self.timeline
        t.goalSelected.connect(lambda k, g: self.doc.select(constraint=k, goal=g))
        t.timingDragStarted.connect(self.edits.timing_drag_started)
        t.timingDragMoved.connect(self.actions.live_goal_timing)
        t.timingDragFinished.connect(self.edits.timing_drag_finished)

    # ------------------------------------------------------------------ commands
    def push(self, command: SetEdit) -> None:
        """The one way an edit enters the undo stack (and so the document)."""
        self.undo_stack.push(QtCommand(command))

    @property
    def dirty(self) -> bool:
        """Unsaved constraint edits (the undo stack is away from its clean state, or a kept
        set came with unsaved edits from the previous clip)."""
        return not self._clean or self._carried_unsaved

    def _clean_changed(self, clean: bool) -> None:
        self._clean = bool(clean)
        self.update_title()

    def reset_history(self) -> None:
        """A new document: no undo history, nothing unsaved."""
        self.undo_stack.clear()
        self.undo_stack.setClean()
        self._carried_unsaved = False
        self.update_title()

    def set_carried_unsaved(self, unsaved: bool) -> None:
        """The set now open has unsaved edits that are no longer on the undo stack."""
        self._carried_unsaved = unsaved
        self.update_title()
        if unsaved:
            self.files.schedule_autosave()

    def mark_saved(self) -> None:
        self.undo_stack.setClean()
        self._carried_unsaved = False
        self.update_title()

    def cancel_drag(self) -> None:
        """Esc: a goal or timing drag in progress goes back to where it started; no command."""
        if not self.actions.live_active:
            return
        self.view.cancel_drag()
        self.view_link.cancel_drag()
        self.timeline.cancel_drag()
        self.actions.cancel_live()
        self.status.tell("Drag cancelled", 2000)

    # ------------------------------------------------------------------ document events
    def _on_doc(self, event: str) -> None:
        if event == "clip" and self.view_link.units is not None:
            units = self.view_link.units
            self.status.show_units(units.name, units.up)
        if event in ("clip", "set"):
            cset = self.doc.cset
            unit = self.view_link.units.name if self.view_link.units else ""
            self.error_plot.set_unit(unit if cset.units == "clip" else cset.units)
            self.status.show_set(cset)
        if event == "paths":
            self.update_title()

    def update_title(self) -> None:
        doc = self.doc
        clip = Path(doc.clip_path).name if doc.clip_path else "no clip"
        cset = Path(doc.set_path).name if doc.set_path else "untitled set"
        star = "*" if self.dirty else ""
        self.setWindowTitle(f"{clip} — {cset}{star} — DefMove")

    # ------------------------------------------------------------------ messages
    def show_error(self, title: str, message: str) -> None:
        """Tell the animator something went wrong (non-modal; recorded in `errors_shown`)."""
        self.errors_shown.append((title, message))
        log.warning("%s: %s", title, message)
        self._last_box = self.messages.show(title, message)  # one box, the newest on top

    def show_quick_start(self) -> None:
        self.quick_start_page = show_quick_start(self)  # a dialog: Close, Escape

    def show_about(self) -> None:
        QMessageBox.about(self, "About DefMove", ABOUT_TEXT)

    # ------------------------------------------------------------------ drag and drop
    def dragEnterEvent(self, event: QDragEnterEvent) -> None:  # noqa: N802 - Qt API
        if dropped_paths(event.mimeData().urls()):
            event.acceptProposedAction()
        else:
            event.ignore()

    def dragMoveEvent(self, event: QDragMoveEvent) -> None:  # noqa: N802 - Qt API
        if dropped_paths(event.mimeData().urls()):
            event.acceptProposedAction()

    def dropEvent(self, event: QDropEvent) -> None:  # noqa: N802 - Qt API
        if not dropped_paths(event.mimeData().urls()):
            event.ignore()
            return
        event.acceptProposedAction()
        self.files.open_dropped(event.mimeData().urls())

    # ------------------------------------------------------------------ layout and closing
    def _restore_layout(self) -> None:
        g, s = self.settings.geometry(), self.settings.state()
        if g is not None:
            self.restoreGeometry(g)
        if s is not None:
            self.restoreState(s)
        self._first_show_sizes = s is None

    def showEvent(self, event) -> None:  # noqa: N802 - Qt API
        super().showEvent(event)
        if self._first_show_sizes:
            # Dock sizes set before the window is laid out are not kept: set them again once it
            # is, so a first start shows the inspector and the tree at their full widths.
            self._first_show_sizes = False
            QTimer.singleShot(0, self._default_dock_sizes)

    def reset_layout(self) -> None:
        self.restoreState(self._default_state)
        for dock in (self.tree_dock, self.panel_dock, self.timeline_dock):
            dock.setVisible(True)

    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802 - Qt API
        # exports first: "export, then close" comes back here once they are written
        if not self.files.exports_let_close():
            event.ignore()
            return
        if not self.files.maybe_save("closing"):
            self.files.keep_exports()  # those set aside at "Close without exporting"
            event.ignore()
            return
        self.files.cancel_exports()  # closing without them: none is written after
        self.timeline.transport.stop()
        self.settings.save_window(QByteArray(self.saveGeometry()), QByteArray(self.saveState()))
        self.settings.sync()
        self.files.stop_autosave()
        self.files.drop_autosave()  # saved or knowingly discarded
        self.solver.shutdown()
        self.view_link.shutdown()
        event.accept()
