"""Segment masses of a BVH skeleton, for the centre of mass (constraint-set-v2.md, docs/masses.md).

Segments. Every joint with a child (or an End Site) carries one segment, from the joint's origin
to the mean of its children's origins (the mean of its End Sites for a leaf), in the joint's own
frame. A child's origin is its OFFSET; where the child has position channels (Bandai-Namco,
LaFAN1 "Geno": they replace the OFFSET) the median of their values over the clip. A leaf without
End Site has a segment of zero length.

Default masses: the de Leva (1996) table (`DE_LEVA_1996`), the mean of its female and male
values, matched through the H-Anim names (`solver.names.hanim`). Each joint belongs to the table
segment of its own H-Anim name, or, with no name of its own (CMU ``LHipJoint``, ``LFingers``,
finger ``*End`` helpers), to that of its nearest named ancestor; a joint with no named ancestor
(Bandai-Namco's floor-level ``joint_Root``) carries no mass. A table segment split over several
BVH joints (a spine of three joints and the clavicles, a hand with fingers) shares its mass in
proportion to their bone lengths (equally where all have zero length), and on each bone its
centre sits at the table's fraction of that bone's length from the proximal end. A missing hand
or foot gives its mass to the forearm or shank above it. A skeleton whose H-Anim mapping lacks the
pelvis, the head (or neck), a shoulder, elbow, hip or knee cannot be matched to the table: its
masses are in proportion to bone length, each at its segment's midpoint, and the `warning` says so.

Override (`override_segments`, the set's `masses`): only the listed joints carry mass, each at the
midpoint of its segment.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from solver.names.hanim import hanim_names
from solver.skeleton import Skeleton

# de Leva P. (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
# J. Biomech. 29(9):1223-1230, Table 4 (female and male adults). Per segment: the endpoints its
# length runs between (origin -> other end), the mass in % of body mass (female, male), and the
# centre of mass in % of the segment's length from the ORIGIN endpoint (female, male).
# Endpoints (de Leva's codes): VERT vertex (top of the head), CERV cervicale (C7), MIDH mid-point
# of the hip joint centres, SJC/EJC/WJC/HJC/KJC/AJC shoulder/elbow/wrist/hip/knee/ankle joint
# centres, MET3 third metacarpale, HEEL heel, TTIP tip of the longest toe. Where Table 4 gives
# several definitions of a segment, the one whose endpoints BVH joints sit nearest is used: the
# head VERT-CERV (head and neck), the trunk CERV-MIDH, the shank KJC-AJC.
DE_LEVA_1996: dict[str, tuple[str, str, float, float, float, float]] = {
    "head": ("VERT", "CERV", 6.68, 6.94, 48.41, 50.02),
    "trunk": ("CERV", "MIDH", 42.57, 43.46, 49.64, 51.38),
    "upper_arm": ("SJC", "EJC", 2.55, 2.71, 57.54, 57.72),
    "forearm": ("EJC", "WJC", 1.38, 1.62, 45.59, 45.74),
    "hand": ("WJC", "MET3", 0.56, 0.61, 74.74, 79.00),
    "thigh": ("HJC", "KJC", 14.78, 14.16, 36.12, 40.95),
    "shank": ("KJC", "AJC", 4.81, 4.33, 43.52, 43.95),
    "foot": ("HEEL", "TTIP", 1.29, 1.37, 40.14, 44.15),
}
# Segments whose table origin is their DISTAL end in a BVH chain (the head is measured from the
# vertex, the trunk from C7; BVH bones run from the pelvis up): their fraction is 1 - table's.
_FROM_DISTAL = frozenset(("head", "trunk"))
_UNSIDED = frozenset(("head", "trunk"))
# Limb segments taken by the nearest segment above them when the skeleton lacks them.
_MERGE_INTO = {"hand": "forearm", "foot": "shank"}
# Table segments the H-Anim mapping must provide for the table to be used (in the order the
# message names the missing ones), each with the H-Anim joint that message names.
_REQUIRED_JOINTS = {
    "trunk": "humanoid_root",
    "head": "skullbase",
    "upper_arm": "shoulder",
    "forearm": "elbow",
    "thigh": "hip",
    "shank": "knee",
}

TABLE_NAME = "de Leva (1996), mean of female and male"


def table_fractions() -> dict[str, tuple[float, float]]:
    """Per table segment (one side for limbs): (mass fraction of the body, centre of mass as a
    fraction of the BVH bone from its proximal end), the mean of de Leva's female and male."""
    out = {}
    for name, (_o, _e, mass_f, mass_m, cm_f, cm_m) in DE_LEVA_1996.items():
        cm = (cm_f + cm_m) / 200.0
        out[name] = ((mass_f + mass_m) / 200.0, 1.0 - cm if name in _FROM_DISTAL else cm)
    return out


def table_segment(hanim: str | None) -> tuple[str, str] | None:
    """(table segment, side "l"/"r"/"") of an H-Anim 2.0 joint name, None for no name."""
    if hanim is None:
        return None
    if hanim[:2] in ("l_", "r_"):
        side, joint = hanim[0], hanim[2:]
        if joint in ("sternoclavicular", "acromioclavicular"):
            return "trunk", ""
        if joint == "shoulder":
            return "upper_arm", side
        if joint == "elbow":
            return "forearm", side
        if joint == "hip":
            return "thigh", side
        if joint == "knee":
            return "shank", side
        if joint.startswith("eye"):
            return "head", ""
        if joint.startswith(("radiocarpal", "midcarpal", "carpometacarpal", "metacarpo", "carpal")):
            return "hand", side
        return "foot", side  # talocrural and every joint of the foot
    if hanim.startswith("vc") or hanim in ("skullbase", "temporomandibular"):
        return "head", ""
    return "trunk", ""  # humanoid_root, sacroiliac, vl*, vt*


