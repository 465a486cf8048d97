"""The status bar: what the solver is doing (with progress), the set's size, the clip's units."""

from __future__ import annotations

from PySide6.QtWidgets import QLabel, QProgressBar, QStatusBar, QToolButton

from defmove_gui.widgets.error_plot import level_index
from solver.sets.model import ConstraintSet

PREPARING = "preparing the solver…"


def set_summary(cset: ConstraintSet) -> str:
    """'3 constraints, 2 levels' (the number of distinct priorities)."""
    n = len(cset.constraints)
    levels = len(level_index([c.priority for c in cset.constraints]))
    return f"{n} constraint{'s' if n != 1 else ''}, {levels} level{'s' if levels != 1 else ''}"


class SolveStatus:
    """The widgets the window puts in its status bar, and how they change."""

    def __init__(self, bar: QStatusBar):
        self.bar = bar
        self.solve_label = QLabel("", bar)
        self.solve_label.setToolTip("What the solver is doing")
        self.solve_bar = QProgressBar(bar)
        self.solve_bar.setMaximumWidth(160)
        self.solve_bar.setToolTip("Share of the changed frames solved so far")
        self.solve_bar.setVisible(False)
        self.set_label = QLabel("", bar)
        self.set_label.setToolTip("Constraints in the set and the number of priority levels")
        # A button: its menu (ClipOrientation's) sets the clip's up axis and units.
        self.units_label = QToolButton(bar)
        self.units_label.setObjectName("units_button")
        self.units_label.setAutoRaise(True)
        self.units_label.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        self.units_label.setToolTip(
            "The clip's length unit and up axis (detected from its motion): click to change them"
        )
        bar.addWidget(self.solve_label)
        bar.addWidget(self.solve_bar)
        bar.addPermanentWidget(self.set_label)
        bar.addPermanentWidget(self.units_label)

    def show_progress(self, done: int, total: int, first: int, last: int) -> None:
        """`done` of `total` changed frames solved, the job spanning frames first..last."""
        if done >= total:
            return
        self.solve_bar.setVisible(True)
        self.solve_bar.setMaximum(max(total, 1))
        self.solve_bar.setValue(done)
        self.solve_label.setText(f"solving frames {first}–{last}")

    def show_preparing(self) -> None:
        """The solver's kernels are compiling (first start) or loading: edits wait for them."""
        self.solve_bar.setVisible(False)
        self.solve_label.setText(PREPARING)
        self.solve_label.setToolTip(
            "The solver is compiling its fast kernels (the first start takes a few seconds, "
            "later starts load them from disk); your edits are solved as soon as it is ready"
        )

    def show_ready(self) -> None:
        if self.solve_label.text() == PREPARING:
            self.solve_label.setText("")
        self.solve_label.setToolTip("What the solver is doing")

    def show_previewing(self, frame: int) -> None:
        """A goal drag: the current frame follows it, the other frames solve on release."""
        self.solve_bar.setVisible(False)
        self.solve_label.setText(f"frame {frame} follows the drag · the rest solves on release")

    def show_idle(self) -> None:
        self.solve_bar.setVisible(False)
        self.solve_label.setText("solved")

    def show_units(self, name: str, up: str, how: str = "") -> None:
        """'cm · y-up' ('-y-up' for a clip upside down); `how` says how they were decided."""
        self.units_label.setText(f"{name} · {up}-up")
        tip = "The clip's length unit and up axis: click to change them"
        self.units_label.setToolTip(f"{tip}\n{how}" if how else tip)

    def show_set(self, cset: ConstraintSet) -> None:
        self.set_label.setText(set_summary(cset))

    def tell(self, message: str, msecs: int = 5000) -> None:
        """A passing message to the animator (left side of the bar)."""
        self.bar.showMessage(message, msecs)
