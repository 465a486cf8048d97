"""Edit › Plant feet…: detect the clip's foot contacts and add the constraints that plant them
(../shared/specs/foot-contacts.md, docs/contacts.md).

The dialog shows the thresholds; every change re-detects and shows the result at once in the
document (the timeline shows one row per foot point with a bar per contact, the plant
constraints' goals; the view re-solves and draws the planted points as squares), as a live
edit: OK makes the whole of it one undo step, Cancel puts the set back as it was.
The plant constraints go to priority 1 and the set's own constraints one level down, as
`defmove apply --plant-feet` does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from PySide6.QtWidgets import (
    QDialog,
    QDialogButtonBox,
    QDoubleSpinBox,
    QFormLayout,
    QLabel,
    QVBoxLayout,
    QWidget,
)

from solver.contacts.detect import (
    HEIGHT_FRACTION,
    MIN_CONTACT_S,
    MIN_GAP_S,
    SPEED_FRACTION,
    Detection,
    NoFootError,
    detect_contacts,
)
from solver.contacts.plant import plant_for_set, plant_set, with_plant
from solver.sets.binding import set_to_clip_factor
from solver.sets.model import ConstraintSet

if TYPE_CHECKING:
    from defmove_gui.actions import EditActions
    from defmove_gui.document import Document

LABEL = "Plant feet"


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
    """The thresholds of the detection and a summary of what they find; a live edit of `doc`
    through `actions` from the moment it opens (see the module docstring).

    Raises `NoFootError` (nothing changed) when the clip has no foot point to find."""

    def __init__(self, doc: Document, actions: EditActions, parent: QWidget | None = None):
        clip = doc.clip
        assert clip is not None
        # Before the QDialog exists: a clip without feet leaves no half-built child behind.
        detection = detect_contacts(
            clip, clip_units_override=doc.units_override, up=doc.up_override
        )
        super().__init__(parent)
        self.setWindowTitle("Plant feet")
        self.doc, self.actions = doc, actions
        self.before: ConstraintSet = doc.cset
        self.detection: Detection = detection
        size = self.detection.size
        self._factor = set_to_clip_factor(self.before, clip, doc.units_override, doc.up_override)
        form = QFormLayout()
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
        form.addRow("Height", self.height_spin)
        form.addRow("Speed", self.speed_spin)
        form.addRow("Shortest contact", self.min_contact_spin)
        form.addRow("Shortest gap", self.min_gap_spin)
        self.summary = QLabel(self)
        self.summary.setWordWrap(True)
        buttons = QDialogButtonBox(
            QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel, self
        )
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
        layout.addWidget(buttons)
        for s in (self.height_spin, self.speed_spin, self.min_contact_spin, self.min_gap_spin):
            s.valueChanged.connect(self.update_preview)
        self.actions.begin_live(LABEL)
        self.update_preview()

    def planted(self) -> ConstraintSet:
        """The set before the dialog with the contacts found by the current thresholds."""
        clip = self.doc.clip
        assert clip is not None
        self.detection = detect_contacts(
            clip,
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
        """Re-detect and show the result in the document (timeline rows, view)."""
        self.actions.live(self.planted())
        d = self.detection
        parts = [
            f"{p.name}: {len(d.of_point(k))} ({100 * d.share(k):.0f} % of frames)"
            for k, p in enumerate(d.points)
        ]
        self.summary.setText(f"{len(d.contacts)} contacts — " + ", ".join(parts))

    def accept(self) -> None:
        self.actions.end_live()
        super().accept()

    def reject(self) -> None:
        self.actions.cancel_live()
        super().reject()


def open_plant_feet(
    doc: Document, actions: EditActions, parent: QWidget, tell
) -> PlantFeetDialog | None:
    """Open the dialog (window-modal, not blocking); None with `tell(reason)` when there is no
    clip or no foot to find."""
    if doc.clip is None:
        tell("Open a clip first")
        return None
    if actions.live_active:
        return None
    try:
        dialog = PlantFeetDialog(doc, actions, parent)
    except NoFootError as exc:
        tell(str(exc))
        return None
    dialog.open()
    return dialog
