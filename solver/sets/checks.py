"""The rules of constraint sets (v1, and v2's orientation, aim and centre-of-mass constraints)
that a JSON Schema cannot express, checked on a built set.

These run on the model (`ConstraintSet`), not on the JSON document, so a set made in code is
held to the same rules as one read from a file. Joint names are not checked here: they need a
clip (`solver.sets.binding`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from solver import limits
from solver.errors import ConstraintSetError
from solver.sets.model import Constraint, ConstraintSet, Goal
from solver.sets.strict_json import JsonPath, json_path, short

UNITS = ("clip", "m", "cm", "mm", "in")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")

# The fields v1 and v2 know, in the spec's order; any other field is kept in `extra`.
SET_FIELDS = (
    "format",
    "version",
    "units",
    "preserve_joint_angles",
    "joint_limits",
    "masses",
    "constraints",
)
CONSTRAINT_FIELDS = (
    "name",
    "effector",
    "offset",
    "priority",
    "recruit",
    "constrain",
    "hold_when_inactive",
    "goals",
)
GOAL_FIELDS = ("kind", "target", "offset", "rotation", "frame", "timing")

GOAL_KINDS = ("position", "offset", "orientation", "turn")
ROTATION_GOALS = ("orientation", "turn")
# A quaternion's norm may differ from 1 by this much (it is then normalised); more is refused.
QUATERNION_NORM_TOLERANCE = 1e-3


def goal_value_field(kind: str) -> str:
    """The goal field holding a goal's value: "target", "offset" or "rotation"."""
    return {"position": "target", "offset": "offset"}.get(kind, "rotation")


def _error(message: str, path: str | None, parts: JsonPath) -> ConstraintSetError:
    return ConstraintSetError(message, path, json_path(parts))


def _finite(values: Sequence[float], path: str | None, parts: JsonPath) -> None:
    if not all(isinstance(x, int | float) and math.isfinite(x) for x in values):
        raise _error(f"must be finite numbers, got {short(list(values))}", path, parts)


def _in_range(values: Sequence[float], unit: str, path: str | None, parts: JsonPath) -> None:
    """Finite numbers within ±MAX_ABS_SET_NUMBER (seconds, degrees, the set's length unit)."""
    _finite(values, path, parts)
    bound = limits.MAX_ABS_SET_NUMBER
    for k, x in enumerate(values):
        if not -bound <= x <= bound:
            raise _error(f"{x:g} is out of range: {unit} lie within ±{bound:g}", path, [*parts, k])


def _check_integer(value: Any, least: int, what: str, path: str | None, parts: JsonPath) -> None:
    """A JSON integer (not 2.0 nor 1e300, which the schema calls integers) in [least, 2^53]."""
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        raise _error(
            f"{what} must be a JSON integer (no fraction or exponent), got {short(value)}",
            path,
            parts,
        )
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise _error(f"must be an integer >= {least}, got {short(value)}", path, parts)
    if value > limits.MAX_INTEGER_FIELD:
        raise _error(
            f"{what} {value:.3g} is out of range: at most 2^53 = {limits.MAX_INTEGER_FIELD:,}",
            path,
            parts,
        )


def _check_joint_name(name: Any, path: str | None, parts: JsonPath) -> None:
    if isinstance(name, str) and len(name) > limits.MAX_NAME_CHARS:
        raise _error(
            f"a joint name of {len(name):,} characters: the limit is {limits.MAX_NAME_CHARS:,}",
            path,
            parts,
        )


def _vector_norm(v: Sequence[float]) -> float:
    # Scaled so that tiny but non-zero vectors (1e-200) do not underflow to a zero norm.
    scale = max(abs(x) for x in v)
    return 0.0 if scale == 0 else scale * math.sqrt(sum((x / scale) ** 2 for x in v))


