"""Files, as the window offers them: open, save, export, recent files, drops, unsaved prompts and
the autosave that is offered back after a crash.

A bad file never changes the open document: everything is read and bound first, and only a
file that fits is handed to `Document`. Messages go through the window's `show_error` and its
status bar; the questions (`ask_unsaved`, `ask_restore`, `ask_replace`, `ask_waiting_exports`)
are methods here so tests can answer them without a modal dialog.
"""

from __future__ import annotations

import contextlib
import logging
import os
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING

from PySide6.QtCore import QObject, QStandardPaths, QTimer, QUrl
from PySide6.QtWidgets import (
    QFileDialog,
    QMenu,
    QMessageBox,
)

from defmove_gui import autosave
from defmove_gui.commands import SetEdit
from defmove_gui.field_keys import commit_typed_field
from defmove_gui.settings import Orientation
from defmove_resources import resource_path
from solver.cli.pipeline import check_output_paths
from solver.clip import Clip
from solver.errors import InputError
from solver.files.bvh import read_bvh
from solver.files.formats import output_format, write_clip
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set, save_constraint_set
from solver.sets.model import BoundSet, ConstraintSet

if TYPE_CHECKING:
    from defmove_gui.main_window import MainWindow

log = logging.getLogger(__name__)

BVH_FILTER = "BVH motion (*.bvh);;All files (*)"
# Export offers each output format (solver/files/formats.py); the file name's extension decides,
# and a name without one gets the chosen filter's.
EXPORT_FILTERS = {
    "BVH motion (*.bvh)": ".bvh",
    "glTF 2.0 binary (*.glb)": ".glb",
    "glTF 2.0 JSON (*.gltf)": ".gltf",
}
EXPORT_FILTER = ";;".join([*EXPORT_FILTERS, "All files (*)"])
# Sets are saved as NAME.defmove.json (the file type --install-desktop registers, so that a
# double-click opens the editor); any .json set still opens.
SET_SUFFIX = ".defmove.json"
SET_FILTER = "DefMove constraint set (*.defmove.json *.json);;All files (*)"
SET_SAVE_FILTER = "DefMove constraint set (*.defmove.json);;JSON (*.json);;All files (*)"
AUTOSAVE_DELAY_MS = 2000
Button = QMessageBox.StandardButton


