"""Constraint-set v1 files: parse, validate, build the model, dump (constraint-set-v1.md).

Validation runs in two passes, both before anything is solved:

1. the JSON Schema `resources/constraint-set-v1.schema.json` (types, required fields, enums,
   array lengths), preceded by a check of `format` and `version` so that a foreign or newer file
   is refused with that reason first;
2. what a schema cannot say (`check_constraint_set`): timing order, unique constraint names,
   min <= max in joint limits, non-zero normals and directions, finite numbers.

Joint names are checked against a clip later, by `solver.binding`. Every refusal is one
`ConstraintSetError` naming the file, the JSON path (``constraints[2].goals[0].timing``) and the
first problem found in document order.

Round trip: fields the format does not know are kept in the `extra` mapping of the set, the
constraint or the goal they appear in and written back after the known fields, so load -> dump
keeps every field and value (defaults are written explicitly; integers given where numbers are
expected come back as the same value written as floats), and dump -> load -> dump is a fixed
point.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError

from defmove_resources import resource_path
from solver.constraint_model import Constraint, ConstraintSet, Goal
from solver.errors import ConstraintSetError
from solver.fileio import atomic_write_text

FORMAT = "defmove.constraints"
VERSION = 1
SCHEMA_RESOURCE = "constraint-set-v1.schema.json"
UNITS = ("clip", "m", "cm", "mm", "in")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")

_SET_KEYS = ("format", "version", "units", "preserve_joint_angles", "joint_limits", "constraints")
_CONSTRAINT_KEYS = (
    "name",
    "effector",
    "offset",
    "priority",
    "recruit",
    "constrain",
    "hold_when_inactive",
    "goals",
)
_GOAL_KEYS = ("kind", "target", "offset", "frame", "timing")

JsonPath = Sequence[str | int]


# ----------------------------------------------------------------------------- JSON paths
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def json_path(parts: Iterable[str | int]) -> str:
    """``("constraints", 2, "goals", 0, "timing")`` -> ``constraints[2].goals[0].timing``.

    Keys that are not identifiers (``"Bip01 L Hand"``, ``"mixamorig:Hips"``) are written as
    ``joint_limits["Bip01 L Hand"]``.
    """
    out = ""
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        elif _IDENTIFIER.match(part):
            out += f".{part}" if out else part
        else:
            out += f"[{json.dumps(part, ensure_ascii=False)}]"
    return out


def _short(value: Any, limit: int = 60) -> str:
    try:
        text = json.dumps(value, ensure_ascii=False)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ----------------------------------------------------------------------------- parsing
_TOO_DEEP = "invalid JSON: arrays and objects are nested too deeply"


class _RefusalError(Exception):
    """Raised inside json.loads hooks; turned into a ConstraintSetError by the caller."""


class _DuplicateKeys(dict):
    """An object whose source repeated a key (json.loads would silently keep the last one)."""

    duplicate: str = ""


def _object_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    duplicate = None
    for key, value in pairs:
        if key in out and duplicate is None:
            duplicate = key
        out[key] = value
    if duplicate is None:
        return out
    marked = _DuplicateKeys(out)
    marked.duplicate = duplicate
    return marked


def _reject_constant(name: str) -> float:
    raise _RefusalError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _RefusalError(f"the number {text} is too large")
    return value


def _find_duplicate(value: Any, parts: list[str | int]) -> tuple[list[str | int], str] | None:
    if isinstance(value, _DuplicateKeys):
        return [*parts, value.duplicate], value.duplicate
    if isinstance(value, dict):
        items: Iterable[tuple[str | int, Any]] = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        found = _find_duplicate(item, [*parts, key])
        if found:
            return found
    return None


def parse_json(text: str, path: str | None = None) -> Any:
    """Parse JSON text strictly: no NaN/Infinity, no overflowing numbers, no repeated keys."""
    try:
        doc = json.loads(
            text,
            object_pairs_hook=_object_pairs,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
        )
    except json.JSONDecodeError as exc:
        raise ConstraintSetError(
            f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", path
        ) from None
    except _RefusalError as exc:
        raise ConstraintSetError(f"invalid JSON: {exc}", path) from None
    except RecursionError:
        raise ConstraintSetError(_TOO_DEEP, path) from None
    dup = _find_duplicate(doc, [])
    if dup:
        parts, key = dup
        raise ConstraintSetError(
            f"field {key!r} appears twice in the same object", path, json_path(parts)
        )
    return doc


def parse_constraint_set(text: str, path: str | None = None) -> ConstraintSet:
    """Parse and validate the JSON text of a v1 constraint set (`path` names it in errors)."""
    try:
        return constraint_set_from_dict(parse_json(text, path), path)
    except RecursionError:  # the checks walk the document recursively
        raise ConstraintSetError(_TOO_DEEP, path) from None


def load_constraint_set(path: str | os.PathLike[str]) -> ConstraintSet:
    """Read, validate and return the constraint set in file `path` (UTF-8, BOM tolerated)."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConstraintSetError(f"cannot read the file: {exc.strerror or exc}", name) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConstraintSetError(
            f"not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r})", name
        ) from None
    return parse_constraint_set(text, name)