def _check_extra(
    extra: Mapping[str, Any], known: Sequence[str], path: str | None, parts: JsonPath
) -> None:
    for key in extra:
        if key in known:
            raise _error("a known field cannot be kept among the unknown ones", path, [*parts, key])


def _check_joint_limits(cset: ConstraintSet, path: str | None) -> None:
    for joint, channels in cset.joint_limits.items():
        _check_joint_name(joint, path, ["joint_limits", joint])
        for channel, limit in channels.items():
            parts = ["joint_limits", joint, channel]
            if channel not in ROTATION_CHANNELS:
                raise _error(
                    f"unknown rotation channel {channel!r}: must be one of "
                    f"{', '.join(map(repr, ROTATION_CHANNELS))}",
                    path,
                    parts,
                )
            _in_range(limit, "joint limits (degrees)", path, parts)
            lo, hi = limit
            if lo > hi:
                raise _error(f"min {lo:g} is greater than max {hi:g}", path, parts)


def _check_recruit(recruit: Any, path: str | None, parts: JsonPath) -> None:
    if isinstance(recruit, tuple):
        if len(recruit) > limits.MAX_RECRUIT_NAMES:
            raise _error(
                f"a recruit list of {len(recruit):,} joint names: the limit is "
                f"{limits.MAX_RECRUIT_NAMES:,}",
                path,
                parts,
            )
        for k, name in enumerate(recruit):
            _check_joint_name(name, path, [*parts, k])
        return
    if not isinstance(recruit, str):
        _check_integer(recruit, 0, "a number of ancestors", path, parts)
    elif recruit != "root":
        raise _error(
            f'must be "root", a number of ancestors or a list of joint names, got {recruit!r}',
            path,
            parts,
        )


def _check_constrain(c: Constraint, path: str | None, base: JsonPath) -> None:
    if c.constrain in ("point", "orientation"):
        if c.direction is not None:
            raise _error(f"a {c.constrain} constraint has no direction", path, [*base, "constrain"])
    elif c.constrain in ("plane", "line", "aim"):
        where = [*base, "constrain", c.constrain]
        if c.direction is None or len(c.direction) != 3:
            raise _error("needs three numbers", path, where)
        _finite(c.direction, path, where)
        if _vector_norm(c.direction) == 0:
            what = {"plane": "plane normal", "line": "line direction", "aim": "aim axis"}
            raise _error(f"the {what[c.constrain]} has zero length", path, where)
    else:
        raise _error(
            f'must be "point", {{"plane": normal}}, {{"line": direction}}, "orientation" or '
            f'{{"aim": axis}}, got {c.constrain!r}',
            path,
            [*base, "constrain"],
        )
    if c.is_centre_of_mass and c.constrain in ("orientation", "aim"):
        raise _error(
            f"the centre of mass is a point: it cannot take an {c.constrain} constraint "
            '(constrain it as "point", {"line": d} or {"plane": n})',
            path,
            [*base, "constrain"],
        )


def _check_rotation(value: Sequence[float], path: str | None, parts: JsonPath) -> None:
    if len(value) != 4:
        raise _error(
            f"a rotation is a quaternion of four numbers [x, y, z, w], got {short(list(value))}",
            path,
            parts,
        )
    _finite(value, path, parts)
    norm = _vector_norm(value)
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        raise _error(
            f"the rotation {short(list(value))} has norm {norm:.6g}: a rotation is a unit "
            f"quaternion [x, y, z, w] (its norm within {QUATERNION_NORM_TOLERANCE:g} of 1)",
            path,
            parts,
        )


