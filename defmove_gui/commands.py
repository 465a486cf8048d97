"""Undoable edits of the constraint set, without Qt.

The set is immutable, so every edit is one pure function `ConstraintSet -> ConstraintSet` (the
`*_edit` helpers below) and one command type, `SetEdit`, that swaps the document between the set
before and the set after. `do` / `undo` are idempotent: a drag that already showed its live result
can be pushed as one command whose first `do` changes nothing more. The window bridges these
commands to a `QUndoStack` (menus, shortcuts, clean state); nothing here imports Qt.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

from defmove_gui.document import Document, Selection
from solver.sets.model import Constraint, ConstraintSet, Goal, Recruit, Timing, Vec3
from solver.unused_name import unused_name


class Command(Protocol):
    """An undoable user action."""

    label: str

    def do(self) -> None: ...

    def undo(self) -> None: ...


@dataclass
class SetEdit:
    """Replace the document's constraint set by `after` (undo: back to `before`).

    `merge_key` lets consecutive edits of the same field (typing in a spin box) fold into one
    undo step; None never merges.
    """

    doc: Document
    label: str
    before: ConstraintSet
    after: ConstraintSet
    selection_before: Selection
    selection_after: Selection
    merge_key: str | None = None

    def do(self) -> None:
        if self.doc.cset is not self.after:
            self.doc.replace_set(self.after, selection=self.selection_after)

    def undo(self) -> None:
        if self.doc.cset is not self.before:
            self.doc.replace_set(self.before, selection=self.selection_before)

    def merge(self, other: SetEdit) -> bool:
        """Fold `other` (pushed right after this one) into this command if both share a key."""
        if self.merge_key is None or other.merge_key != self.merge_key:
            return False
        self.after = other.after
        self.selection_after = other.selection_after
        return True


def set_edit(
    doc: Document,
    label: str,
    after: ConstraintSet,
    *,
    selection: Selection | None = None,
    merge_key: str | None = None,
) -> SetEdit:
    """A command from the document's current set and selection to `after` and `selection`
    (default: the selection kept)."""
    return SetEdit(
        doc=doc,
        label=label,
        before=doc.cset,
        after=after,
        selection_before=doc.selection,
        selection_after=doc.selection if selection is None else selection,
        merge_key=merge_key,
    )


@dataclass
class History:
    """A plain undo stack (the Qt-free twin of the window's QUndoStack, used by tests and
    scripts). `clean` marks the index of the last save."""

    commands: list[Command] = field(default_factory=list)
    index: int = 0
    clean_index: int = 0

    def push(self, command: Command) -> None:
        del self.commands[self.index :]
        command.do()
        last = self.commands[-1] if self.commands else None
        if isinstance(last, SetEdit) and isinstance(command, SetEdit) and last.merge(command):
            return
        self.commands.append(command)
        self.index += 1

    def undo(self) -> None:
        if self.index > 0:
            self.index -= 1
            self.commands[self.index].undo()

    def redo(self) -> None:
        if self.index < len(self.commands):
            self.commands[self.index].do()
            self.index += 1

    @property
    def is_clean(self) -> bool:
        return self.index == self.clean_index

    def set_clean(self) -> None:
        self.clean_index = self.index


# ---------------------------------------------------------------------- pure set edits
def _with_constraint(cset: ConstraintSet, index: int, c: Constraint) -> ConstraintSet:
    cs = list(cset.constraints)
    cs[index] = c
    return replace(cset, constraints=tuple(cs))


def unique_name(cset: ConstraintSet, base: str) -> str:
    """`base`, or `base 2`, `base 3`... whichever no constraint of the set uses yet."""
    return unused_name(base, {c.name for c in cset.constraints}, " ", 2)


def add_constraint_edit(
    cset: ConstraintSet,
    effector: str,
    priority: int | None = None,
    recruit: Recruit = "root",
    name: str | None = None,
) -> tuple[ConstraintSet, int]:
    """Append a point constraint on `effector`; returns the new set and the new index.

    Its priority defaults to one level below the lowest existing one, so a new constraint never
    disturbs what is already there; `recruit` (default "root") says which joints it may move
    (`solver.names.limbs.limb_recruit` gives the editor's default: the effector's limb).
    """
    if priority is None:
        priority = max((c.priority for c in cset.constraints), default=0) + 1
    c = Constraint(
        name=unique_name(cset, name or effector),
        effector=effector,
        priority=priority,
        recruit=recruit,
    )
    return replace(cset, constraints=(*cset.constraints, c)), len(cset.constraints)


def remove_constraint_edit(cset: ConstraintSet, index: int) -> ConstraintSet:
    cs = list(cset.constraints)
    del cs[index]
    return replace(cset, constraints=tuple(cs))


def duplicate_constraint_edit(cset: ConstraintSet, index: int) -> tuple[ConstraintSet, int]:
    """Insert a copy (new unique name) right after `index`; returns the set and its index."""
    src = cset.constraints[index]
    copy = replace(src, name=unique_name(cset, f"{src.name} copy"))
    cs = list(cset.constraints)
    cs.insert(index + 1, copy)
    return replace(cset, constraints=tuple(cs)), index + 1


def constraint_field_edit(cset: ConstraintSet, index: int, **changes: object) -> ConstraintSet:
    """Change fields of one constraint (name, effector, offset, priority, recruit, constrain,
    direction, hold_when_inactive)."""
    return _with_constraint(cset, index, replace(cset.constraints[index], **changes))


def set_recruit_edit(cset: ConstraintSet, index: int, recruit: Recruit) -> ConstraintSet:
    if isinstance(recruit, (list, tuple)):
        recruit = tuple(recruit)
    return constraint_field_edit(cset, index, recruit=recruit)


def add_goal_edit(cset: ConstraintSet, index: int, goal: Goal) -> tuple[ConstraintSet, int]:
    """Append `goal` to constraint `index`; returns the set and the goal's index."""
    c = cset.constraints[index]
    new = replace(c, goals=(*c.goals, goal))
    return _with_constraint(cset, index, new), len(c.goals)


