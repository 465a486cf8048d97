"""Constraint-set files, versions 1 and 2: parse, validate, build the model, dump
(constraint-set-v1.md, constraint-set-v2.md).

Validation runs in two passes, both before anything is solved:

1. the JSON Schema `resources/constraint-set-v2.schema.json` (types, required fields, enums,
   array lengths; it reads versions 1 and 2), preceded by a check of `format` and `version` so
   that a foreign or newer file is refused with that reason first (`solver.sets.schema`);
2. what a schema cannot say (`check_version`, `check_constraint_set`, `solver.sets.checks`): a
   field of version 2 in a `"version": 1` file, timing order, unique constraint names, min <=
   max in joint limits, non-zero normals, directions and aim axes, unit quaternions, the goal
   kinds of each constraint kind, positive masses, finite numbers.

The text itself is parsed strictly by `solver.sets.strict_json` (no NaN, no repeated keys, no
lone surrogates, numbers bounded before conversion) within the limits of `solver.limits` (file
size, nesting depth, array and object sizes, string length; docs/limits.md), all checked in
time linear in the file's size before the schema pass.
Joint names are checked against a clip later, by `solver.sets.binding`. Every refusal is one
`ConstraintSetError` naming the file, the JSON path (``constraints[2].goals[0].timing``) and the
first problem found in document order.

Round trip: fields the format does not know are kept in the `extra` mapping of the set, the
constraint or the goal they appear in and written back after the known fields, so load -> dump
keeps every field and value (defaults are written explicitly; integers given where numbers are
expected come back as the same value written as floats), and dump -> load -> dump is a fixed
point. The version written is 1 when the set uses no field of version 2 (`required_version`),
else 2, so tools that read only version 1 keep reading what they can.
"""

from __future__ import annotations

import copy
import difflib
import json
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import replace
from typing import Any

from solver import limits
from solver.errors import ConstraintSetError
from solver.files.atomic import atomic_write_text
from solver.files.bvh_reader import read_limited
from solver.sets.checks import (
    CONSTRAINT_FIELDS,
    GOAL_FIELDS,
    ROTATION_CHANNELS,
    SET_FIELDS,
    UNITS,
    check_constraint_set,
    check_version,
    goal_value_field,
    required_version,
)
from solver.sets.model import Constraint, ConstraintSet, Goal
from solver.sets.schema import (
    FORMAT,
    SCHEMA_RESOURCE,
    VERSION,
    VERSIONS,
    schema,
    schema_check,
)
from solver.sets.strict_json import (
    TOO_DEEP,
    JsonPath,
    check_tree,
    json_path,
    line_and_column,
    loads,
    parse_json,
)

__all__ = [
    "FORMAT",
    "ROTATION_CHANNELS",
    "SCHEMA_RESOURCE",
    "UNITS",
    "VERSION",
    "VERSIONS",
    "JsonPath",
    "check_constraint_set",
    "constraint_set_from_dict",
    "constraint_set_to_dict",
    "dump_constraint_set",
    "json_path",
    "load_constraint_set",
    "misspelt_fields",
    "parse_constraint_set",
    "parse_json",
    "read_constraint_set_text",
    "required_version",
    "save_constraint_set",
    "schema",
    "unknown_fields",
    "validate_document",
]


# ----------------------------------------------------------------------------- reading
def parse_constraint_set(text: str, path: str | None = None) -> ConstraintSet:
    """Parse and validate the JSON text of a constraint set (`path` names it in errors)."""
    try:
        return constraint_set_from_dict(loads(text, path), path)
    except RecursionError:  # the checks walk the document recursively
        raise ConstraintSetError(TOO_DEEP, path) from None


def load_constraint_set(path: str | os.PathLike[str]) -> ConstraintSet:
    """Read, validate and return the constraint set in file `path` (UTF-8, BOM tolerated)."""
    return parse_constraint_set(read_constraint_set_text(path), str(path))


def read_constraint_set_text(path: str | os.PathLike[str]) -> str:
    """The text of the constraint-set file `path` (UTF-8, a BOM dropped), refused as
    `load_constraint_set` refuses it when it cannot be read, is too large or is not UTF-8."""
    name = str(path)
    try:
        data = read_limited(path, limits.MAX_JSON_BYTES)
    except OSError as exc:
        raise ConstraintSetError(f"cannot read the file: {exc.strerror or exc}", name) from None
    if data is None:
        raise ConstraintSetError(
            f"file too large: over the limit of {limits.MAX_JSON_BYTES:,} bytes (16 MiB)", name
        )
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8-sig")  # UTF-8 up to the first bad byte
        line, column = line_and_column(before, len(before))
        raise ConstraintSetError(
            f"not UTF-8 text at line {line}, column {column} "
            f"(byte {exc.start}: {data[exc.start : exc.start + 1]!r})",
            name,
        ) from None
    return text