def _check_goal_kind(c: Constraint, g: Goal, path: str | None, parts: JsonPath) -> None:
    """The goal kinds each kind of constraint takes (constraint-set-v2.md)."""
    if g.kind not in GOAL_KINDS:
        return  # _check_goal says it is unknown
    if c.constrain == "orientation":
        if g.kind not in ROTATION_GOALS:
            raise _error(
                f"a {g.kind} goal cannot drive an orientation constraint: its goals are "
                '"orientation" or "turn" goals (a rotation)',
                path,
                parts,
            )
        return
    what = "the centre of mass" if c.is_centre_of_mass else f"a {c.constrain} constraint"
    if g.kind in ROTATION_GOALS:
        takes = '"position" goals' if c.constrain == "aim" else '"position" or "offset" goals'
        raise _error(
            f'an {g.kind} goal needs "constrain": "orientation"; {what} takes {takes}',
            path,
            parts,
        )
    if c.constrain == "aim" and g.kind == "offset":
        raise _error(
            'an offset goal cannot drive an aim constraint: it takes "position" goals (the point '
            "to look at)",
            path,
            parts,
        )


def _check_goal(g: Goal, path: str | None, base: JsonPath) -> None:
    if g.kind not in GOAL_KINDS:
        raise _error(
            f"unknown goal kind {g.kind!r}: must be 'position', 'offset', 'orientation' or 'turn'",
            path,
            [*base, "kind"],
        )
    if g.kind in ROTATION_GOALS:
        _check_rotation(g.value, path, [*base, "rotation"])
    else:
        length_unit = "lengths (the set's unit)"
        _in_range(g.value, length_unit, path, [*base, goal_value_field(g.kind)])
    _in_range(g.timing, "times (seconds)", path, [*base, "timing"])
    if g.frame != "world":
        _check_joint_name(g.frame, path, [*base, "frame"])
    t = g.timing
    if len(t) != 4 or not t[0] <= t[1] <= t[2] <= t[3]:
        raise _error(
            f"timing must be [t0, t1, t2, t3] with t0 <= t1 <= t2 <= t3, got {short(list(t))}",
            path,
            [*base, "timing"],
        )
    _check_extra(g.extra, GOAL_FIELDS, path, base)


def _check_constraint(c: Constraint, path: str | None, base: JsonPath) -> None:
    _check_joint_name(c.effector, path, [*base, "effector"])
    _check_integer(c.priority, 1, "priority", path, [*base, "priority"])
    if c.is_centre_of_mass and not isinstance(c.recruit, str | tuple):
        raise _error(
            f'the centre of mass recruits "root" (every joint) or a list of joints, not a number '
            f"of ancestors (got {short(c.recruit)})",
            path,
            [*base, "recruit"],
        )
    _check_recruit(c.recruit, path, [*base, "recruit"])
    _in_range(c.offset, "lengths (the set's unit)", path, [*base, "offset"])
    if c.is_centre_of_mass and any(x != 0 for x in c.offset):
        raise _error(
            f"the centre of mass has no offset: it must be absent or zero, got "
            f"{short(list(c.offset))}",
            path,
            [*base, "offset"],
        )
    _check_constrain(c, path, base)
    _check_extra(c.extra, CONSTRAINT_FIELDS, path, base)
    first_frame: tuple[int, str] | None = None
    for j, g in enumerate(c.goals):
        _check_goal_kind(c, g, path, [*base, "goals", j, "kind"])
        _check_goal(g, path, [*base, "goals", j])
        if c.constrain == "orientation":
            # Our own rule (docs/goals-and-frames.md): the blend is defined in one frame.
            if first_frame is None:
                first_frame = (j, g.frame)
            elif g.frame != first_frame[1]:
                also = json_path([*base, "goals", first_frame[0], "frame"])
                raise _error(
                    f"the goals of one orientation constraint share one frame: this goal is in "
                    f"{g.frame!r}, {also} in {first_frame[1]!r}",
                    path,
                    [*base, "goals", j, "frame"],
                )


