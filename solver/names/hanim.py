"""H-Anim (ISO/IEC 19774) names for the joints of BVH skeletons.

Every joint that has an H-Anim counterpart gets its 2.0 name (``l_radiocarpal``, ``l_talocrural``
...); 1.1 names (``l_wrist``, ``l_ankle``, ``HumanoidRoot``...) are accepted everywhere and
resolve to the same joint. Names and sources: `solver.names.tables`.

How a skeleton is mapped
------------------------
1. Each name is normalised: a namespace (``mixamorig:``, ``mixamorig1:``, anything up to the last
   colon) and the prefixes ``mixamorig_``, ``Character1_``, ``Bip01 `` and ``hanim_`` are
   stripped, then case and separators (space, ``_``, ``:``, ``.``, ``-``) are dropped.
2. The naming family is detected from the whole set of names (`detect_family`), because the same
   word means different joints in different families: ``LeftShoulder`` is the clavicle in
   CMU / Mixamo / LaFAN1 and the shoulder in Biovision, where ``LeftCollar`` is the clavicle.
3. A joint already named with an H-Anim joint name (1.1 or 2.0, any case) keeps it (2.0 form).
4. The other joints are looked up in the family's table. Spine and neck joints are named from
   their count: see `solver.names.tables.SPINE_NAMES` (lowest spine joint vl5, the chest joint
   that carries the clavicles vt10, lumbar names in between) and `NECK_NAMES` (one neck joint is
   vc4; two are vc7, vc4). The pelvis (``Hips``, ``hip``, ``Bip01``) is ``humanoid_root``; a
   floor-level trajectory joint above it (Bandai-Namco ``joint_Root``) has no counterpart.
5. A joint whose counterpart is unclear (CMU ``LHipJoint``, ``LFingers``, finger-tip and ``*End``
   helpers, twist bones) maps to None. Each H-Anim name goes to at most one joint (the first).
6. With no family recognised, only names that every family agrees on are mapped.
"""

from __future__ import annotations

import difflib
import functools
import re
from collections.abc import Sequence

from solver.errors import InputError
from solver.names.tables import (
    FAMILY_TABLES,
    HANIM_1_1_TO_2_0,
    HANIM_2_0_NAMES,
    NECK_NAMES,
    SPINE_NAMES,
    Chain,
    Value,
)

__all__ = [
    "HANIM_1_1_TO_2_0",
    "HANIM_2_0_NAMES",
    "UnknownJointNameError",
    "canonical_hanim",
    "closest_names",
    "detect_family",
    "hanim_names",
    "joints_listed",
    "normalize_name",
    "resolve_joint",
]

# A family is recognised when its table explains at least this many names of the skeleton.
_MIN_FAMILY_MATCHES = 3

_NAMESPACE = re.compile(r"^.*:")
_PREFIX = re.compile(r"^(?:mixamorig\d*_|character\d*_|hanim_|bip\d+(?=[\s_.]|$)[\s_.]*)", re.I)
_BIPED = re.compile(r"^bip\d+(?:[\s_.]|$)", re.I)
_MIXAMO = re.compile(r"^mixamorig\d*[:_]", re.I)
_SEPARATORS = re.compile(r"[\s_:.\-]+")

_CANONICAL: dict[str, str] = {n: n for n in HANIM_2_0_NAMES} | HANIM_1_1_TO_2_0
_CANONICAL_LOWER: dict[str, str] = {k.lower(): v for k, v in _CANONICAL.items()}


class UnknownJointNameError(InputError, KeyError):
    """A joint name that is neither the clip's own nor an H-Anim name mapped in this skeleton.

    `name` is the name asked for; `suggestions` the closest valid names, best first (at most 3).
    """

    def __init__(self, name: str, suggestions: Sequence[str] = ()):
        self.name = name
        self.suggestions = tuple(suggestions)
        message = f"unknown joint {name!r}"
        if self.suggestions:
            message += f" (did you mean {', '.join(repr(s) for s in self.suggestions)}?)"
        super().__init__(message)


# An unknown name with no close one lists this many of the clip's joints.
_JOINTS_LISTED = 8