# ----------------------------------------------------------------------------- schema pass
@functools.cache
def schema() -> dict[str, Any]:
    """The published JSON Schema (draft 2020-12) of constraint-set v1."""
    return json.loads(resource_path(SCHEMA_RESOURCE).read_text(encoding="utf-8"))


@functools.cache
def _validator() -> Draft202012Validator:
    doc = schema()
    Draft202012Validator.check_schema(doc)
    return Draft202012Validator(doc)


def _check_header(doc: Any, path: str | None) -> None:
    """Refuse a document that is not a v1 constraint set before looking at anything else."""
    if not isinstance(doc, dict):
        raise ConstraintSetError(
            f"a constraint set is a JSON object, got {_short(doc)}", path, json_path([])
        )
    if "format" not in doc:
        raise ConstraintSetError(
            f'required field is missing (a constraint set has "format": "{FORMAT}")', path, "format"
        )
    if doc["format"] != FORMAT:
        raise ConstraintSetError(
            f'not a DefMove constraint set: format is {_short(doc["format"])}, expected "{FORMAT}"',
            path,
            "format",
        )
    if "version" not in doc:
        raise ConstraintSetError(
            f"required field is missing (this program reads version {VERSION})", path, "version"
        )
    version = doc["version"]
    if isinstance(version, bool) or version != VERSION:
        raise ConstraintSetError(
            f"unsupported version {_short(version)}: this program reads version {VERSION}",
            path,
            "version",
        )


def _document_order(doc: Any, parts: Iterable[str | int]) -> tuple[int, ...]:
    """Sort key putting errors in the order their places appear in the document."""
    key = []
    node = doc
    for part in parts:
        if isinstance(node, dict) and part in node:
            key.append(list(node).index(part))
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            key.append(part)
            node = node[part]
        else:
            key.append(1 << 30)
            node = None
    return tuple(key)


def _first(doc: Any, errors: Iterable[ValidationError]) -> ValidationError:
    return min(errors, key=lambda e: _document_order(doc, e.absolute_path))


_TYPE_PHRASE = {
    "object": "an object",
    "array": "an array",
    "string": "a string",
    "number": "a number",
    "integer": "an integer",
    "boolean": "true or false",
    "null": "null",
}


def _branch_of(error: ValidationError) -> int:
    return int(error.relative_schema_path[0])


def _is_kind_mismatch(error: ValidationError) -> bool:
    """True for a sub-error saying the value is not of the branch's kind at all (another type,
    another constant, or an object without the branch's key or with another branch's key)."""
    return not error.relative_path and error.validator in (
        "type",
        "const",
        "required",
        "additionalProperties",
    )


