"""First-edit defaults (issue 8, item 3): a new constraint recruits its limb, a clip with no
set is offered "hold both feet", and a goal framed in its own effector's chain is flagged.

`FirstEditActions` is the window's `EditActions` with those defaults; everything stays one
command on the undo stack. Qt-free.
"""

from __future__ import annotations

from defmove_gui import commands as cmd
from defmove_gui.actions import EditActions
from defmove_gui.document import Document, Selection
from solver.names.hanim import resolve_joint
from solver.names.limbs import ankles, limb_recruit
from solver.sets.model import ConstraintSet

HOLD_FEET_LABEL = "Hold both feet"


class FirstEditActions(EditActions):
    """`EditActions` whose new constraints recruit their limb, with `hold_both_feet`."""

    def add_constraint(self, joint: int) -> int:
        """A point constraint on `joint` (one level below the others) recruiting its limb:
        an arm up to the clavicle, a leg up to the hip, spine and head up to the root."""
        skel = self.doc.clip.skeleton  # type: ignore[union-attr]
        name = skel.names[joint]
        limb = limb_recruit(skel, joint)
        after, k = cmd.add_constraint_edit(self.doc.cset, name, recruit=limb.recruit)
        self._commit(
            f"Add constraint on {name}",
            after,
            selection=Selection(joint=joint, constraint=k, goal=-1),
        )
        return k

    def can_hold_feet(self) -> bool:
        """A clip with both ankles named and no constraint yet."""
        doc = self.doc
        return doc.clip is not None and not doc.cset.constraints and feet(doc) is not None

    def hold_both_feet(self) -> bool:
        """Both ankles keep their original paths (two constraints without goals, priority 1,
        each recruiting its leg up to the hip): one undo step. False when not offered."""
        pair = feet(self.doc) if self.can_hold_feet() else None
        if pair is None:
            return False
        self._commit(HOLD_FEET_LABEL, hold_feet_set(self.doc, *pair))
        return True


def feet(doc: Document) -> tuple[int, int] | None:
    return None if doc.clip is None else ankles(doc.clip.skeleton)


def hold_feet_set(doc: Document, left: int, right: int) -> ConstraintSet:
    """`doc`'s set with "hold left foot" and "hold right foot" added at priority 1."""
    skel = doc.clip.skeleton  # type: ignore[union-attr]
    cset = doc.cset
    for side, joint in (("left", left), ("right", right)):
        cset, _ = cmd.add_constraint_edit(
            cset,
            skel.names[joint],
            priority=1,
            recruit=limb_recruit(skel, joint).recruit,
            name=f"hold {side} foot",
        )
    return cset


def goals_framed_in_own_chain(doc: Document, k: int) -> list[tuple[int, str]]:
    """(goal index, frame joint name) of constraint k's goals whose frame is the effector or a
    joint it recruits: the goal then moves with the joints solving for it (the body spins, a
    known cause of pops)."""
    c = doc.constraint(k)
    if c is None or doc.bound is None or doc.clip is None:
        return []
    bc = doc.bound.constraints[k]
    moving = {bc.effector, *bc.recruit_joints}
    names = list(doc.clip.skeleton.names)
    out = []
    for g, goal in enumerate(c.goals):
        if goal.frame == "world":
            continue
        try:
            j = resolve_joint(names, goal.frame)
        except (KeyError, ValueError):
            continue
        if j in moving:
            out.append((g, names[j]))
    return out