@dataclass(frozen=True, eq=False)
class Segments:
    """Mass points of a skeleton: `joints` (S,) carrying joint indices, `points` (S, 3) each
    point in its joint's local frame (clip units), `weights` (S,) > 0 summing to 1. `source` is
    "table", "bone length" or "masses"; `warning` a sentence for the user, or None."""

    joints: tuple[int, ...]
    points: np.ndarray
    weights: np.ndarray
    source: str
    warning: str | None = None


def child_translations(skel: Skeleton, channels: np.ndarray | None = None) -> np.ndarray:
    """(J, 3) each joint's origin in its parent's frame: its OFFSET, with the components that
    position channels replace taken as their median over the clip (`channels` (F, C))."""
    out = np.array(skel.offsets, dtype=float)
    if channels is None or len(channels) == 0:
        return out
    for j in range(skel.n_joints):
        if skel.parents[j] < 0:
            continue  # a root's translation does not shape any segment
        for axis, column in enumerate(skel.position_columns[j]):
            if column >= 0:
                out[j, axis] = float(np.median(channels[:, column]))
    return out


def segment_ends(skel: Skeleton, local: np.ndarray) -> np.ndarray:
    """(J, 3) the far end of each joint's segment in its own frame: the mean of its children's
    origins, the mean of its End Sites for a leaf, its origin (zero) for a bare leaf."""
    n = skel.n_joints
    total = np.zeros((n, 3))
    count = np.zeros(n)
    for j in range(n):
        p = int(skel.parents[j])
        if p >= 0:
            total[p] += local[j]
            count[p] += 1
    ends = np.zeros((n, 3))
    for j in range(n):
        if count[j]:
            ends[j] = total[j] / count[j]
        elif skel.joints[j].end_sites:
            ends[j] = np.mean(np.asarray(skel.joints[j].end_sites, dtype=float), axis=0)
    return ends


def _lengths(ends: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", ends, ends))


def _kept(joints: Sequence[int], points: np.ndarray, mass: np.ndarray, source: str, warning=None):
    """Segments of the joints with a positive mass, weights normalised."""
    mass = np.asarray(mass, dtype=float)
    keep = [k for k in range(len(joints)) if mass[k] > 0]
    weights = mass[keep] / mass[keep].sum()
    out_points = np.asarray(points, dtype=float)[keep].reshape(-1, 3)
    for a in (weights, out_points):
        a.setflags(write=False)
    return Segments(tuple(int(joints[k]) for k in keep), out_points, weights, source, warning)


def bone_length_segments(
    skel: Skeleton, channels: np.ndarray | None = None, warning: str | None = None
) -> Segments:
    """Masses in proportion to bone length, each at its segment's midpoint (every joint at its
    origin, equally, if the skeleton has no length at all)."""
    ends = segment_ends(skel, child_translations(skel, channels))
    lengths = _lengths(ends)
    if not lengths.sum() > 0:
        lengths = np.ones(skel.n_joints)
    return _kept(range(skel.n_joints), 0.5 * ends, lengths, "bone length", warning)


def override_segments(
    skel: Skeleton, masses: Mapping[int, float], channels: np.ndarray | None = None
) -> Segments:
    """The `masses` override: joint index -> positive mass, each at its segment's midpoint."""
    ends = segment_ends(skel, child_translations(skel, channels))
    joints = list(masses)
    return _kept(joints, 0.5 * ends[joints], [masses[j] for j in joints], "masses")


def default_segments(skel: Skeleton, channels: np.ndarray | None = None) -> Segments:
    """The de Leva table matched through H-Anim names; bone lengths (with a warning) where the
    skeleton cannot be matched (see the module docstring)."""
    hanim = hanim_names(skel.names)
    groups: list[tuple[str, str] | None] = []
    for j in range(skel.n_joints):
        own = table_segment(hanim[j])
        p = int(skel.parents[j])
        groups.append(own if own is not None else (groups[p] if p >= 0 else None))
    present = {g for g in groups if g is not None}
    missing = []
    for name, joint in _REQUIRED_JOINTS.items():
        sides = ("",) if name in _UNSIDED else ("l", "r")
        for side in sides:
            if (name, side) not in present:
                missing.append(f"{side}_{joint}" if side else joint)
    if missing:
        names = ", ".join(missing)
        return bone_length_segments(
            skel,
            channels,
            "the skeleton has no H-Anim joint for "
            f"{names}: the centre of mass cannot use the de Leva (1996) table, its masses are "
            'in proportion to bone length (give "masses" in the set to choose them)',
        )
    fractions = table_fractions()
    ends = segment_ends(skel, child_translations(skel, channels))
    lengths = _lengths(ends)
    group_mass = {}
    every = [(n, s) for n in DE_LEVA_1996 for s in (("",) if n in _UNSIDED else ("l", "r"))]
    for name, side in every:
        target = (name, side)
        while target not in present:  # a missing hand or foot: to the forearm or shank
            target = (_MERGE_INTO[target[0]], side)
        group_mass[target] = group_mass.get(target, 0.0) + fractions[name][0]
    members: dict[tuple[str, str], list[int]] = {}
    for j, g in enumerate(groups):
        if g is not None:
            members.setdefault(g, []).append(j)
    mass = np.zeros(skel.n_joints)
    points = np.zeros((skel.n_joints, 3))
    for g, joints in members.items():
        total = lengths[joints].sum()
        share = lengths[joints] / total if total > 0 else np.full(len(joints), 1 / len(joints))
        mass[joints] = group_mass[g] * share
        points[joints] = fractions[g[0]][1] * ends[joints]
    return _kept(range(skel.n_joints), points, mass, "table")
