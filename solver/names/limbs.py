"""Which joints a new constraint recruits by default: its limb, decided through H-Anim names.

A constraint on an arm joint (the clavicle's descendants: shoulder, elbow, wrist, fingers)
recruits the arm up to the clavicle (``l_sternoclavicular``; the shoulder where the rig has no
clavicle); one on a leg joint (knee, ankle, toes) the leg up to the hip (``l_hip``); one on the
spine, the neck or the head, or on a joint no H-Anim name places, recruits "up to the root" (the
editor's old default, the whole body). The recruit is given as the number of nearest ancestors
(`Constraint.recruit` as an integer), so it shows in the inspector and can be changed there.
"""

from __future__ import annotations

from dataclasses import dataclass

from solver.names.hanim import hanim_names
from solver.skeleton import Skeleton

ROOT = "root"


@dataclass(frozen=True)
class LimbRecruit:
    """`limb` "arm", "leg" or "body"; `recruit` the constraint's recruit value (N nearest
    ancestors, or "root"); `top` the index of the highest recruited joint (-1 for "root");
    `description` for the inspector ("the left arm up to LeftShoulder")."""

    limb: str
    recruit: str | int
    top: int
    description: str


# For each limb, the H-Anim joints (without the side prefix) it stops at, best first.
_STOPS = {"arm": ("sternoclavicular", "shoulder"), "leg": ("hip",)}


def limb_recruit(skeleton: Skeleton, joint: int) -> LimbRecruit:
    """The default recruit of a constraint on `joint` (see the module docstring)."""
    hanim = hanim_names(skeleton.names)
    chain = (joint, *skeleton.ancestors(joint))  # nearest first: the joint, then up to the root
    best: tuple[int, str, str] | None = None  # (index in chain, limb, side)
    for limb, stops in _STOPS.items():
        for stop in stops:  # the clavicle if the arm has one, else the shoulder
            found = next(
                (
                    (i, hanim[j][0])
                    for i, j in enumerate(chain)
                    if hanim[j] in (f"l_{stop}", f"r_{stop}")
                ),
                None,
            )
            if found is not None:
                if best is None or found[0] < best[0]:
                    best = (found[0], limb, found[1])
                break
    if best is None or best[0] == 0:
        # Spine, neck, head, the pelvis, an unnamed joint, or the limb's own top joint (whose
        # origin only the body above it moves): the whole chain up to the root.
        what = "the body" if best is None else f"the {_side(best[2])} {best[1]}'s top joint"
        return LimbRecruit("body", ROOT, -1, f"up to the root ({what})")
    i, limb, side = best
    top = chain[i]
    return LimbRecruit(
        limb, i, top, f"the {_side(side)} {limb} up to {skeleton.names[top]} ({i} joints)"
    )


def _side(letter: str) -> str:
    return "left" if letter == "l" else "right"


def ankles(skeleton: Skeleton) -> tuple[int, int] | None:
    """(left, right) ankle joints (H-Anim ``l_talocrural`` / ``r_talocrural``), if the clip has
    both."""
    hanim = hanim_names(skeleton.names)
    try:
        return hanim.index("l_talocrural"), hanim.index("r_talocrural")
    except ValueError:
        return None