def remove_goal_edit(cset: ConstraintSet, index: int, goal: int) -> ConstraintSet:
    c = cset.constraints[index]
    goals = list(c.goals)
    del goals[goal]
    return _with_constraint(cset, index, replace(c, goals=tuple(goals)))


def goal_field_edit(cset: ConstraintSet, index: int, goal: int, **changes: object) -> ConstraintSet:
    """Change fields of one goal (kind, value, timing, frame)."""
    c = cset.constraints[index]
    goals = list(c.goals)
    goals[goal] = replace(goals[goal], **changes)
    return _with_constraint(cset, index, replace(c, goals=tuple(goals)))


def ordered_timing(timing: Sequence[float], moved: int | None = None) -> Timing:
    """`timing` with t0 <= t1 <= t2 <= t3 kept: the handle `moved` is stopped by its
    neighbours; without `moved` the values are sorted."""
    t = [float(x) for x in timing]
    if moved is None:
        t.sort()
    else:
        lo = t[moved - 1] if moved > 0 else -float("inf")
        hi = t[moved + 1] if moved < 3 else float("inf")
        t[moved] = min(max(t[moved], lo), hi)
    return (t[0], t[1], t[2], t[3])


def shifted_timing(timing: Timing, delta: float) -> Timing:
    return tuple(float(x) + delta for x in timing)  # type: ignore[return-value]


def set_preserve_edit(cset: ConstraintSet, preserve: bool) -> ConstraintSet:
    return replace(cset, preserve_joint_angles=bool(preserve))


def set_limits_edit(
    cset: ConstraintSet, limits: Mapping[str, Mapping[str, tuple[float, float]]]
) -> ConstraintSet:
    """Replace the joint limits (`limits[joint][channel] = (min_deg, max_deg)`)."""
    clean = {
        j: {ch: (float(lo), float(hi)) for ch, (lo, hi) in chs.items()}
        for j, chs in limits.items()
        if chs
    }
    return replace(cset, joint_limits=clean)