def joints_listed(names: Sequence[str], clip_source: str | None = None) -> str:
    """The clip's joint `names` for the message of an unknown name that none is alike (a set's
    joint, `--feet`): all of a short skeleton's, a long one's first few, and the command that
    lists them all with their H-Anim names."""
    shown = ", ".join(repr(n) for n in names[:_JOINTS_LISTED])
    n = len(names)
    listed = f"{n} joints: {shown}" if n <= _JOINTS_LISTED else f"{n} joints begin {shown}, ..."
    command = f"defmove info {clip_source}" if clip_source else "defmove info CLIP"
    return f"the clip's {listed} (`{command}` lists them with their H-Anim names)"


def canonical_hanim(name: str) -> str | None:
    """The 2.0 name of an H-Anim 1.1 or 2.0 joint name (exact, or differing only in case)."""
    return _CANONICAL.get(name) or _CANONICAL_LOWER.get(name.lower())


def _strip_prefix(name: str) -> str:
    """`name` without namespace and known rig prefixes (a bare Biped root becomes "Bip01")."""
    stripped = _PREFIX.sub("", _NAMESPACE.sub("", name.strip()), count=1)
    if stripped:
        return stripped
    # Only a prefix: the Biped root ("Bip01", "Bip001") is one joint whatever its number.
    return "Bip01" if _BIPED.match(name.strip()) else name.strip()


def normalize_name(name: str) -> str:
    """Lookup key of a joint name: prefixes stripped, lower case, no separators.

    ``"mixamorig1:LeftHand"``, ``"Bip01 L Hand"``, ``"Hand_L"`` give ``"lefthand"``, ``"lhand"``,
    ``"handl"``.
    """
    return _SEPARATORS.sub("", _strip_prefix(name)).lower()


def _meaning(value: Value) -> str | None:
    """What a table entry says about a joint (spine and neck joints compare by chain only)."""
    return value.kind if isinstance(value, Chain) else value


def _table(names: Sequence[str]) -> tuple[str, dict[str, Value]]:
    """(public family name, table) for a skeleton's names; ("unknown", shared table) if none.

    The family whose table explains most names wins; families tied at the top must explain the
    same names and agree on each, else the names cannot tell them apart and the family is unknown
    (``Hips, LeftShoulder, Head`` could be Biovision or Mixamo).
    """
    if sum(canonical_hanim(_strip_prefix(n)) is not None for n in names) >= max(
        _MIN_FAMILY_MATCHES, (len(names) + 1) // 2
    ):
        return "hanim", {}
    keys = {normalize_name(n) for n in names}
    scored: list[tuple[int, str, dict[str, Value]]] = []
    for family, _table_id, table in FAMILY_TABLES:
        score = len(keys & table.keys())
        # A rig prefix is the strongest evidence there is; it outweighs any count of words.
        if family == "biped" and any(_BIPED.match(n.strip()) for n in names):
            score += len(names)
        if family == "mixamo" and any(_MIXAMO.match(n.strip()) for n in names):
            score += len(names)
        scored.append((score, family, table))
    top = max(score for score, _f, _t in scored)
    if top < _MIN_FAMILY_MATCHES:
        return "unknown", _SHARED
    tied = [(family, table) for score, family, table in scored if score == top]
    family, table = tied[0]
    explained = keys & table.keys()
    for _other, other_table in tied[1:]:
        if explained != keys & other_table.keys() or any(
            _meaning(table[k]) != _meaning(other_table[k]) for k in explained
        ):
            return "unknown", _SHARED
    return family, table


def _shared_table() -> dict[str, Value]:
    """Names that at least two families use and that all families using them map alike."""
    seen: dict[str, list[Value]] = {}
    for _family, _table_id, table in FAMILY_TABLES:
        for key, value in table.items():
            seen.setdefault(key, []).append(value)
    shared: dict[str, Value] = {}
    for key, values in seen.items():
        if len(values) < 2:
            continue
        if len({_meaning(v) for v in values}) == 1:
            shared[key] = values[0]
    return shared


_SHARED: dict[str, Value] = _shared_table()