def validate_document(doc: Any, path: str | None = None) -> None:
    """Check a parsed JSON document against the schema, then the semantic rules.

    Raises `ConstraintSetError` for the first problem found; returns None if the document is a
    valid constraint set (joint names are not checked here: they need a clip).
    """
    constraint_set_from_dict(doc, path)


def constraint_set_from_dict(doc: Any, path: str | None = None) -> ConstraintSet:
    """A validated `ConstraintSet` from a parsed JSON document (`path` names it in errors)."""
    check_tree(doc, path)
    schema_check(doc, path)
    cset = _build(doc, path)
    check_version(cset, doc["version"], path)
    check_constraint_set(cset, path)
    return cset


# ----------------------------------------------------------------------------- document -> model
def _vec(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in values)


def _extra(obj: Mapping[str, Any], known: Sequence[str]) -> dict[str, Any]:
    return {k: copy.deepcopy(v) for k, v in obj.items() if k not in known}


def _goal_from_dict(d: Mapping[str, Any]) -> Goal:
    kind = d["kind"]
    return Goal(
        kind=kind,
        value=_vec(d[goal_value_field(kind)]),  # type: ignore[arg-type]
        timing=_vec(d["timing"]),  # type: ignore[arg-type]
        frame=d.get("frame", "world"),
        extra=_extra(d, GOAL_FIELDS),
    )


def _constraint_from_dict(d: Mapping[str, Any]) -> Constraint:
    recruit = d.get("recruit", "root")
    if isinstance(recruit, list):
        recruit = tuple(recruit)
    # An integer stays as written: the checks refuse 2.0 (the schema calls it an integer).
    constrain = d.get("constrain", "point")  # "point", "orientation" or {kind: direction}
    direction = None
    if isinstance(constrain, dict):
        ((constrain, direction),) = constrain.items()
        direction = _vec(direction)
    return Constraint(
        name=d["name"],
        effector=d["effector"],
        priority=d["priority"],
        offset=_vec(d.get("offset", (0.0, 0.0, 0.0))),  # type: ignore[arg-type]
        recruit=recruit,
        constrain=constrain,
        direction=direction,  # type: ignore[arg-type]
        hold_when_inactive=d.get("hold_when_inactive", True),
        goals=tuple(_goal_from_dict(g) for g in d.get("goals", ())),
        extra=_extra(d, CONSTRAINT_FIELDS),
    )


def _build(doc: Mapping[str, Any], path: str | None) -> ConstraintSet:
    limits = {
        joint: {ch: (float(lo), float(hi)) for ch, (lo, hi) in channels.items()}
        for joint, channels in doc.get("joint_limits", {}).items()
    }
    masses = doc.get("masses")
    return ConstraintSet(
        constraints=tuple(_constraint_from_dict(c) for c in doc["constraints"]),
        units=doc.get("units", "clip"),
        preserve_joint_angles=doc.get("preserve_joint_angles", True),
        joint_limits=limits,
        extra=_extra(doc, SET_FIELDS),
        source=path,
        masses=None if masses is None else {k: float(v) for k, v in masses.items()},
    )


def _unknown_keys(cset: ConstraintSet) -> Iterator[tuple[list[str | int], str, Sequence[str]]]:
    """(JSON path of the object, the key, the object's known fields) of every field this version
    does not know (kept in `extra`), in document order: the set's, then each constraint's
    followed by its goals'."""
    for key in cset.extra:
        yield [], key, SET_FIELDS
    for i, c in enumerate(cset.constraints):
        base: list[str | int] = ["constraints", i]
        for key in c.extra:
            yield base, key, CONSTRAINT_FIELDS
        for j, g in enumerate(c.goals):
            for key in g.extra:
                yield [*base, "goals", j], key, GOAL_FIELDS


def unknown_fields(cset: ConstraintSet) -> tuple[str, ...]:
    """JSON paths of the fields this version does not know (kept in `extra`), e.g. to warn about
    a misspelt optional field such as ``constraints[0].hold_when_inactve``."""
    return tuple(json_path([*where, key]) for where, key, _ in _unknown_keys(cset))


def misspelt_fields(cset: ConstraintSet) -> tuple[tuple[str, str], ...]:
    """(JSON path, the known field it looks like) for each unknown field that is probably a
    misspelt known one of the same object (``hold_when_inactve``): such a field is kept and
    ignored, so the setting the user meant silently takes its default."""
    out = []
    for where, key, known in _unknown_keys(cset):
        meant = _near_miss(key, known)
        if meant is not None:
            out.append((json_path([*where, key]), meant))
    return tuple(out)


def _near_miss(key: str, known: Sequence[str]) -> str | None:
    # 0.75: one or two letters wrong, missing or swapped in a field name of 5 to 20 letters.
    match = difflib.get_close_matches(key.lower(), known, n=1, cutoff=0.75)
    return match[0] if match else None


# ----------------------------------------------------------------------------- model -> document
def _floats(values: Iterable[float]) -> list[float]:
    return [float(x) for x in values]