def vec3(values: Sequence[float]) -> Vec3:
    return (float(values[0]), float(values[1]), float(values[2]))


# ---------------------------------------------------------------------- v2 kinds (issue 10)
# The kinds of constraint the editor adds: what the animator picks, and the file's fields.
CONSTRAINT_KINDS = ("point", "orientation", "aim", "centre of mass")


def constraint_kind(c: Constraint) -> str:
    """The kind of `c` as the editor names it: one of CONSTRAINT_KINDS (a line or plane
    constraint on a joint is a "point" constraint with another `constrain`)."""
    if c.is_centre_of_mass:
        return "centre of mass"
    if c.constrain in ("orientation", "aim"):
        return c.constrain
    return "point"


def add_kind_constraint_edit(
    cset: ConstraintSet,
    kind: str,
    effector: str,
    *,
    priority: int | None = None,
    recruit: Recruit = "root",
    aim_axis: Vec3 = (0.0, 0.0, 1.0),
    up: Vec3 = (0.0, 1.0, 0.0),
    name: str | None = None,
) -> tuple[ConstraintSet, int]:
    """Append a constraint of `kind` (CONSTRAINT_KINDS); returns the new set and its index.

    "point" is `add_constraint_edit`; "orientation" holds the joint's turn; "aim" points its
    local `aim_axis` at its goals; "centre of mass" keeps the whole body's centre of mass over
    its ground path (`{"line": up}`, every joint recruited: recruit "root"), whatever
    `effector` is."""
    if kind == "point":
        return add_constraint_edit(cset, effector, priority, recruit, name)
    if kind not in CONSTRAINT_KINDS:
        raise ValueError(f"unknown constraint kind {kind!r}")
    if priority is None:
        priority = max((c.priority for c in cset.constraints), default=0) + 1
    if kind == "centre of mass":
        c = Constraint(
            name=unique_name(cset, name or "centre of mass"),
            effector="centre_of_mass",
            priority=priority,
            recruit="root",
            constrain="line",
            direction=vec3(up),
        )
    else:
        c = Constraint(
            name=unique_name(cset, name or f"{effector} {kind}"),
            effector=effector,
            priority=priority,
            recruit=recruit,
            constrain=kind,  # type: ignore[arg-type]
            direction=vec3(aim_axis) if kind == "aim" else None,
        )
    return replace(cset, constraints=(*cset.constraints, c)), len(cset.constraints)


def change_kind_edit(
    cset: ConstraintSet,
    index: int,
    kind: str,
    *,
    joint: str,
    aim_axis: Vec3 = (0.0, 0.0, 1.0),
    up: Vec3 = (0.0, 1.0, 0.0),
) -> ConstraintSet:
    """Make constraint `index` a constraint of `kind`, keeping its name, priority and timing.

    Goals that the new kind cannot take are dropped (an orientation constraint takes
    orientation and turn goals; an aim only position goals; a point or the centre of mass
    position and offset goals); `joint` is the effector when leaving the centre of mass."""
    c = cset.constraints[index]
    if constraint_kind(c) == kind:
        return cset
    allowed = {
        "point": ("position", "offset"),
        "centre of mass": ("position", "offset"),
        "aim": ("position",),
        "orientation": ("orientation", "turn"),
    }[kind]
    goals = tuple(g for g in c.goals if g.kind in allowed)
    effector = c.effector if not c.is_centre_of_mass else joint
    changes: dict[str, object] = {"goals": goals, "offset": (0.0, 0.0, 0.0)}
    if kind == "centre of mass":
        changes.update(effector="centre_of_mass", recruit="root", constrain="line")
        changes["direction"] = vec3(up)
    else:
        changes.update(effector=effector)
        if c.is_centre_of_mass and c.recruit == "root":
            changes["recruit"] = "root"
        if kind == "point":
            changes.update(constrain="point", direction=None, offset=c.offset)
        elif kind == "orientation":
            changes.update(constrain="orientation", direction=None)
        else:
            changes.update(constrain="aim", direction=vec3(aim_axis))
    return _with_constraint(cset, index, replace(c, **changes))
