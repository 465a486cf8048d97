"""Edit › Plant feet…: detect the clip's foot contacts and add the constraints that plant them
(../shared/specs/foot-contacts.md, docs/contacts.md).

The dialog shows the foot joints (Feet: empty for the heel and toe of each leg found by H-Anim
names, or joint names as `--feet` takes them) and the thresholds; every change re-detects and
shows the result at once in the document (the timeline shows one row per foot point with a bar
per contact, the plant constraints' goals; the view re-solves and draws the planted points as
squares), as a live edit: OK makes the whole of it one undo step, Cancel puts the set back as
it was. The plant constraints go to priority 1 and the set's own constraints one level down, as
`defmove apply --plant-feet` does. Where no foot is found (a clip whose feet H-Anim names do not
find, an unknown joint in Feet) the dialog says why, what was looked for, and plants nothing.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPoint, Qt
from PySide6.QtWidgets import (
    QDialog,
    QDialogButtonBox,
    QDoubleSpinBox,
    QFormLayout,
    QLabel,
    QLineEdit,
    QVBoxLayout,
    QWidget,
)

from solver.clip import Clip
from solver.contacts.cli import feet_list
from solver.contacts.detect import (
    HEIGHT_FRACTION,
    MIN_CONTACT_S,
    MIN_GAP_S,
    SPEED_FRACTION,
    Detection,
    detect_contacts,
)
from solver.contacts.plant import plant_for_set, plant_set, with_plant
from solver.errors import InputError
from solver.files.units import axis_index
from solver.kinematics import forward_kinematics
from solver.sets.binding import set_to_clip_factor
from solver.sets.model import ConstraintSet

if TYPE_CHECKING:
    from defmove_gui.actions import EditActions
    from defmove_gui.document import Document

LABEL = "Plant feet"
LOWEST_BAND = 0.12  # the lowest joints offered: within this × the figure's size of the lowest


def _spin(parent: QWidget, value: float, maximum: float, decimals: int, suffix: str, tip: str):
    s = QDoubleSpinBox(parent)
    s.setDecimals(decimals)
    s.setRange(0.0, maximum)
    s.setSingleStep(max(10.0**-decimals, value / 10.0))
    s.setValue(value)
    s.setSuffix(suffix)
    s.setToolTip(tip)
    s.setKeyboardTracking(False)  # one re-detection per committed value, not per key
    return s


class PlantFeetDialog(QDialog):
    """The foot joints and thresholds of the detection and a summary of what they find; a live
    edit of `doc` through `actions` from the moment it opens (see the module docstring).

    `detection` is None while no foot point is found; `error` then says why (else "")."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        clip = doc.clip
        assert clip is not None
        super().__init__(parent)
        self.setWindowTitle("Plant feet")
        self.doc, self.actions = doc, actions
        self.before: ConstraintSet = doc.cset
        self.detection: Detection | None = None
        self.error = ""
        height = float(doc.units().height)
        size = height if height > 0 else 1.0  # the figure's size, as detect_contacts takes it
        self._factor = set_to_clip_factor(self.before, clip, doc.units_override, doc.up_override)
        form = QFormLayout()
        self.feet_edit = QLineEdit(self)
        self.feet_edit.setPlaceholderText("heel and toe of each leg, by H-Anim names")
        self.feet_edit.setClearButtonEnabled(True)
        self.feet_edit.setToolTip(
            "The joints to plant, comma-separated, each on its own: the clip's own names or "
            "H-Anim names (as defmove's --feet). Empty: the heel and toe of each leg, found "
            "by H-Anim names. Enter or leaving the field shows their contacts."
        )
        self.feet_edit.editingFinished.connect(self._feet_edited)
        self.feet_edit.installEventFilter(self)
        self.height_spin = _spin(
            self, HEIGHT_FRACTION * size, 10.0 * size, 3, "",
            "Largest height above the floor in contact, clip units "
            f"(default {HEIGHT_FRACTION:g} × the figure's height)",
        )  # fmt: skip
        self.speed_spin = _spin(
            self, SPEED_FRACTION * size, 100.0 * size, 2, " /s",
            "Largest speed in contact, clip units per second "
            f"(default {SPEED_FRACTION:g} × the figure's height per second)",
        )  # fmt: skip
        self.min_contact_spin = _spin(
            self, MIN_CONTACT_S, 10.0, 3, " s", "Shorter runs of contact frames are dropped"
        )
        self.min_gap_spin = _spin(
            self, MIN_GAP_S, 10.0, 3, " s", "Shorter gaps between two contacts are closed"
        )
        form.addRow("Feet", self.feet_edit)
        form.addRow("Height", self.height_spin)
        form.addRow("Speed", self.speed_spin)
        form.addRow("Shortest contact", self.min_contact_spin)
        form.addRow("Shortest gap", self.min_gap_spin)
        self.summary = QLabel(self)
        self.summary.setWordWrap(True)
        self.summary.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.summary.setTextFormat(Qt.TextFormat.PlainText)
        self._lowest: list[str] | None = None  # the clip's lowest joints, once needed
        self.hint = QLabel(self)  # where no foot is found: the joints to try, a link fills them
        self.hint.setWordWrap(True)
        self.hint.setTextFormat(Qt.TextFormat.RichText)
        self.hint.linkActivated.connect(self.use_lowest_joints)
        self.hint.setVisible(False)
        buttons = QDialogButtonBox(
            QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel, self
        )
        self.ok_button = buttons.button(QDialogButtonBox.StandardButton.Ok)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        layout = QVBoxLayout(self)
        note = QLabel(
            "Contacts are planted at priority 1; the set's constraints move one level down.",
            self,
        )
        note.setWordWrap(True)
        layout.addWidget(note)
        layout.addLayout(form)
        layout.addWidget(self.summary)
        layout.addWidget(self.hint)
        layout.addWidget(buttons)
        self.setMinimumWidth(460)  # room for the summary's and the errors' lines
        for s in (self.height_spin, self.speed_spin, self.min_contact_spin, self.min_gap_spin):
            s.valueChanged.connect(self.update_preview)
        self._feet_text = self.feet_edit.text()  # what the shown detection was made with
        self.actions.begin_live(LABEL)
        self.update_preview()
        if self.detection is None:  # no foot by H-Anim names: the user names them
            self.feet_edit.setFocus()

    def feet(self) -> list[str] | None:
        """The joints named in Feet (None when empty: the H-Anim heel and toe of each leg).
        Raises `InputError` as `--feet` does (a field of commas names no joint)."""
        text = self.feet_edit.text()
        return feet_list(text) if text.strip() else None

    def planted(self) -> ConstraintSet:
        """The set before the dialog with the contacts found by the current feet and
        thresholds. Raises `InputError` (`NoFootError`) where no foot point is found."""
        clip = self.doc.clip
        assert clip is not None
        self.detection = detect_contacts(
            clip,
            feet=self.feet(),
            height=self.height_spin.value(),
            speed=self.speed_spin.value(),
            min_contact=self.min_contact_spin.value(),
            min_gap=self.min_gap_spin.value(),
            clip_units_override=self.doc.units_override,
            up=self.doc.up_override,
        )
        plant = plant_set(self.detection)
        if not plant.constraints:
            return self.before
        return with_plant(self.before, plant_for_set(self.before, plant, self._factor))

    def update_preview(self) -> None:
        """Re-detect and show the result in the document (timeline rows, view); where no foot
        point is found, the set as it was and the reason in the summary (OK disabled)."""
        self._feet_text = self.feet_edit.text()
        try:
            cset, self.error = self.planted(), ""
        except InputError as exc:  # an unknown joint in Feet, no foot by H-Anim names
            cset, self.detection, self.error = self.before, None, _in_dialog_words(exc.message)
        self.actions.live(cset)
        d = self.detection
        self.ok_button.setEnabled(d is not None)
        names = ", ".join(self.lowest_joints()) if d is None else ""
        if self.hint.isHidden() == bool(names):
            self.hint.setVisible(bool(names))
            self.adjustSize()  # no blank line left where the hint was
        if d is None:
            self.summary.setStyleSheet("color: #f0a05a;")
            self.summary.setText(self.error)
            self.hint.setText(
                '<a href="use" style="color: #7fb2ff;">Use the clip\'s lowest joints</a>: '
                + html.escape(names)
            )
            self.feet_edit.setPlaceholderText("joint names, comma-separated")
            return
        self.summary.setStyleSheet("")
        parts = [
            f"{p.name}: {len(d.of_point(k))} ({100 * d.share(k):.0f} % of frames)"
            for k, p in enumerate(d.points)
        ]
        self.summary.setText(f"{len(d.contacts)} contacts — " + ", ".join(parts))

    def lowest_joints(self) -> list[str]:
        """The clip's joints nearest the floor (`lowest_joints`), computed once."""
        if self._lowest is None:
            clip = self.doc.clip
            assert clip is not None
            units = self.doc.units()
            self._lowest = lowest_joints(clip, units.up, units.height or 1.0)
        return self._lowest

    def use_lowest_joints(self, _link: str = "") -> None:
        """Fill Feet with the clip's lowest joints and re-detect (the hint's link)."""
        self.feet_edit.setText(", ".join(self.lowest_joints()))
        self.update_preview()

    def _feet_edited(self) -> None:
        if self.feet_edit.text() != self._feet_text:
            self.update_preview()

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:  # noqa: N802 - Qt API
        """Enter in Feet after a change shows the new feet's contacts and keeps the dialog
        open (the user sees them before OK); Enter again is OK, as in the other fields."""
        if (
            watched is self.feet_edit
            and event.type() == QEvent.Type.KeyPress
            and event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter)  # type: ignore[attr-defined]
            and self.feet_edit.text() != self._feet_text
        ):
            self.update_preview()
            return True
        return super().eventFilter(watched, event)

    def accept(self) -> None:
        self.actions.end_live()
        super().accept()
        self._back_to_the_window()

    def reject(self) -> None:
        self.actions.cancel_live()
        super().reject()
        self._back_to_the_window()

    def _back_to_the_window(self) -> None:
        """The editor's window active again once the dialog is closed (keys such as Space
        play at once): with no window manager (Xvfb, offscreen) no window was, and the views
        took no drag until a click activated one."""
        parent = self.parentWidget()
        if parent is not None and parent.isVisible():
            parent.activateWindow()


