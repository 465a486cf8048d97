"""The animator's edits as one Qt-free API: each builds a `SetEdit` and hands it to `push`.

The window passes its QUndoStack bridge as `push`; tests and scripts can pass
`commands.History().push`. Live edits (a goal or timing being dragged) go through
`begin_live` / `live` / `end_live`: the document follows every mouse move, and the whole drag
becomes one command when the mouse is released.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from defmove_gui import commands as cmd
from defmove_gui import scene
from defmove_gui.document import Document, Selection
from solver.sets.model import ConstraintSet, Goal, Recruit, Timing

Push = Callable[[cmd.SetEdit], None]

# A new goal ramps in and out over this long around the current frame (seconds).
GOAL_RAMP = 0.25
GOAL_HOLD = 0.25


class EditActions:
    """Every edit of the constraint set the editor offers (see the module docstring)."""

    def __init__(self, doc: Document, push: Push):
        self.doc = doc
        self.push = push
        self._live: tuple[str, ConstraintSet, Selection] | None = None

    # ------------------------------------------------------------------ helpers
    def _commit(
        self,
        label: str,
        after: ConstraintSet,
        *,
        selection: Selection | None = None,
        merge_key: str | None = None,
    ) -> None:
        if after == self.doc.cset:
            return
        self.push(cmd.set_edit(self.doc, label, after, selection=selection, merge_key=merge_key))

    def _name(self, k: int) -> str:
        return self.doc.cset.constraints[k].name

    # ------------------------------------------------------------------ constraints
    def add_constraint(self, joint: int) -> int:
        """A point constraint on `joint` (one level below the others); selects it."""
        name = self.doc.clip.skeleton.names[joint]  # type: ignore[union-attr]
        after, k = cmd.add_constraint_edit(self.doc.cset, name)
        self._commit(
            f"Add constraint on {name}",
            after,
            selection=Selection(joint=joint, constraint=k, goal=-1),
        )
        return k

    def remove_constraint(self, k: int) -> None:
        after = cmd.remove_constraint_edit(self.doc.cset, k)
        sel = Selection(self.doc.selection.joint, min(k, len(after.constraints) - 1), -1)
        self._commit(f"Remove constraint {self._name(k)}", after, selection=sel)

    def duplicate_constraint(self, k: int) -> int:
        after, new = cmd.duplicate_constraint_edit(self.doc.cset, k)
        self._commit(
            f"Duplicate constraint {self._name(k)}",
            after,
            selection=Selection(self.doc.selection.joint, new, -1),
        )
        return new

    def set_constraint(self, k: int, label: str, *, merge: bool = False, **changes: object) -> None:
        """Change fields of constraint k (`merge`: fold repeated changes of the same fields)."""
        after = cmd.constraint_field_edit(self.doc.cset, k, **changes)
        key = f"c{k}:{','.join(sorted(changes))}" if merge else None
        self._commit(f"{label} of {self._name(k)}", after, merge_key=key)

    def set_priority(self, k: int, priority: int) -> None:
        self.set_constraint(k, f"Priority {priority}", merge=True, priority=int(priority))

    def set_recruit(self, k: int, recruit: Recruit) -> None:
        after = cmd.set_recruit_edit(self.doc.cset, k, recruit)
        self._commit(f"Recruit of {self._name(k)}", after)

    # ------------------------------------------------------------------ goals
    def default_timing(self) -> Timing:
        """Fully on at the current frame, easing in and out over GOAL_RAMP seconds."""
        t = self.doc.time
        end = self.doc.clip.duration if self.doc.clip is not None else t
        raw = [t - GOAL_HOLD - GOAL_RAMP, t - GOAL_HOLD, t + GOAL_HOLD, t + GOAL_HOLD + GOAL_RAMP]
        return cmd.ordered_timing([min(max(x, 0.0), end) for x in raw])

    def effector_value(self, k: int, frame: str = "world") -> tuple[float, float, float]:
        """The effector's position on the current frame (edited motion), in the set's units,
        as a position-goal target in `frame` (world or a joint name)."""
        doc = self.doc
        p = scene.effector_point(doc, k, doc.edited_pose_at(doc.frame))[0]
        if frame == "world":
            v = p / doc.set_to_clip
            return (float(v[0]), float(v[1]), float(v[2]))
        from solver.kinematics import to_joint_frame
        from solver.names.hanim import resolve_joint

        fi = resolve_joint(list(doc.clip.skeleton.names), frame)  # type: ignore[union-attr]
        local = to_joint_frame(doc.edited_pose_at(doc.frame), fi, p[None])[0] / doc.set_to_clip
        return (float(local[0]), float(local[1]), float(local[2]))

    def add_goal(self, k: int, kind: str = "position", frame: str = "world") -> int:
        """A goal on constraint k, active around the current frame; a position goal starts at
        the effector's current position (so adding it changes nothing until it is moved), an
        offset goal at a zero offset."""
        value = self.effector_value(k, frame) if kind == "position" else (0.0, 0.0, 0.0)
        goal = Goal(kind=kind, value=value, timing=self.default_timing(), frame=frame)  # type: ignore[arg-type]
        after, g = cmd.add_goal_edit(self.doc.cset, k, goal)
        self._commit(
            f"Add {kind} goal to {self._name(k)}",
            after,
            selection=Selection(self.doc.selection.joint, k, g),
        )
        return g

    def remove_goal(self, k: int, g: int) -> None:
        after = cmd.remove_goal_edit(self.doc.cset, k, g)
        left = len(after.constraints[k].goals)
        sel = Selection(self.doc.selection.joint, k, min(g, left - 1))
        self._commit(f"Remove goal {g + 1} of {self._name(k)}", after, selection=sel)

    def set_goal(
        self, k: int, g: int, label: str, *, merge: bool = False, **changes: object
    ) -> None:
        after = cmd.goal_field_edit(self.doc.cset, k, g, **changes)
        key = f"g{k}.{g}:{','.join(sorted(changes))}" if merge else None
        self._commit(f"{label} of goal {g + 1} of {self._name(k)}", after, merge_key=key)

    def set_goal_timing(self, k: int, g: int, timing: Sequence[float]) -> None:
        self.set_goal(k, g, "Timing", merge=True, timing=cmd.ordered_timing(timing))

    def set_goal_value(self, k: int, g: int, value: Sequence[float]) -> None:
        self.set_goal(k, g, "Value", merge=True, value=cmd.vec3(value))

    def set_goal_frame(self, k: int, g: int, frame: str) -> None:
        """Express the goal in another frame, keeping where it is on the current frame."""
        goal = self.doc.cset.constraints[k].goals[g]
        world = scene.goal_world(self.doc, k, g)
        moved = cmd.goal_field_edit(self.doc.cset, k, g, frame=frame)
        bound = self.doc.bind(moved)
        value = scene.goal_value_for_world(self.doc, k, g, world, bound=bound)
        after = cmd.goal_field_edit(moved, k, g, value=value)
        if goal.frame != frame:
            self._commit(f"Frame {frame} of goal {g + 1} of {self._name(k)}", after)

    def set_goal_kind(self, k: int, g: int, kind: str) -> None:
        """Make the goal a position or an offset goal, keeping where it is on this frame."""
        goal = self.doc.cset.constraints[k].goals[g]
        if goal.kind == kind:
            return
        world = scene.goal_world(self.doc, k, g)
        changed = cmd.goal_field_edit(self.doc.cset, k, g, kind=kind)
        value = scene.goal_value_for_world(self.doc, k, g, world, bound=self.doc.bind(changed))
        after = cmd.goal_field_edit(changed, k, g, value=value)
        self._commit(f"Make goal {g + 1} of {self._name(k)} a {kind} goal", after)

    def set_goal_to_effector(self, k: int, g: int) -> None:
        goal = self.doc.cset.constraints[k].goals[g]
        zero = (0.0, 0.0, 0.0)
        value = self.effector_value(k, goal.frame) if goal.kind == "position" else zero
        self.set_goal(k, g, "Goal to effector", value=value)

    # ------------------------------------------------------------------ set
    def set_preserve(self, preserve: bool) -> None:
        self._commit(
            "Preserve joint angles " + ("on" if preserve else "off"),
            cmd.set_preserve_edit(self.doc.cset, preserve),
        )

    def set_limits(self, limits: Mapping[str, Mapping[str, tuple[float, float]]]) -> None:
        self._commit("Joint limits", cmd.set_limits_edit(self.doc.cset, limits))

    # ------------------------------------------------------------------ live drags
    def begin_live(self, label: str) -> None:
        self._live = (label, self.doc.cset, self.doc.selection)

    @property
    def live_active(self) -> bool:
        return self._live is not None

    def live(self, after: ConstraintSet) -> None:
        """Show `after` at once (no command yet)."""
        if self._live is None:
            self.begin_live("Edit")
        if after != self.doc.cset:
            self.doc.replace_set(after)

    def live_goal_world(self, k: int, g: int, world: np.ndarray) -> None:
        value = scene.goal_value_for_world(self.doc, k, g, world)
        self.live(cmd.goal_field_edit(self.doc.cset, k, g, value=value))

    def live_goal_timing(self, k: int, g: int, timing: Sequence[float]) -> None:
        self.live(cmd.goal_field_edit(self.doc.cset, k, g, timing=cmd.ordered_timing(timing)))

    def end_live(self) -> None:
        """One command from the set before the drag to the set now (nothing if unchanged)."""
        if self._live is None:
            return
        label, before, sel_before = self._live
        self._live = None
        if self.doc.cset == before:
            return
        self.push(
            cmd.set_edit(self.doc, label, self.doc.cset, before=before, selection_before=sel_before)
        )

    def cancel_live(self) -> None:
        if self._live is not None:
            _label, before, sel = self._live
            self._live = None
            self.doc.replace_set(before, selection=sel)