def _translate(doc: Any, error: ValidationError) -> tuple[list[str | int], str]:
    """One jsonschema error -> (JSON path parts, message in our words)."""
    parts: list[str | int] = list(error.absolute_path)
    v, value, inst = error.validator, error.validator_value, error.instance
    if v in ("oneOf", "anyOf"):
        # Descend into the branch matching the value's kind (e.g. an integer recruit that is
        # negative): its error says more than "not valid under any of the given schemas".
        mismatched = {_branch_of(e) for e in error.context if _is_kind_mismatch(e)}
        near = [e for e in error.context if _branch_of(e) not in mismatched]
        if near:
            branch = _branch_of(_first(doc, near))
            return _translate(doc, _first(doc, [e for e in near if _branch_of(e) == branch]))
        what = error.schema.get("description", "one of the allowed forms")
        return parts, f"must be {what}, got {_short(inst)}"
    if v == "required":
        missing = next(k for k in value if k not in inst)
        return [*parts, missing], "required field is missing"
    if v == "type":
        types = [value] if isinstance(value, str) else list(value)
        want = " or ".join(_TYPE_PHRASE.get(t, t) for t in types)
        return parts, f"must be {want}, got {_short(inst)}"
    if v == "const":
        return parts, f"must be {_short(value)}, got {_short(inst)}"
    if v == "enum":
        choices = ", ".join(_short(c) for c in value)
        if "propertyNames" in error.absolute_schema_path:
            message = f"unknown rotation channel {_short(inst)}: must be one of {choices}"
            return [*parts, inst], message
        what = parts[-1] if parts and isinstance(parts[-1], str) else "value"
        return parts, f"unknown {what} {_short(inst)}: must be one of {choices}"
    if v == "minimum":
        return parts, f"must be at least {value}, got {_short(inst)}"
    if v in ("minItems", "maxItems"):
        lo, hi = error.schema.get("minItems"), error.schema.get("maxItems")
        if lo == hi:
            count = f"exactly {lo}"
        else:
            count = f"at least {lo}" if v == "minItems" else f"at most {hi}"
        return parts, f"must have {count} items, got {len(inst)}: {_short(inst)}"
    if v == "minLength":
        return parts, "must not be empty"
    if v == "uniqueItems":
        seen: list[Any] = []
        for i, item in enumerate(inst):
            if item in seen:
                return [*parts, i], f"{_short(item)} is listed twice"
            seen.append(item)
    if v == "additionalProperties":
        allowed = list(error.schema.get("properties", {}))
        extra = next(k for k in inst if k not in allowed)
        return [*parts, extra], f"unknown field (expected {', '.join(map(repr, allowed))})"
    if v == "not" and isinstance(value, dict) and list(value) == ["required"]:
        field = value["required"][0]
        kind = inst.get("kind") if isinstance(inst, dict) else None
        article = "an" if str(kind)[:1] in "aeiou" else "a"
        return [*parts, field], (
            f"{article} {kind} goal has no {field!r} "
            "(a position goal has a 'target', an offset goal an 'offset')"
        )
    return parts, error.message


def _schema_check(doc: Any, path: str | None) -> None:
    _check_header(doc, path)
    errors = list(_validator().iter_errors(doc))
    if errors:
        parts, message = _translate(doc, _first(doc, errors))
        raise ConstraintSetError(message, path, json_path(parts))


# ----------------------------------------------------------------------------- building
def _vec(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in values)


def _extra(obj: Mapping[str, Any], known: Sequence[str]) -> dict[str, Any]:
    return {k: copy.deepcopy(v) for k, v in obj.items() if k not in known}


def _goal_from_dict(d: Mapping[str, Any]) -> Goal:
    kind = d["kind"]
    return Goal(
        kind=kind,
        value=_vec(d["target"] if kind == "position" else d["offset"]),  # type: ignore[arg-type]
        timing=_vec(d["timing"]),  # type: ignore[arg-type]
        frame=d.get("frame", "world"),
        extra=_extra(d, _GOAL_KEYS),
    )


def _constraint_from_dict(d: Mapping[str, Any]) -> Constraint:
    recruit = d.get("recruit", "root")
    if isinstance(recruit, list):
        recruit = tuple(recruit)
    elif recruit != "root":
        recruit = int(recruit)  # the schema accepts 2.0 as an integer
    constrain = d.get("constrain", "point")
    direction = None
    if isinstance(constrain, dict):
        ((constrain, direction),) = constrain.items()
        direction = _vec(direction)
    return Constraint(
        name=d["name"],
        effector=d["effector"],
        priority=int(d["priority"]),
        offset=_vec(d.get("offset", (0.0, 0.0, 0.0))),  # type: ignore[arg-type]
        recruit=recruit,
        constrain=constrain,
        direction=direction,  # type: ignore[arg-type]
        hold_when_inactive=d.get("hold_when_inactive", True),
        goals=tuple(_goal_from_dict(g) for g in d.get("goals", ())),
        extra=_extra(d, _CONSTRAINT_KEYS),
    )


def _build(doc: Mapping[str, Any], path: str | None) -> ConstraintSet:
    limits = {
        joint: {ch: (float(lo), float(hi)) for ch, (lo, hi) in channels.items()}
        for joint, channels in doc.get("joint_limits", {}).items()
    }
    return ConstraintSet(
        constraints=tuple(_constraint_from_dict(c) for c in doc["constraints"]),
        units=doc.get("units", "clip"),
        preserve_joint_angles=doc.get("preserve_joint_angles", True),
        joint_limits=limits,
        extra=_extra(doc, _SET_KEYS),
        source=path,
    )