def _check_masses(masses: Mapping[str, Any], path: str | None) -> None:
    if not masses:
        raise _error(
            "names no joint: leave the field out for the default masses (de Leva 1996)",
            path,
            ["masses"],
        )
    bound = limits.MAX_ABS_SET_NUMBER
    for name, mass in masses.items():
        parts = ["masses", name]
        if name == "":
            raise _error("a joint name must not be empty", path, parts)
        _check_joint_name(name, path, parts)
        ok = isinstance(mass, int | float) and not isinstance(mass, bool) and math.isfinite(mass)
        if not ok or not 0 < mass <= bound:
            raise _error(
                f"a mass must be a positive finite number (at most {bound:g}), got {short(mass)}",
                path,
                parts,
            )


def v2_fields(cset: ConstraintSet) -> list[tuple[list[str | int], str]]:
    """The places (JSON path parts, what) where `cset` uses a field of version 2, in document
    order: the masses, a centre-of-mass effector, an orientation or aim constraint, an
    orientation or turn goal."""
    out: list[tuple[list[str | int], str]] = []
    if cset.masses is not None:
        out.append((["masses"], 'the "masses" field'))
    for i, c in enumerate(cset.constraints):
        base: list[str | int] = ["constraints", i]
        if c.is_centre_of_mass:
            out.append(([*base, "effector"], f"the centre-of-mass effector {c.effector!r}"))
        if c.constrain in ("orientation", "aim"):
            out.append(([*base, "constrain"], f"an {c.constrain} constraint"))
        for j, g in enumerate(c.goals):
            if g.kind in ROTATION_GOALS:
                out.append(([*base, "goals", j, "kind"], f"an {g.kind} goal"))
    return out


def required_version(cset: ConstraintSet) -> int:
    """The version a file of `cset` is written as: 1 unless a field of version 2 is used."""
    return 2 if v2_fields(cset) else 1


def check_version(cset: ConstraintSet, version: int, path: str | None = None) -> None:
    """Refuse a set declared `"version": 1` that uses a field of version 2 (the first one)."""
    if version >= 2:
        return
    found = v2_fields(cset)
    if found:
        parts, what = found[0]
        raise _error(f'{what} needs version 2 (this file says "version": {version})', path, parts)


def check_constraint_set(cset: ConstraintSet, path: str | None = None) -> None:
    """The rules a JSON Schema cannot express, on a built set (also one made in code).

    Timing order t0 <= t1 <= t2 <= t3, unique constraint names, priority a JSON integer >= 1,
    recruit N a JSON integer >= 0 (both at most 2^53), non-zero plane normals / line directions,
    min <= max in joint limits, finite numbers, times, degrees and lengths within ±1e9, joint
    names and recruit lists within their limits (docs/limits.md); v2: non-zero aim axes, unit
    quaternions (within 1e-3), the goal kinds each kind of constraint takes, one frame for the
    goals of an orientation constraint, a centre of mass without offset nor integer recruit,
    positive finite masses. Raises `ConstraintSetError` at the JSON path of the first problem.
    """
    path = path if path is not None else cset.source
    if cset.units not in UNITS:
        raise _error(
            f"unknown units {cset.units!r}: must be one of {', '.join(map(repr, UNITS))}",
            path,
            ["units"],
        )
    _check_extra(cset.extra, SET_FIELDS, path, [])
    if len(cset.constraints) > limits.MAX_CONSTRAINTS:
        raise _error(
            f"{len(cset.constraints):,} constraints: the limit is {limits.MAX_CONSTRAINTS:,}",
            path,
            ["constraints"],
        )
    _check_joint_limits(cset, path)
    if cset.masses is not None:
        _check_masses(cset.masses, path)
    first_with_name: dict[str, int] = {}
    for i, c in enumerate(cset.constraints):
        base: list[str | int] = ["constraints", i]
        if c.name in first_with_name:
            also = json_path(["constraints", first_with_name[c.name], "name"])
            raise _error(
                f"duplicate constraint name {c.name!r} (also {also})", path, [*base, "name"]
            )
        first_with_name[c.name] = i
        _check_constraint(c, path, base)