# Timings are written rounded to the microsecond: a time computed from frames and drags
# (2.8534840000000004) is saved as 2.853484. Rounding keeps their order (it never decreases).
TIMING_DECIMALS = 6


def _seconds(values: Iterable[float]) -> list[float]:
    return [round(float(x), TIMING_DECIMALS) + 0.0 for x in values]  # + 0.0: no "-0.0"


def round_timings(cset: ConstraintSet) -> ConstraintSet:
    """`cset` as saving and reading it back gives it: goal timings to the microsecond."""
    return replace(
        cset,
        constraints=tuple(
            replace(
                c,
                goals=tuple(replace(g, timing=tuple(_seconds(g.timing))) for g in c.goals),
            )
            for c in cset.constraints
        ),
    )


def _with_extra(known: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """`known` followed by a deep copy of the unknown fields kept from the input."""
    known.update(copy.deepcopy(dict(extra)))
    return known


def _goal_to_dict(g: Goal) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": g.kind}
    d[goal_value_field(g.kind)] = _floats(g.value)
    d["frame"] = g.frame
    d["timing"] = _seconds(g.timing)
    return _with_extra(d, g.extra)


def _constraint_to_dict(c: Constraint) -> dict[str, Any]:
    recruit: Any = list(c.recruit) if isinstance(c.recruit, tuple) else c.recruit
    constrain: Any = c.constrain
    if c.constrain not in ("point", "orientation"):
        constrain = {c.constrain: _floats(c.direction or ())}
    d: dict[str, Any] = {
        "name": c.name,
        "effector": c.effector,
        "offset": _floats(c.offset),
        "priority": c.priority,
        "recruit": recruit,
        "constrain": constrain,
        "hold_when_inactive": c.hold_when_inactive,
        "goals": [_goal_to_dict(g) for g in c.goals],
    }
    return _with_extra(d, c.extra)


def constraint_set_to_dict(cset: ConstraintSet) -> dict[str, Any]:
    """The JSON document of `cset`: known fields in the spec's order (defaults written), then
    the unknown fields kept from the input, in their original order. `"version"` is 1 when no
    field of version 2 is used, else 2 (`required_version`)."""
    d: dict[str, Any] = {
        "format": FORMAT,
        "version": required_version(cset),
        "units": cset.units,
        "preserve_joint_angles": cset.preserve_joint_angles,
        "joint_limits": {
            joint: {ch: [float(lo), float(hi)] for ch, (lo, hi) in channels.items()}
            for joint, channels in cset.joint_limits.items()
        },
    }
    if cset.masses is not None:
        d["masses"] = {joint: float(m) for joint, m in cset.masses.items()}
    d["constraints"] = [_constraint_to_dict(c) for c in cset.constraints]
    return _with_extra(d, cset.extra)


# ----------------------------------------------------------------------------- writing
def _format(value: Any, indent: int) -> str:
    """Pretty JSON with 2-space indentation; short arrays of scalars stay on one line."""
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [
            f"{inner}{json.dumps(str(k), ensure_ascii=False)}: {_format(v, indent + 2)}"
            for k, v in value.items()
        ]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list | tuple):
        if not value:
            return "[]"
        if all(not isinstance(v, dict | list | tuple) for v in value):
            flat = "[" + ", ".join(_format(v, 0) for v in value) + "]"
            if len(flat) + indent <= 100:
                return flat
        return "[\n" + ",\n".join(inner + _format(v, indent + 2) for v in value) + "\n" + pad + "]"
    return json.dumps(value, ensure_ascii=False, allow_nan=False)


def dump_constraint_set(cset: ConstraintSet) -> str:
    """The file text of `cset` (validated first): pretty JSON, 2-space indent, final newline.

    Never a text that reading would refuse: a set whose pretty text would exceed the file-size
    limit (`limits.MAX_JSON_BYTES`; pretty printing can double a compact file) is written
    compactly, one line; if even that is over the limit, `ConstraintSetError`."""
    doc = constraint_set_to_dict(cset)
    constraint_set_from_dict(doc, cset.source)  # never write a file we would refuse to read
    text = _format(doc, 0) + "\n"
    if len(text.encode("utf-8")) <= limits.MAX_JSON_BYTES:
        return text
    text = json.dumps(doc, ensure_ascii=False, allow_nan=False, separators=(",", ":")) + "\n"
    size = len(text.encode("utf-8"))
    if size > limits.MAX_JSON_BYTES:
        raise ConstraintSetError(
            f"too large to write: {size:,} bytes even as compact JSON, over the limit of "
            f"{limits.MAX_JSON_BYTES:,} bytes (16 MiB) that reading takes",
            cset.source,
        )
    return text


def save_constraint_set(cset: ConstraintSet, path: str | os.PathLike[str]) -> None:
    """Write `cset` to `path` atomically (an existing file is replaced only by a complete one)."""
    atomic_write_text(path, dump_constraint_set(cset))
