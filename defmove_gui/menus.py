"""The window's actions (with their shortcuts and tooltips), its menu bar and its toolbar.

`WindowActions` only wires each action to the slot of the part of the window that owns it
(files, edits, view, timeline, help); it holds no behaviour of its own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QMainWindow, QMenu, QToolBar

from defmove_gui.plant_feet import open_plant_feet
from defmove_gui.view_actions import ViewActions
from defmove_gui.widgets.add_constraint_menu import kind_tip

if TYPE_CHECKING:
    from defmove_gui.main_window import MainWindow

Key = QKeySequence.StandardKey


class WindowActions:
    """Every QAction of the window, named `<what>_action`; see `build_menus` for where they go."""

    def __init__(self, w: MainWindow):
        self._w = w
        files, edits, view, tl = w.files, w.edits, w.view, w.timeline.transport
        A = self._action
        self.open_clip_action = A(
            "&Open clip…", "Open a BVH motion clip", files.open_clip_dialog, Key.Open
        )
        self.open_set_action = A(
            "Open constraint &set…",
            "Load a constraint set (JSON) onto this clip",
            files.open_set_dialog,
            "Ctrl+Shift+O",
        )
        self.save_set_action = A(
            "&Save constraint set", "Save the constraints to their file", files.save_set, Key.Save
        )
        self.save_set_as_action = A(
            "Save constraint set &as…",
            "Save the constraints to a new file",
            files.save_set_as,
            "Ctrl+Shift+S",
        )
        self.export_action = A(
            "&Export clip…",
            "Write the edited motion as a BVH or glTF (.glb, .gltf) file",
            files.export_clip_dialog,
            "Ctrl+E",
        )
        self.quit_action = A("&Quit", "Close DefMove", w.close, Key.Quit)
        self.undo_action = w.undo_stack.createUndoAction(w, "&Undo")
        self.undo_action.setShortcut(QKeySequence("Ctrl+Z"))
        self.undo_action.setToolTip("Undo the last edit (Ctrl+Z)")
        self.redo_action = w.undo_stack.createRedoAction(w, "&Redo")
        self.redo_action.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        self.redo_action.setToolTip("Redo the edit you undid (Ctrl+Shift+Z)")
        w.addAction(self.undo_action)
        w.addAction(self.redo_action)
        self.add_constraint_action = A(
            "Add &constraint on selected joint",
            "Make the selected joint an effector (Ctrl+K)",
            edits.add_constraint,
            "Ctrl+K",
        )
        # v2 (issue 10): the other kinds of constraint, tips as on the inspector's buttons
        kind_actions = {
            kind: A(
                text,
                kind_tip(kind),
                lambda _checked=False, k=kind: edits.add_kind_constraint(k),
                shortcut,
            )
            for kind, text, shortcut in (
                ("orientation", "Add o&rientation constraint on selected joint", "Ctrl+Alt+O"),
                ("aim", "Add &aim constraint on selected joint", "Ctrl+Alt+A"),
                ("centre of mass", "Add centre-of-&mass (balance) constraint", "Ctrl+Alt+M"),
            )
        }
        self.add_orientation_action = kind_actions["orientation"]
        self.add_aim_action = kind_actions["aim"]
        self.add_com_action = kind_actions["centre of mass"]
        self.add_goal_action = A(
            "Add position &goal",
            "Add a goal at the effector's current position, on around the current frame (Ctrl+G)",
            lambda: edits.add_goal("position"),
            "Ctrl+G",
        )
        self.add_offset_goal_action = A(
            "Add &offset goal",
            "Add a goal that shifts the effector from its original motion",
            lambda: edits.add_goal("offset"),
            "Ctrl+Shift+G",
        )
        self.duplicate_action = A(
            "&Duplicate constraint",
            "Copy the selected constraint (Ctrl+D)",
            edits.duplicate_selected,
            "Ctrl+D",
        )
        self.delete_action = A(
            "De&lete",
            "Delete the selected goal, or the selected constraint when no goal is selected (Del)",
            edits.delete_selected,
            Key.Delete,
        )
        self.plant_feet_action = A(
            "Plant &feet…",
            "Detect the foot contacts and plant them at priority 1 (thresholds, live preview)",
            lambda: open_plant_feet(w.doc, w.actions, w, lambda m: w.status.tell(m, 6000)),
        )
        self.cancel_drag_action = A(
            "Cancel drag",
            "Put back a goal or timing being dragged, as it was before the drag (Esc)",
            w.cancel_drag,
            "Escape",
        )
        self.ghost_action = A(
            "Show &original (ghost)",
            "Show the unedited motion as a faint ghost",
            view.set_ghost_visible,
            checkable=True,
        )
        self.ghost_action.setChecked(True)
        self.follow_action = A(
            "&Follow the root",
            "Keep the camera moving with the character",
            view.set_follow_root,
            checkable=True,
        )
        self.frame_action = A(
            "F&rame the character",
            "Fit the character in the view (F)",
            lambda: view.frame_character(None),
            "F",
        )
        self.reset_layout_action = A(
            "Reset &layout", "Put the panels back where they started", w.reset_layout
        )
        self.play_action = A("&Play / pause", "Play or pause (Space)", tl.toggle_play, "Space")
        self.step_back_action = A("Step &back", "One frame back (←)", lambda: tl.step(-1), "Left")
        self.step_forward_action = A(
            "Step &forward", "One frame on (→)", lambda: tl.step(1), "Right"
        )
        self.jump_back_action = A(
            "Back ten frames", "Ten frames back (Shift+←)", lambda: tl.step(-10), "Shift+Left"
        )
        self.jump_forward_action = A(
            "Forward ten frames", "Ten frames on (Shift+→)", lambda: tl.step(10), "Shift+Right"
        )
        self.first_action = A("First frame", "Go to the first frame (Home)", tl.go_first, "Home")
        self.last_action = A("Last frame", "Go to the last frame (End)", tl.go_last, "End")
        self.quick_start_action = A(
            "&Quick start", "The five steps of a first edit", w.show_quick_start, Key.HelpContents
        )
        self.about_action = A("&About DefMove", "What DefMove is", w.show_about)
        self.view_extras = ViewActions(w)  # camera presets (numpad 1/3/7/0), palette
        for action, short in (
            (self.add_constraint_action, "+ Constraint"),
            (self.add_goal_action, "+ Goal"),
            (self.open_clip_action, "Open"),
            (self.save_set_action, "Save set"),
            (self.export_action, "Export"),
            (self.play_action, "▶ Play"),
            (self.ghost_action, "Ghost"),
        ):
            action.setIconText(short)
        tl.playingChanged.connect(
            lambda playing: self.play_action.setIconText("❚❚ Pause" if playing else "▶ Play")
        )

    def _action(
        self,
        text: str,
        tip: str,
        slot: Callable,
        shortcut: QKeySequence | Key | str | None = None,
        checkable: bool = False,
    ) -> QAction:
        a = QAction(text, self._w)
        a.setToolTip(tip)
        a.setStatusTip(tip)
        if shortcut is not None:
            a.setShortcut(QKeySequence(shortcut))
            a.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
        a.setCheckable(checkable)
        (a.toggled if checkable else a.triggered).connect(slot)
        self._w.addAction(a)
        return a


def build_menus(w: MainWindow, a: WindowActions) -> QMenu:
    """Fill the window's menu bar and toolbar; returns the (empty) "Open recent" menu."""

    def menu(title: str, *items: QAction | None) -> QMenu:
        m = w.menuBar().addMenu(title)
        _fill(m, items)
        return m

    files = menu("&File", a.open_clip_action, a.open_set_action)
    recent = files.addMenu("Open &recent")
    _fill(files, (None, a.save_set_action, a.save_set_as_action, a.export_action, None))
    files.addAction(a.quit_action)
    menu(
        "&Edit",
        a.undo_action,
        a.redo_action,
        None,
        a.add_constraint_action,
        a.add_orientation_action,
        a.add_aim_action,
        a.add_com_action,
        a.duplicate_action,
        a.add_goal_action,
        a.add_offset_goal_action,
        a.delete_action,
        None,
        a.plant_feet_action,
    )
    docks = (w.tree_dock, w.panel_dock, w.timeline_dock)
    view = menu("&View", a.ghost_action, a.follow_action, a.frame_action, None)
    a.view_extras.fill(view)
    for dock in docks:
        view.addAction(dock.toggleViewAction())
    view.addAction(a.reset_layout_action)
    menu(
        "&Playback",
        a.play_action,
        a.step_back_action,
        a.step_forward_action,
        a.jump_back_action,
        a.jump_forward_action,
        a.first_action,
        a.last_action,
    )
    menu("&Help", a.quick_start_action, a.about_action)
    tb = w.addToolBar("Main")
    tb.setObjectName("main_toolbar")
    tb.setMovable(False)
    _fill(
        tb,
        (
            a.open_clip_action,
            a.save_set_action,
            a.export_action,
            None,
            a.undo_action,
            a.redo_action,
            None,
            a.add_constraint_action,
            a.add_goal_action,
            None,
            a.play_action,
            a.ghost_action,
        ),
    )
    return recent


def window_menu(w: QMainWindow, title: str) -> QMenu | None:
    """The menu of `w`'s menu bar titled `title` (its & mnemonic aside), None if it has none."""
    return next(
        (a.menu() for a in w.menuBar().actions() if a.text().replace("&", "") == title), None
    )


def _fill(target: QMenu | QToolBar, items: Iterable[QAction | None]) -> None:
    """Add `items` in order, None being a separator."""
    for item in items:
        if item is None:
            target.addSeparator()
        else:
            target.addAction(item)
