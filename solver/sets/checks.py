"""The rules of constraint-set v1 that a JSON Schema cannot express, checked on a built set.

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

# The fields v1 knows, in the spec's order; any other field is kept in `extra`.
SET_FIELDS = ("format", "version", "units", "preserve_joint_angles", "joint_limits", "constraints")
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
GOAL_FIELDS = ("kind", "target", "offset", "frame", "timing")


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
    if c.constrain == "point":
        if c.direction is not None:
            raise _error("a point constraint has no direction", path, [*base, "constrain"])
    elif c.constrain in ("plane", "line"):
        where = [*base, "constrain", c.constrain]
        if c.direction is None or len(c.direction) != 3:
            raise _error("needs three numbers", path, where)
        _finite(c.direction, path, where)
        if _vector_norm(c.direction) == 0:
            what = "plane normal" if c.constrain == "plane" else "line direction"
            raise _error(f"the {what} has zero length", path, where)
    else:
        raise _error(
            f'must be "point", {{"plane": normal}} or {{"line": direction}}, got {c.constrain!r}',
            path,
            [*base, "constrain"],
        )


def _check_goal(g: Goal, path: str | None, base: JsonPath) -> None:
    if g.kind not in ("position", "offset"):
        raise _error(
            f"unknown goal kind {g.kind!r}: must be 'position' or 'offset'", path, [*base, "kind"]
        )
    length_unit = "lengths (the set's unit)"
    _in_range(g.value, length_unit, path, [*base, "target" if g.kind == "position" else "offset"])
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
    _check_recruit(c.recruit, path, [*base, "recruit"])
    _in_range(c.offset, "lengths (the set's unit)", path, [*base, "offset"])
    _check_constrain(c, path, base)
    _check_extra(c.extra, CONSTRAINT_FIELDS, path, base)
    for j, g in enumerate(c.goals):
        _check_goal(g, path, [*base, "goals", j])


def check_constraint_set(cset: ConstraintSet, path: str | None = None) -> None:
    """The rules a JSON Schema cannot express, on a built set (also one made in code).

    Timing order t0 <= t1 <= t2 <= t3, unique constraint names, priority a JSON integer >= 1,
    recruit N a JSON integer >= 0 (both at most 2^53), non-zero plane normals / line directions,
    min <= max in joint limits, finite numbers, times, degrees and lengths within ±1e9, joint
    names and recruit lists within their limits (docs/limits.md). Raises `ConstraintSetError` at
    the JSON path of the first problem.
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