def _overflow_guard(doc: Any, path: str | None) -> None:
    """Integers too large for a float (e.g. a 400-digit target) are refused where they are."""

    def walk(node: Any, parts: list[str | int]) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, [*parts, k])
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, [*parts, i])
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > 2**1023:
            raise ConstraintSetError("number too large", path, json_path(parts))

    walk(doc, [])


def validate_document(doc: Any, path: str | None = None) -> None:
    """Check a parsed JSON document against the schema, then the semantic rules.

    Raises `ConstraintSetError` for the first problem found; returns None if the document is a
    valid v1 constraint set (joint names are not checked here: they need a clip).
    """
    constraint_set_from_dict(doc, path)


def constraint_set_from_dict(doc: Any, path: str | None = None) -> ConstraintSet:
    """A validated `ConstraintSet` from a parsed JSON document (`path` names it in errors)."""
    _schema_check(doc, path)
    _overflow_guard(doc, path)
    cset = _build(doc, path)
    check_constraint_set(cset, path)
    return cset


# ----------------------------------------------------------------------------- semantics
def _finite(values: Sequence[float], path: str | None, parts: JsonPath) -> None:
    if not all(isinstance(x, int | float) and math.isfinite(x) for x in values):
        message = f"must be finite numbers, got {_short(list(values))}"
        raise ConstraintSetError(message, path, json_path(parts))


def _vector_norm(v: Sequence[float]) -> float:
    scale = max(abs(x) for x in v)
    return 0.0 if scale == 0 else scale * math.sqrt(sum((x / scale) ** 2 for x in v))


def _check_extra(extra: Mapping[str, Any], known: Sequence[str], path: str | None, parts: JsonPath):
    for key in extra:
        if key in known:
            raise ConstraintSetError(
                "a known field cannot be kept among the unknown ones",
                path,
                json_path([*parts, key]),
            )


def check_constraint_set(cset: ConstraintSet, path: str | None = None) -> None:
    """The rules a JSON Schema cannot express, on a built set (also one made in code).

    Timing order t0 <= t1 <= t2 <= t3, unique constraint names, priority an integer >= 1,
    recruit N >= 0, non-zero plane normals / line directions, min <= max in joint limits, finite
    numbers. Raises `ConstraintSetError` at the JSON path of the first problem.
    """
    path = path if path is not None else cset.source
    if cset.units not in UNITS:
        raise ConstraintSetError(
            f"unknown units {cset.units!r}: must be one of {', '.join(map(repr, UNITS))}",
            path,
            "units",
        )
    _check_extra(cset.extra, _SET_KEYS, path, [])
    for joint, channels in cset.joint_limits.items():
        for channel, limit in channels.items():
            parts = ["joint_limits", joint, channel]
            if channel not in ROTATION_CHANNELS:
                raise ConstraintSetError(
                    f"unknown rotation channel {channel!r}: must be one of "
                    f"{', '.join(map(repr, ROTATION_CHANNELS))}",
                    path,
                    json_path(parts),
                )
            _finite(limit, path, parts)
            lo, hi = limit
            if lo > hi:
                raise ConstraintSetError(
                    f"min {lo:g} is greater than max {hi:g}", path, json_path(parts)
                )
    first_with_name: dict[str, int] = {}
    for i, c in enumerate(cset.constraints):
        base: list[str | int] = ["constraints", i]
        if c.name in first_with_name:
            raise ConstraintSetError(
                f"duplicate constraint name {c.name!r} "
                f"(also {json_path(['constraints', first_with_name[c.name], 'name'])})",
                path,
                json_path([*base, "name"]),
            )
        first_with_name[c.name] = i
        if isinstance(c.priority, bool) or not isinstance(c.priority, int) or c.priority < 1:
            raise ConstraintSetError(
                f"must be an integer >= 1, got {c.priority!r}", path, json_path([*base, "priority"])
            )
        if not isinstance(c.recruit, str | tuple) and (
            isinstance(c.recruit, bool) or not isinstance(c.recruit, int) or c.recruit < 0
        ):
            raise ConstraintSetError(
                f"a number of ancestors must be an integer >= 0, got {c.recruit!r}",
                path,
                json_path([*base, "recruit"]),
            )
        if isinstance(c.recruit, str) and c.recruit != "root":
            raise ConstraintSetError(
                'must be "root", a number of ancestors or a list of joint names, '
                f"got {c.recruit!r}",
                path,
                json_path([*base, "recruit"]),
            )
        _finite(c.offset, path, [*base, "offset"])
        if c.constrain == "point":
            if c.direction is not None:
                raise ConstraintSetError(
                    "a point constraint has no direction", path, json_path([*base, "constrain"])
                )
        elif c.constrain in ("plane", "line"):
            where = [*base, "constrain", c.constrain]
            if c.direction is None or len(c.direction) != 3:
                raise ConstraintSetError("needs three numbers", path, json_path(where))
            _finite(c.direction, path, where)
            if _vector_norm(c.direction) == 0:
                what = "plane normal" if c.constrain == "plane" else "line direction"
                raise ConstraintSetError(f"the {what} has zero length", path, json_path(where))
        else:
            raise ConstraintSetError(
                'must be "point", {"plane": normal} or {"line": direction}, '
                f"got {c.constrain!r}",
                path,
                json_path([*base, "constrain"]),
            )
        _check_extra(c.extra, _CONSTRAINT_KEYS, path, base)
        for j, g in enumerate(c.goals):
            gbase: list[str | int] = [*base, "goals", j]
            if g.kind not in ("position", "offset"):
                raise ConstraintSetError(
                    f"unknown goal kind {g.kind!r}: must be 'position' or 'offset'",
                    path,
                    json_path([*gbase, "kind"]),
                )
            _finite(g.value, path, [*gbase, "target" if g.kind == "position" else "offset"])
            _finite(g.timing, path, [*gbase, "timing"])
            t = g.timing
            if len(t) != 4 or not t[0] <= t[1] <= t[2] <= t[3]:
                raise ConstraintSetError(
                    "timing must be [t0, t1, t2, t3] with t0 <= t1 <= t2 <= t3, "
                    f"got {_short(list(t))}",
                    path,
                    json_path([*gbase, "timing"]),
                )
            _check_extra(g.extra, _GOAL_KEYS, path, gbase)