class FileActions(QObject):
    """Everything the File menu, drops and closing do to files (see the module docstring)."""

    def __init__(self, window: MainWindow):
        super().__init__(window)
        self.w = window
        self.doc = window.doc
        self.settings = window.settings
        self.recent_menu: QMenu | None = None
        # files to export to once the solver is idle, in the order asked (all on the open clip:
        # another clip's opening cancels them)
        self._exports: list[str] = []
        # "Close without exporting": the exports set aside until the close goes through (none
        # written meanwhile), given back if a later question cancels it (`keep_exports`)
        self._set_aside: list[str] = []
        self._close_when_exported = False  # closing was asked for, after those exports
        # the exports that waited last were all written (not: a write or the solve failed, the
        # error shown, or they were dropped)
        self._waited_written = False
        self._carried_from: list[str] = []  # clips whose crash copy waits for this clip's
        self._autosave_timer = QTimer(self)
        self._autosave_timer.setSingleShot(True)
        self._autosave_timer.setInterval(AUTOSAVE_DELAY_MS)
        self._autosave_timer.timeout.connect(self.autosave_now)
        self.doc.subscribe(self._on_doc)

    # ------------------------------------------------------------------ opening
    def load(
        self, clip_path: str | os.PathLike[str], set_path: str | os.PathLike[str] | None = None
    ) -> bool:
        """Open a clip (and a set) without asking; False (and a message) when a file is bad,
        with the open document left exactly as it was."""
        clip = self._read_clip(clip_path)
        if clip is None:
            return False
        choice = self.settings.clip_orientation(str(clip_path))
        try:
            cset = load_constraint_set(set_path) if set_path is not None else ConstraintSet()
        except (InputError, OSError, UnicodeDecodeError) as exc:
            self.w.show_error("Cannot open file", describe(exc))
            return False
        try:
            bound = self._bind(cset, clip, set_path, choice)
        except InputError as exc:
            self.w.show_error("The constraint set does not fit this clip", describe(exc))
            return False
        self._replace_clip(clip, cset, clip_path, set_path, bound, choice)
        if set_path is not None:
            self._remember(str(set_path))
        self._offer_autosave()
        return True

    def open_clip(self, path: str | os.PathLike[str]) -> bool:
        """Open a BVH clip. The current set stays when every joint it names is on the new clip
        (unsaved edits stay unsaved); otherwise the clip starts with an empty set, asking first
        about unsaved edits, and the status bar says why."""
        commit_typed_field()  # before the set is kept (or asked about): it is in the set
        clip = self._read_clip(path)
        if clip is None:
            return False
        choice = self.settings.clip_orientation(str(path))
        cset, set_path = self.doc.cset, self.doc.set_path
        if cset.constraints:
            try:
                bound = self._bind(cset, clip, set_path, choice)
            except InputError as exc:
                if not self.maybe_save("opening another clip"):
                    return False
                empty = self._bind_empty(clip, choice)
                why = f"the last one does not fit {Path(path).name} ({_short(exc)})"
                note = f"Started an empty constraint set: {why}"
                self._replace_clip(clip, ConstraintSet(), path, None, empty, choice, note)
                self._offer_autosave()
                return True
            unsaved, leaving = self.w.dirty, self.doc.clip_path
            note = f"Kept the constraint set: every joint it names is on {Path(path).name}"
            self._replace_clip(clip, cset, path, set_path, bound, choice, note)
            self.w.set_carried_unsaved(unsaved)
            self._offer_autosave()
            self._carry_autosave(leaving)
            return True
        if not self.maybe_save("opening another clip"):
            return False
        empty = self._bind_empty(clip, choice)
        self._replace_clip(clip, ConstraintSet(), path, None, empty, choice)
        self._offer_autosave()
        return True

    def open_set(self, path: str | os.PathLike[str]) -> bool:
        """Load a constraint set onto the open clip; a bad or unfitting set changes nothing
        (refused before asking about unsaved edits)."""
        if self.doc.clip is None:
            self.w.show_error("No clip", "Open a clip before loading a constraint set onto it.")
            return False
        read = self._read_set(path)
        if read is None:
            return False
        commit_typed_field()  # so that `dirty` below sees it (maybe_save would commit it too)
        asked = self.w.dirty
        if not self.maybe_save("loading another constraint set"):
            return False
        if asked:  # again: Save in that question may have written this file
            read = self._read_set(path)
        if read is None:
            self.autosave_now()  # the edits stay open: their crash copy, dropped by a Discard
            return False
        cset, bound = read
        self.doc.replace_set(cset, set_path=str(path), bound=bound)
        self.doc.select(constraint=0 if cset.constraints else -1)
        self.w.reset_history()
        self._remember(str(path))
        return True

    def open_path(self, path: str) -> bool:
        """Open a dropped or recent file by its kind: .json is a constraint set, else a clip."""
        if path.lower().endswith(".json"):
            return self.open_set(path)
        return self.open_clip(path)

    def open_dropped(self, urls: list[QUrl]) -> bool:
        """Open dropped files, a clip before a set whatever the order; False if none fits."""
        paths = dropped_paths(urls)
        for p in sorted(paths, key=lambda p: p.lower().endswith(".json")):
            if not self.open_path(p):
                break
        return bool(paths)

    def _read_set(self, path: str | os.PathLike[str]) -> tuple[ConstraintSet, BoundSet] | None:
        """The set in `path` bound to the open clip, or None (and a message)."""
        try:
            cset = load_constraint_set(path)
            return cset, self._bind(cset, self.doc.clip, path)
        except (InputError, OSError, UnicodeDecodeError) as exc:
            self.w.show_error("Cannot open constraint set", describe(exc))
            return None

    def _read_clip(self, path: str | os.PathLike[str]) -> Clip | None:
        try:
            return read_bvh(path)
        except (InputError, OSError) as exc:
            self.w.show_error("Cannot open file", describe(exc))
        except UnicodeDecodeError as exc:
            self.w.show_error("Cannot open file", f"{path}: not a text file ({exc.reason})")
        return None

    def _bind(
        self,
        cset: ConstraintSet,
        clip: Clip,
        set_path: str | os.PathLike[str] | None,
        choice: Orientation | None = None,
    ) -> BoundSet:
        """`cset` bound to `clip` under the unit and up axis chosen for it (`choice`: the
        clip's remembered ones; None: the open clip's)."""
        path = None if set_path is None else str(set_path)
        doc = self.doc
        units, up = (doc.clip_units_choice, doc.clip_up_choice) if choice is None else choice
        return bind_constraint_set(
            cset, clip, clip_units=units or doc.clip_units_override, path=path, clip_up=up
        )

    def _bind_empty(self, clip: Clip, choice: Orientation | None = None) -> BoundSet:
        return self._bind(ConstraintSet(), clip, None, choice)

    def _replace_clip(
        self,
        clip: Clip,
        cset: ConstraintSet,
        clip_path: str | os.PathLike[str],
        set_path: str | os.PathLike[str] | None,
        bound: BoundSet,
        choice: Orientation = (None, None),
        note: str = "",
    ) -> None:
        """Open `clip` with `cset`; `note`: what the status bar says of it (with the exports
        this cancels: they were asked on the previous clip)."""
        self.w.timeline.transport.stop()
        self.doc.clip_units_choice, self.doc.clip_up_choice = choice
        self.doc.load(
            clip,
            cset,
            clip_path=str(clip_path),
            set_path=None if set_path is None else str(set_path),
            bound=bound,
        )
        self.w.reset_history()
        self._remember(str(clip_path))
        cancelled = self.cancel_exports()
        note = " · ".join(m for m in (note, cancelled) if m)
        if note:
            self.w.status.tell(note, 10000)

    # ------------------------------------------------------------------ saving and export
    def save_set(self) -> bool:
        commit_typed_field()
        if self.doc.set_path is None or is_bundled(self.doc.set_path):
            return self.save_set_as()  # the demo's set is the install's: saved as a new file
        return self.save_set_to(self.doc.set_path)

    def save_set_to(self, path: str | os.PathLike[str]) -> bool:
        commit_typed_field()
        if not self._may_save_set_to(str(path)):
            return False
        try:
            save_constraint_set(self.doc.cset, path)
        except (InputError, OSError) as exc:
            self.w.show_error("Cannot save the constraint set", describe(exc))
            return False
        self.doc.set_paths(set_path=str(path))
        self.settings.set_last_folder("set", str(Path(path).parent))
        self.w.mark_saved()
        self.drop_autosave()
        self._remember(str(path))
        self.w.status.tell(f"Saved the constraint set to {path}")
        return True

    def save_set_as(self) -> bool:
        start = self.save_start(SET_SUFFIX)
        path, _ = self._ask_save_path("Save constraint set", start, SET_SAVE_FILTER)
        if not path:
            return False
        named = path if path.lower().endswith(".json") else path + SET_SUFFIX
        if not self._may_save_set_to(named):
            return False  # refused before "replace?": the answer could not count
        return self.may_replace(named) and self.save_set_to(named)

    def _may_save_set_to(self, path: str) -> bool:
        """The set may be saved to `path`: never over the open clip, never into the bundled
        resources (else a message, False)."""
        return self._may_write(path, [self.doc.clip_path], "Cannot save the constraint set")

    def save_start(self, suffix: str) -> str:
        """Where a Save (`suffix` ".defmove.json") or Export ("_edited.bvh") dialog starts: the
        set's own file when saving a set that has one in a folder we can write to; else the clip's
        name in the folder last saved or exported to, else in the documents folder. Never a
        folder we cannot write to (a read-only clip folder), nor the bundled resources (the
        demo's set is the install's: it is saved as a new file of the user's)."""
        kind = "set" if suffix.endswith(".json") else "export"
        own = self.doc.set_path if kind == "set" else None
        if own and may_write_in(Path(own).parent):
            return own
        base = Path(self.doc.clip_path or "untitled.bvh").stem
        other = "export" if kind == "set" else "set"
        last = [f for f in (self.settings.last_folder(kind), self.settings.last_folder(other)) if f]
        where = next((f for f in last if may_write_in(f)), None) or documents_folder()
        return str(Path(where) / f"{base}{suffix}")

    def export_clip(self, path: str | os.PathLike[str]) -> None:
        """Write the edited clip to `path` (atomically), once every changed frame is solved.
        Never over the open clip or set (the inputs the edit refers to), nor into the bundled
        resources."""
        if self.doc.clip is None:
            return
        commit_typed_field()
        if not self._may_export_to(str(path)):
            return
        solver = self.w.solver
        if solver.busy or self.doc.pending.any():
            self._wait_to_export(str(path))
            if not solver.busy:
                solver.restart()
            return
        self._export([str(path)])

    def _may_export_to(self, path: str) -> bool:
        """False (and a message) when `path` is the open clip or set (the inputs the edit refers
        to are never written over), in the bundled resources, or not a format we write."""
        inputs = [self.doc.clip_path, self.doc.set_path]
        if not self._may_write(path, inputs, "Cannot export the clip"):
            return False
        try:
            output_format(path)
        except InputError as exc:
            self.w.show_error("Cannot export the clip", describe(exc))
            return False
        return True

    def _may_write(self, path: str, inputs: list[str | None], title: str) -> bool:
        """False (and a message titled `title`) when `path` is not to be written: one of
        `inputs`, a file inside the bundled resources (the install's, not the user's: a
        writable install would have its demo files replaced), or no file in an existing
        folder."""
        try:
            if is_bundled(path):
                raise InputError(
                    f"is inside DefMove's bundled resources ({bundle_folder()}), which are "
                    "never written to: choose a folder of your own",
                    path,
                )
            check_output_paths(inputs, [path])
        except InputError as exc:
            self.w.show_error(title, describe(exc))
            return False
        return True

    def _wait_to_export(self, path: str) -> None:
        """Export to `path` once solving finishes, after the exports asked before (all kept:
        each was asked for)."""
        earlier = [p for p in self._exports if p != path]
        self._exports = [*earlier, path]
        also = f" (and to {_names(earlier)}, asked before)" if earlier else ""
        self.w.status.tell(f"Will export to {path}{also} when solving finishes")

    def solver_idle(self) -> None:
        """The solver has caught up: write the exports waiting for it."""
        paths, self._exports = self._exports, []
        if not paths:
            return
        self._waited_written = self._export(paths)
        if self._close_when_exported:  # set only while exports wait
            self._close_when_exported = False
            if self._waited_written:  # else the window stays, with the error to read
                QTimer.singleShot(0, self.w.close)

    def solver_gave_up(self, message: str) -> None:
        """The re-solve failed: the exports waiting for it are not written (an edit made later
        would otherwise write them, unasked, with that edit in)."""
        self._close_when_exported = False  # the window stays, with the error to read
        if self._exports:
            paths, self._exports = self._exports, []
            self._waited_written = False
            self.w.show_error(
                "The clip was not exported",
                f"Solving failed ({message}), so nothing was written to {_names(paths)}. "
                "Export again once the clip is solved.",
            )

    def keep_exports(self) -> None:
        """The close after "Close without exporting" was cancelled: the exports set aside wait
        again, written now if the solver finished meanwhile."""
        paths, self._set_aside = self._set_aside, []
        if not paths:
            return
        self._exports = [*paths, *(p for p in self._exports if p not in paths)]
        if not (self.w.solver.busy or self.doc.pending.any()):
            self.solver_idle()

    def cancel_exports(self) -> str:
        """The exports waiting, or set aside, are dropped (another clip is open, or the window
        closes without them); what the status bar says of it when another clip is open (or
        "")."""
        self._close_when_exported = False
        paths, self._exports = [*self._set_aside, *self._exports], []
        self._set_aside = []
        if not paths:
            return ""
        self._waited_written = False
        return f"Export to {_names(paths)} cancelled: it was asked on the previous clip"

    def _export(self, paths: list[str]) -> bool:
        """Write the edited clip to each of `paths`; True when every one was written."""
        written = [p for p in paths if self._write_clip(p)]
        if written:
            self.w.status.tell(f"Exported {self.doc.n_frames} frames to {_names(written)}", 8000)
        return len(written) == len(paths)

    def exports_let_close(self) -> bool:
        """True to close now. Exports still waiting for the solver are asked about: written,
        then the window closes by itself (False now) unless the animator edits meanwhile;
        dropped (True: set aside, so that nothing is written while the next question is open,
        and given back by `keep_exports` if that question cancels the close); or the close
        cancelled."""
        if not self._exports:
            return True
        commit_typed_field()  # typed before closing: in the export, not an edit made after it
        answer = self.ask_waiting_exports(list(self._exports))
        if answer == Button.Discard:
            self._set_aside, self._exports = self._exports, []
            return True
        if answer != Button.Save:
            return False
        if not self._exports:  # solved while the question was open: written, or not
            return self._waited_written  # else stay, with the error to read
        self._close_when_exported = True
        names = _names(self._exports)
        self.w.status.tell(f"Closing once solving finishes and the clip is exported to {names}", 0)
        return False

    def _on_doc(self, event: str) -> None:
        """An edit (or undo, or other units) after "Export, then close": the animator is still
        working, so the window stays open. The exports still wait, and are written as the clip
        is once solved, the edit in (as any export asked while solving)."""
        if event in ("set", "clip") and self._close_when_exported:
            self._close_when_exported = False
            names = _names(self._exports)
            self.w.status.tell(
                f"Not closing, as you edited since: will export to {names} when solving finishes",
                0,
            )

    def _write_clip(self, path: str) -> bool:
        """Write the edited clip in the format of `path`'s extension: BVH in the clip's own
        units, glTF in metres and Y up from the unit and up axis in force (detected or chosen)."""
        try:
            fmt = output_format(path)
            units = None if fmt == "bvh" else self.doc.units()
            write_clip(self.doc.edited_clip(), path, units)
        except (InputError, OSError) as exc:
            self.w.show_error("Cannot export the clip", describe(exc))
            return False
        self.settings.set_last_folder("export", str(Path(path).parent))
        return True

    # ------------------------------------------------------------------ dialogs
    def export_clip_dialog(self) -> None:
        if self.doc.clip is None:
            return
        start = self.save_start("_edited.bvh")
        path, chosen = self._ask_save_path("Export edited clip", start, EXPORT_FILTER)
        if not path:
            return
        named = with_format_suffix(path, chosen)
        # the open clip or set is refused before any "replace?": the answer could not count
        if self._may_export_to(named) and self.may_replace(named):
            self.export_clip(named)

    def _ask_save_path(self, title: str, start: str, filters: str) -> tuple[str, str]:
        """The file named in a save dialog and the filter chosen ("" when cancelled). The dialog
        does not ask about replacing a file itself: the name may be one we refuse (the open
        clip, the bundled resources), which is said first, or get an extension added, which
        names another file; `may_replace` asks about the file written, once refusals are past."""
        dont_ask = QFileDialog.Option.DontConfirmOverwrite
        return QFileDialog.getSaveFileName(self.w, title, start, filters, options=dont_ask)

    def may_replace(self, path: str) -> bool:
        """True to go on writing `path`: no file is there, or the user says to replace it."""
        return not os.path.lexists(path) or self.ask_replace(path)

    def ask_replace(self, path: str) -> bool:
        answer = QMessageBox.question(
            self.w,
            "Replace file?",
            f"{Path(path).name} already exists in {Path(path).parent}. Do you want to replace it?",
            Button.Yes | Button.No,
            Button.No,
        )
        return answer == Button.Yes

    def ask_waiting_exports(self, paths: list[str]) -> QMessageBox.StandardButton:
        """Closing while exports wait for the solver: Save (export, then close) / Discard
        (close without exporting) / Cancel."""
        box = QMessageBox(
            QMessageBox.Icon.Question,
            "Export not written yet",
            f"The clip is still being solved, so nothing is written to {_names(paths)} yet. "
            "Export when solving finishes, then close?",
            Button.Save | Button.Discard | Button.Cancel,
            self.w,
        )
        box.button(Button.Save).setText("Export, then close")
        box.button(Button.Discard).setText("Close without exporting")
        box.setDefaultButton(Button.Save)
        return Button(box.exec())

    def open_clip_dialog(self) -> None:
        start = folder(self.doc.clip_path)
        path, _ = QFileDialog.getOpenFileName(self.w, "Open clip", start, BVH_FILTER)
        if path:
            self.open_clip(path)

    def open_set_dialog(self) -> None:
        start = folder(self.doc.set_path or self.doc.clip_path)
        path, _ = QFileDialog.getOpenFileName(self.w, "Open constraint set", start, SET_FILTER)
        if path:
            self.open_set(path)

    # ------------------------------------------------------------------ unsaved edits
    def ask_unsaved(self, doing: str) -> QMessageBox.StandardButton:
        """Save / Discard / Cancel before `doing` would lose unsaved constraint edits."""
        return QMessageBox.question(
            self.w,
            "Unsaved changes",
            f"The constraint set has unsaved changes. Save them before {doing}?",
            Button.Save | Button.Discard | Button.Cancel,
            Button.Save,
        )

    def maybe_save(self, doing: str) -> bool:
        """True when it is fine to go on (nothing unsaved, saved, or discarded)."""
        commit_typed_field()  # a value typed but not entered yet is unsaved work too
        if not self.w.dirty:
            return True
        answer = self.ask_unsaved(doing)
        if answer == Button.Save:
            return self.save_set()
        if answer == Button.Discard:
            self.drop_autosave()
            return True
        return False

    # ------------------------------------------------------------------ autosave
    def schedule_autosave(self, *_args: object) -> None:
        self._autosave_timer.start()

    def stop_autosave(self) -> None:
        self._autosave_timer.stop()

    def autosave_now(self) -> None:
        """Keep unsaved edits on disk (or drop the autosave once nothing is unsaved)."""
        where, clip = self.settings.autosave_dir(), self.doc.clip_path
        if clip is None:
            return
        if self.w.dirty:
            try:
                autosave.write_autosave(where, clip, self.doc.set_path, self.doc.cset)
            except OSError as exc:
                log.warning("autosave failed: %s", exc)
                return  # a copy left on a clip these edits came from is still their only one
        else:
            autosave.remove_autosave(where, clip)
        self._drop_carried_from()

    def drop_autosave(self) -> None:
        """Saved or knowingly discarded: nothing to offer back next time."""
        autosave.remove_autosave(self.settings.autosave_dir(), self.doc.clip_path)
        self._drop_carried_from()

    def _carry_autosave(self, leaving: str | None) -> None:
        """The kept set's edits are on the new clip now, and so is their crash copy: written
        under it at once, and only then dropped from the clip left, where it would later be
        offered back as never saved, even once these edits were saved here."""
        if leaving is None or os.path.abspath(leaving) == os.path.abspath(self.doc.clip_path):
            return
        self._carried_from.append(leaving)
        self.stop_autosave()
        self.autosave_now()

    def _drop_carried_from(self) -> None:
        """The open clip has the edits' crash copy (or they need none): the copies on the clips
        they were carried from go."""
        here = os.path.abspath(self.doc.clip_path or "")
        for clip in self._carried_from:
            if os.path.abspath(clip) != here:
                autosave.remove_autosave(self.settings.autosave_dir(), clip)
        self._carried_from = []

    def _offer_autosave(self) -> None:
        """After opening a clip: bring back edits autosaved on it and never saved."""
        saved = autosave.read_autosave(self.settings.autosave_dir(), self.doc.clip_path or "")
        if saved is None or saved.cset == self.doc.cset:
            return
        if autosave.saved_since(saved):
            self.drop_autosave()  # stale: left behind after its edits were saved
            return
        if not self.ask_restore(saved):
            self.drop_autosave()
            return
        try:
            self.doc.bind(saved.cset)
        except InputError as exc:
            self.w.show_error("The autosaved edits do not fit this clip", describe(exc))
            return
        sel = self.doc.selection
        self.w.push(
            SetEdit(self.doc, "Restore autosaved edits", self.doc.cset, saved.cset, sel, sel)
        )

    def ask_restore(self, saved: autosave.Autosave) -> bool:
        when = datetime.fromtimestamp(saved.mtime).strftime("%Y-%m-%d %H:%M")
        answer = QMessageBox.question(
            self.w,
            "Unsaved edits found",
            f"DefMove kept constraint edits on this clip that were never saved ({when}). "
            "Bring them back?",
            Button.Yes | Button.No,
            Button.Yes,
        )
        return answer == Button.Yes

    # ------------------------------------------------------------------ recent files
    def _remember(self, path: str) -> None:
        self.settings.add_recent_file(path)
        self.rebuild_recent_menu()

    def rebuild_recent_menu(self) -> None:
        menu = self.recent_menu
        if menu is None:
            return
        menu.clear()
        files = self.settings.recent_files()
        for f in files:
            a = menu.addAction(Path(f).name)
            a.setToolTip(f)
            a.setStatusTip(f)
            a.triggered.connect(lambda _checked=False, f=f: self.open_path(f))
        menu.setEnabled(bool(files))