def open_plant_feet(
    doc: Document, actions: EditActions, parent: QWidget, tell
) -> PlantFeetDialog | None:
    """Open the dialog (window-modal, not blocking); None with `tell(reason)` when there is no
    clip. A clip with no foot found by H-Anim names opens it too, its Feet field focused."""
    if doc.clip is None:
        tell("Open a clip first")
        return None
    if actions.live_active:
        return None
    dialog = PlantFeetDialog(doc, actions, parent)
    dialog.adjustSize()
    # At the window's top right (over the constraint panel, which the modal dialog makes
    # inert), not centred: the feet in the view and their rows on the timeline stay in sight.
    corner = parent.mapToGlobal(QPoint(parent.width() - dialog.width() - 16, 64))
    dialog.move(max(corner.x(), parent.mapToGlobal(QPoint(0, 0)).x()), corner.y())
    dialog.open()
    return dialog


def _in_dialog_words(message: str) -> str:
    """A detection's refusal as the dialog says it: its Feet field where the command line's
    message names --feet, as a sentence."""
    text = message.replace("with --feet J,...", "in Feet").replace("--feet", "Feet")
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".")


def lowest_joints(clip: Clip, up: str, size: float, n: int = 4) -> list[str]:
    """At most `n` joints of `clip` nearest the floor, in the skeleton's order: the lowest by
    median height along the signed `up` axis over the clip (200 frames at most), within
    LOWEST_BAND × the figure's `size` of the lowest (a knee above an ankle with no toe joint
    is not a foot), roots left out (Bandai's lies on the floor). What its feet most likely are,
    offered where H-Anim names find none."""
    step = max(1, clip.n_frames // 200)
    p = forward_kinematics(clip.skeleton, clip.channels[::step]).p_world
    axis, sign = axis_index(up)
    height = np.median(sign * p[:, :, axis], axis=0)
    height[clip.skeleton.parents < 0] = np.inf
    if not np.isfinite(height).any():
        return []
    near = np.flatnonzero(height <= np.min(height) + LOWEST_BAND * size)
    lowest = near[np.argsort(height[near], kind="stable")[:n]]
    return [clip.skeleton.names[j] for j in sorted(int(j) for j in lowest)]