def detect_family(names: Sequence[str]) -> str:
    """The naming family of a skeleton from all its joint names.

    One of "hanim", "cmu", "mixamo", "lafan", "biovision", "bandai", "poser", "biped", "unknown".
    CMU covers both cgspeed releases (MotionBuilder names ``LeftUpLeg`` ... and 3ds-Max names
    ``LeftHip``, ``LeftCollar`` ...). Mixamo-style names without the ``mixamorig`` prefix (HumanIK,
    PyMO, AnimatedDrawings) report "mixamo".
    """
    return _table(names)[0]


def hanim_names(names: Sequence[str]) -> list[str | None]:
    """H-Anim 2.0 name of each joint of a skeleton, in order; None where there is no counterpart.

    `names` are the joints in file order (parents before children), so spine and neck joints of
    one chain come pelvis side first. No H-Anim name is given to two joints.
    """
    return list(_hanim_names(tuple(names)))


@functools.lru_cache(maxsize=64)  # resolve_joint asks again for every name of a constraint set
def _hanim_names(names: tuple[str, ...]) -> tuple[str | None, ...]:
    _family, table = _table(names)
    result: list[str | None] = [None] * len(names)
    taken: set[str] = set()

    def give(i: int, hanim: str | None) -> None:
        if hanim is not None and hanim not in taken:
            result[i] = hanim
            taken.add(hanim)

    for i, name in enumerate(names):  # own H-Anim names first: they are never a guess
        give(i, canonical_hanim(_strip_prefix(name)))
    chains: dict[str, list[tuple[int, int]]] = {"spine": [], "neck": []}
    for i, name in enumerate(names):
        if result[i] is not None:
            continue
        value = table.get(normalize_name(name))
        if isinstance(value, Chain):
            chains[value.kind].append((value.rank, i))
        else:
            give(i, value)
    for kind, by_count in (("spine", SPINE_NAMES), ("neck", NECK_NAMES)):
        members = [i for _rank, i in sorted(chains[kind])]
        if not members:
            continue
        longest = max(by_count)
        if len(members) > longest:  # extra joints get None; the top one keeps the top name
            members = members[: longest - 1] + members[-1:]
        for i, hanim in zip(members, by_count[len(members)], strict=True):
            give(i, hanim)
    return tuple(result)


def closest_names(name: str, candidates: Sequence[str], n: int = 3) -> list[str]:
    """Up to `n` candidates closest to `name`, best first (case and separators ignored).

    A candidate that contains the asked name, or is contained in it, ranks above one that only
    looks alike; candidates that are not similar at all are left out.
    """
    key = normalize_name(name) or name.lower()
    scored: list[tuple[float, int, str]] = []
    seen: set[str] = set()
    for order, candidate in enumerate(candidates):
        if candidate in seen:
            continue
        seen.add(candidate)
        other = normalize_name(candidate) or candidate.lower()
        ratio = difflib.SequenceMatcher(None, key, other).ratio()
        if key and other and (key in other or other in key):
            ratio = max(ratio, 0.8) + 0.1
        if ratio >= 0.5:
            scored.append((-ratio, order, candidate))
    return [c for _r, _o, c in sorted(scored)[:n]]


def resolve_joint(names: Sequence[str], name: str) -> int:
    """Index of joint `name` in a skeleton whose joints are `names` (file order).

    Accepted, in this order: the clip's own name exactly; a 1.1 or 2.0 H-Anim name mapped to one
    of its joints; the own name of exactly one joint up to prefixes, case and separators
    (``"LeftHand"`` for ``"mixamorig:LeftHand"``). Otherwise raises `UnknownJointNameError` with
    the closest own and H-Anim names (1.1 and 2.0) of this skeleton.
    """
    for i, own in enumerate(names):
        if own == name:
            return i
    mapped = hanim_names(names)
    hanim = canonical_hanim(name)
    if hanim is not None and hanim in mapped:
        return mapped.index(hanim)
    key = normalize_name(name)
    loose = [i for i, own in enumerate(names) if normalize_name(own) == key]
    if key and len(loose) == 1:
        return loose[0]
    old_names = {v: k for k, v in HANIM_1_1_TO_2_0.items() if k != v}
    candidates = list(names)
    for h in mapped:
        if h is not None:
            candidates.append(h)
            if h in old_names:
                candidates.append(old_names[h])
    raise UnknownJointNameError(name, closest_names(name, candidates))
