"""Edits that act on the current selection: the Edit menu's, the skeleton tree's ticks and the
timeline's timing drags. Qt-free: a refusal is told through `tell(message)`."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from defmove_gui.actions import EditActions
from defmove_gui.document import Document


class SelectionEdits:
    """Slots for the window's actions and widgets; every change goes through `EditActions`."""

    def __init__(self, doc: Document, actions: EditActions, tell: Callable[[str], None]):
        self.doc, self.actions, self.tell = doc, actions, tell

    def add_constraint(self) -> None:
        """A constraint on the selected joint."""
        j = self.doc.selection.joint
        if self._can_add_to(j, "Select a joint first (click it in the view or the skeleton tree)"):
            self.actions.add_constraint(j)

    def add_kind_constraint(self, kind: str) -> None:
        """A point, orientation or aim constraint on the selected joint, or the centre of mass
        (which needs no joint) (v2)."""
        j = self.doc.selection.joint
        if kind == "centre of mass":
            if self.doc.clip is not None:
                self.actions.add_kind_constraint(j, kind)
        elif self._can_add_to(
            j, "Select a joint first (click it in the view or the skeleton tree)"
        ):
            self.actions.add_kind_constraint(j, kind)

    def add_goal(self, kind: str) -> None:
        """A goal of `kind` on the selected constraint, around the current frame."""
        k = self.doc.selection.constraint
        if self._can_add_to(k, "Select or add a constraint first (Ctrl+K)"):
            self.actions.add_goal(k, kind)

    def _can_add_to(self, selected: int, refusal: str) -> bool:
        """True when a clip is open and `selected` (an index, -1 for none) names something;
        with a clip but nothing selected, tells `refusal`."""
        if self.doc.clip is None:
            return False
        if selected < 0:
            self.tell(refusal)
            return False
        return True

    def duplicate_selected(self) -> None:
        k = self.doc.selection.constraint
        if k >= 0:
            self.actions.duplicate_constraint(k)

    def delete_selected(self) -> None:
        """The selected goal, or the selected constraint when no goal is selected."""
        s = self.doc.selection
        if self.doc.goal() is not None:
            self.actions.remove_goal(s.constraint, s.goal)
        elif s.constraint >= 0:
            self.actions.remove_constraint(s.constraint)

    def recruit_ticked(self, names: list[str]) -> None:
        k = self.doc.selection.constraint
        if k >= 0 and names:
            self.actions.set_recruit(k, tuple(names))

    def timing_drag_started(self, k: int, g: int) -> None:
        self.doc.select(constraint=k, goal=g)
        self.actions.begin_live(f"Retime goal {g + 1} of {self.doc.cset.constraints[k].name}")

    def timing_drag_finished(self, k: int, g: int, timing: Sequence[float]) -> None:
        self.actions.live_goal_timing(k, g, timing)
        self.actions.end_live()