def unknown_fields(cset: ConstraintSet) -> tuple[str, ...]:
    """JSON paths of the fields this version does not know (kept in `extra`), e.g. to warn about
    a misspelt optional field such as ``constraints[0].hold_when_inactve``."""
    out = [json_path([k]) for k in cset.extra]
    for i, c in enumerate(cset.constraints):
        out += [json_path(["constraints", i, k]) for k in c.extra]
        for j, g in enumerate(c.goals):
            out += [json_path(["constraints", i, "goals", j, k]) for k in g.extra]
    return tuple(out)


# ----------------------------------------------------------------------------- dumping
def _goal_to_dict(g: Goal) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": g.kind}
    d["target" if g.kind == "position" else "offset"] = [float(x) for x in g.value]
    d["frame"] = g.frame
    d["timing"] = [float(x) for x in g.timing]
    d.update(copy.deepcopy(dict(g.extra)))
    return d


def _constraint_to_dict(c: Constraint) -> dict[str, Any]:
    recruit: Any = list(c.recruit) if isinstance(c.recruit, tuple) else c.recruit
    constrain: Any = "point"
    if c.constrain != "point":
        constrain = {c.constrain: [float(x) for x in (c.direction or ())]}
    d: dict[str, Any] = {
        "name": c.name,
        "effector": c.effector,
        "offset": [float(x) for x in c.offset],
        "priority": c.priority,
        "recruit": recruit,
        "constrain": constrain,
        "hold_when_inactive": c.hold_when_inactive,
        "goals": [_goal_to_dict(g) for g in c.goals],
    }
    d.update(copy.deepcopy(dict(c.extra)))
    return d


def constraint_set_to_dict(cset: ConstraintSet) -> dict[str, Any]:
    """The JSON document of `cset`: known fields in the spec's order (defaults written), then
    the unknown fields kept from the input, in their original order."""
    d: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "units": cset.units,
        "preserve_joint_angles": cset.preserve_joint_angles,
        "joint_limits": {
            joint: {ch: [float(lo), float(hi)] for ch, (lo, hi) in channels.items()}
            for joint, channels in cset.joint_limits.items()
        },
        "constraints": [_constraint_to_dict(c) for c in cset.constraints],
    }
    d.update(copy.deepcopy(dict(cset.extra)))
    return d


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
    """The file text of `cset` (validated first): pretty JSON, 2-space indent, final newline."""
    doc = constraint_set_to_dict(cset)
    constraint_set_from_dict(doc, cset.source)  # never write a file we would refuse to read
    return _format(doc, 0) + "\n"


def save_constraint_set(cset: ConstraintSet, path: str | os.PathLike[str]) -> None:
    """Write `cset` to `path` atomically (an existing file is replaced only by a complete one)."""
    atomic_write_text(path, dump_constraint_set(cset))