def with_format_suffix(path: str, chosen_filter: str) -> str:
    """`path` as given when its extension names a format; else with the extension of the
    format filter chosen in the dialog (as given under "All files": the export refuses it)."""
    if Path(path).suffix.lower() in EXPORT_FILTERS.values():
        return path
    return path + EXPORT_FILTERS.get(chosen_filter, "")


def _names(paths: list[str]) -> str:
    """Files for a message: "a.bvh and b.glb"."""
    return " and ".join(paths)


def describe(exc: BaseException) -> str:
    """The message for a refused file: InputError already names the file and the place."""
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


def _short(exc: InputError) -> str:
    """The reason alone, without the file and place (for a one-line status message)."""
    return exc.message.strip().splitlines()[0] if exc.message.strip() else type(exc).__name__


def dropped_paths(urls: list[QUrl]) -> list[str]:
    """The local .bvh and .json files among dropped URLs."""
    out = []
    for url in urls:
        if url.isLocalFile():
            path = url.toLocalFile()
            if path.lower().endswith((".bvh", ".json")):
                out.append(path)
    return out


def writable_folder(path: str | os.PathLike[str]) -> bool:
    """`path` is an existing folder this process may create files in."""
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def documents_folder() -> str:
    """The user's documents folder (created if missing), else the home folder."""
    docs = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.DocumentsLocation)
    if docs:
        with contextlib.suppress(OSError):
            os.makedirs(docs, exist_ok=True)
        if writable_folder(docs):
            return docs
    return str(Path.home())


def folder(path: str | None) -> str:
    return str(Path(path).parent) if path else str(Path.home())


def bundle_folder() -> Path:
    """The installed package's resources folder (the demo's clip and sets), links resolved."""
    return Path(os.path.realpath(resource_path("")))


def is_bundled(path: str | os.PathLike[str]) -> bool:
    """`path` is in the installed package's resources folder (the demo's set, say)."""
    return Path(os.path.realpath(path)).is_relative_to(bundle_folder())


def may_write_in(path: str | os.PathLike[str]) -> bool:
    """`path` is a folder to propose saving in: writable, and not the bundled resources."""
    return writable_folder(path) and not is_bundled(path)
