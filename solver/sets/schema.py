"""The JSON Schema pass over a constraint-set document, with errors in our words.

The header (`format`, `version`) is checked first so that a foreign or newer file is refused
with that reason; then the published schema `resources/constraint-set-v2.schema.json` (types,
required fields, enums, array lengths). Of all schema errors the one earliest in the document
is reported, translated from jsonschema's wording and path to a `ConstraintSetError`.

Linear in the document's size: jsonschema costs some 10 µs a value and would take tens of
seconds over a 10 MB set, so the document is checked in pieces (the top level without its
lists and masses, each joint_limits entry, each constraint without its goals, each goal). A
fast check written for each piece accepts what it is sure the schema accepts; only a piece it
does not accept goes through jsonschema (which then gives the message), and the first failing
piece of a list ends that list. Errors are ordered by their place in the document through one
index of each object's keys, so even many errors cost linear time.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError

from defmove_resources import resource_path
from solver import limits
from solver.errors import ConstraintSetError
from solver.sets.strict_json import json_path, short

FORMAT = "defmove.constraints"
VERSIONS = (1, 2)
VERSION = VERSIONS[-1]  # the newest version read
# The schema of version 2, which reads version 1 files too (the v1 schema stays published as
# resources/constraint-set-v1.schema.json, the contract of tools that read only version 1).
SCHEMA_RESOURCE = "constraint-set-v2.schema.json"
_READS = "this program reads versions 1 and 2"


@functools.cache
def schema() -> dict[str, Any]:
    """The published JSON Schema (draft 2020-12) of constraint sets, versions 1 and 2."""
    return json.loads(resource_path(SCHEMA_RESOURCE).read_text(encoding="utf-8"))


@functools.cache
def _validator() -> Draft202012Validator:
    doc = schema()
    Draft202012Validator.check_schema(doc)
    return Draft202012Validator(doc)


def _check_header(doc: Any, path: str | None) -> None:
    """Refuse a document that is not a constraint set of a version read here before looking at
    anything else."""
    if not isinstance(doc, dict):
        raise ConstraintSetError(
            f"a constraint set is a JSON object, got {short(doc)}", path, json_path([])
        )
    if "format" not in doc:
        raise ConstraintSetError(
            f'required field is missing (a constraint set has "format": "{FORMAT}")', path, "format"
        )
    if doc["format"] != FORMAT:
        raise ConstraintSetError(
            f'not a DefMove constraint set: format is {short(doc["format"])}, expected "{FORMAT}"',
            path,
            "format",
        )
    if "version" not in doc:
        raise ConstraintSetError(f"required field is missing ({_READS})", path, "version")
    version = doc["version"]
    if isinstance(version, float) and version in VERSIONS:
        raise ConstraintSetError(
            f"must be the JSON integer {int(version)} (no fraction or exponent), got "
            f"{short(version)}",
            path,
            "version",
        )
    if type(version) is not int or version not in VERSIONS:
        raise ConstraintSetError(f"unsupported version {short(version)}: {_READS}", path, "version")


_KEY_INDEX: dict[int, tuple[Any, dict[str, int]]] = {}


def _key_index(node: dict[str, Any]) -> dict[str, int]:
    """Position of each key in `node` (cached by identity while the node lives in the cache)."""
    hit = _KEY_INDEX.get(id(node))
    if hit is None or hit[0] is not node:
        if len(_KEY_INDEX) > 256:
            _KEY_INDEX.clear()
        hit = (node, {k: i for i, k in enumerate(node)})
        _KEY_INDEX[id(node)] = hit
    return hit[1]


def _document_order(doc: Any, parts: Iterable[str | int]) -> tuple[int, ...]:
    """Sort key putting errors in the order their places appear in the document."""
    key = []
    node = doc
    for part in parts:
        if isinstance(node, dict) and part in node:
            key.append(_key_index(node)[part])  # type: ignore[index]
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
        return parts, f"must be {what}, got {short(inst)}"
    if v == "required":
        missing = next(k for k in value if k not in inst)
        return [*parts, missing], "required field is missing"
    if v == "type":
        types = [value] if isinstance(value, str) else list(value)
        want = " or ".join(_TYPE_PHRASE.get(t, t) for t in types)
        return parts, f"must be {want}, got {short(inst)}"
    if v == "const":
        return parts, f"must be {short(value)}, got {short(inst)}"
    if v == "enum":
        choices = ", ".join(short(c) for c in value)
        if "propertyNames" in error.absolute_schema_path:
            message = f"unknown rotation channel {short(inst)}: must be one of {choices}"
            return [*parts, inst], message
        what = parts[-1] if parts and isinstance(parts[-1], str) else "value"
        return parts, f"unknown {what} {short(inst)}: must be one of {choices}"
    if v == "minimum":
        return parts, f"must be at least {value}, got {short(inst)}"
    if v == "exclusiveMinimum":
        return parts, f"must be a number greater than {value}, got {short(inst)}"
    if v == "minProperties":
        return parts, "must not be empty"
    if v in ("minItems", "maxItems"):
        lo, hi = error.schema.get("minItems"), error.schema.get("maxItems")
        if lo == hi:
            count = f"exactly {lo}"
        else:
            count = f"at least {lo}" if v == "minItems" else f"at most {hi}"
        return parts, f"must have {count} items, got {len(inst)}: {short(inst)}"
    if v == "minLength":
        return parts, "must not be empty"
    if v == "uniqueItems":
        hashable: set[Any] = set()
        others: list[Any] = []
        for i, item in enumerate(inst):
            try:
                if item in hashable:
                    return [*parts, i], f"{short(item)} is listed twice"
                hashable.add(item)
            except TypeError:  # a list or an object: few of them (the list is bounded)
                if item in others:
                    return [*parts, i], f"{short(item)} is listed twice"
                others.append(item)
    if v == "additionalProperties":
        allowed = list(error.schema.get("properties", {}))
        extra = next(k for k in inst if k not in allowed)
        return [*parts, extra], f"unknown field (expected {', '.join(map(repr, allowed))})"
    if v == "not" and isinstance(value, dict) and list(value) == ["required"]:
        field = value["required"][0]
        kind = inst.get("kind") if isinstance(inst, dict) else None
        article = "an" if str(kind)[:1] in "aeiou" else "a"
        return [*parts, field], (
            f"{article} {kind} goal has no {field!r} (a position goal has a 'target', an "
            "offset goal an 'offset', an orientation or turn goal a 'rotation')"
        )
    return parts, error.message


# ----------------------------------------------------------------------------- pieces
@functools.cache
def _piece_validator(kind: str) -> Draft202012Validator:
    """A validator of one piece of the document against its part of the published schema."""
    full = schema()
    sub = {
        "constraint": {"$ref": "#/$defs/constraint"},
        "goal": {"$ref": "#/$defs/goal"},
        "limits": full["properties"]["joint_limits"]["additionalProperties"],
    }[kind]
    return Draft202012Validator({"$defs": full["$defs"], **sub})


def _is_number(x: Any) -> bool:
    return type(x) is int or type(x) is float


def _is_vec(v: Any, n: int) -> bool:
    return type(v) is list and len(v) == n and all(type(x) is int or type(x) is float for x in v)


def _is_joint_name(x: Any) -> bool:
    return type(x) is str and x != ""


def _limits_ok(entry: Any) -> bool:
    return type(entry) is dict and all(
        k in _ROTATION_CHANNELS and _is_vec(v, 2) for k, v in entry.items()
    )


_ROTATION_CHANNELS = frozenset(("Xrotation", "Yrotation", "Zrotation"))


def _recruit_ok(r: Any) -> bool:
    if type(r) is str:
        return r == "root"
    if type(r) is int:
        return r >= 0
    return type(r) is list and all(_is_joint_name(x) for x in r) and len(set(r)) == len(r)


def _constrain_ok(c: Any) -> bool:
    if type(c) is str:
        return c in ("point", "orientation")
    if type(c) is not dict or len(c) != 1:
        return False
    ((kind, direction),) = c.items()
    return kind in ("plane", "line", "aim") and _is_vec(direction, 3)


def _constraint_ok(c: Any) -> bool:
    """True only if the schema accepts constraint `c` (its goals aside)."""
    if type(c) is not dict or not ("name" in c and "effector" in c and "priority" in c):
        return False
    p = c["priority"]
    return (
        type(c["name"]) is str
        and _is_joint_name(c["effector"])
        and type(p) is int
        and p >= 1
        and ("offset" not in c or _is_vec(c["offset"], 3))
        and ("recruit" not in c or _recruit_ok(c["recruit"]))
        and ("constrain" not in c or _constrain_ok(c["constrain"]))
        and ("hold_when_inactive" not in c or type(c["hold_when_inactive"]) is bool)
        and ("goals" not in c or type(c["goals"]) is list)
    )


def _goal_ok(g: Any) -> bool:
    """True only if the schema accepts goal `g`."""
    if type(g) is not dict or "kind" not in g or "timing" not in g or not _is_vec(g["timing"], 4):
        return False
    kind = g["kind"]
    if type(kind) is not str or kind not in _GOAL_VALUE:
        return False
    value, size = _GOAL_VALUE[kind]
    return (
        value in g
        and all(other not in g for other in _GOAL_VALUES if other != value)
        and _is_vec(g[value], size)
        and ("frame" not in g or _is_joint_name(g["frame"]))
    )


# Goal kind -> (its value's field, number of items); a goal has no other value field.
_GOAL_VALUE = {
    "position": ("target", 3),
    "offset": ("offset", 3),
    "orientation": ("rotation", 4),
    "turn": ("rotation", 4),
}
_GOAL_VALUES = ("target", "offset", "rotation")


def _masses_ok(m: Any) -> bool:
    """True only if the schema accepts the `masses` object `m`."""
    return (
        type(m) is dict
        and len(m) > 0
        and all(k != "" and _is_number(v) and v > 0 for k, v in m.items())
    )


Problem = tuple[tuple[int, ...], list[str | int], str]


def _schema_problems(
    validator: Draft202012Validator, piece: Any, doc: Any, prefix: list[str | int]
) -> list[Problem]:
    """jsonschema's errors on `piece` (found at `prefix` in `doc`), in our words."""
    out = []
    for error in validator.iter_errors(piece):
        parts, message = _translate(piece, error)
        order = _document_order(doc, [*prefix, *error.absolute_path])
        out.append((order, [*prefix, *parts], message))
    return out


def _constraint_problems(
    c: Any, doc: Any, prefix: list[str | int], first_goal: int = 0
) -> list[Problem]:
    """The problems of constraint `c` (at `prefix`): of the constraint itself, goals aside,
    and of its first goal that has any (from `first_goal` on: the goals before it are known
    to be good)."""
    problems: list[Problem] = []
    piece = c
    if isinstance(c, dict):
        goals, recruit = c.get("goals"), c.get("recruit")
        replace: dict[str, Any] = {}
        if isinstance(goals, list):
            replace["goals"] = []
        if isinstance(recruit, list) and len(recruit) > limits.MAX_RECRUIT_NAMES:
            replace["recruit"] = "root"  # keep jsonschema's uniqueness test short
            parts = [*prefix, "recruit"]
            message = (
                f"a recruit list of {len(recruit):,} joint names: the limit is "
                f'{limits.MAX_RECRUIT_NAMES:,} ("root" or a number recruits whole chains)'
            )
            problems.append((_document_order(doc, parts), parts, message))
        if replace:
            piece = {k: replace.get(k, v) for k, v in c.items()}
        if not (not replace.keys() - {"goals"} and _constraint_ok(piece)):
            problems += _schema_problems(_piece_validator("constraint"), piece, doc, prefix)
        if isinstance(goals, list):
            for j, g in enumerate(goals[first_goal:], first_goal):
                if not _goal_ok(g):
                    found = _schema_problems(
                        _piece_validator("goal"), g, doc, [*prefix, "goals", j]
                    )
                    if found:
                        problems.append(min(found, key=lambda p: p[0]))
                        break
    else:
        problems += _schema_problems(_piece_validator("constraint"), piece, doc, prefix)
    return problems


def schema_check(doc: Any, path: str | None) -> None:
    """Refuse `doc` at the first schema error in document order (header errors first)."""
    _check_header(doc, path)
    constraints, joint_limits = doc.get("constraints"), doc.get("joint_limits")
    replace: dict[str, Any] = {}
    if isinstance(constraints, list):
        replace["constraints"] = []
    if isinstance(joint_limits, dict):
        replace["joint_limits"] = {}
    if "masses" in doc and _masses_ok(doc["masses"]):
        replace["masses"] = {"m": 1}  # checked: jsonschema need not walk a long object
    top = {k: replace.get(k, v) for k, v in doc.items()} if replace else doc
    problems = _schema_problems(_validator(), top, doc, [])
    if isinstance(joint_limits, dict):
        for joint, entry in joint_limits.items():
            if not _limits_ok(entry):
                prefix: list[str | int] = ["joint_limits", joint]
                found = _schema_problems(_piece_validator("limits"), entry, doc, prefix)
                if found:
                    problems.append(min(found, key=lambda p: p[0]))
                    break
    if isinstance(constraints, list):
        for i, c in enumerate(constraints):
            first_goal = 0
            if isinstance(c, dict) and _constraint_ok(c):
                goals = c.get("goals", ())
                first_goal = next((j for j, g in enumerate(goals) if not _goal_ok(g)), -1)
                if first_goal < 0:
                    continue
            found = _constraint_problems(c, doc, ["constraints", i], first_goal)
            if found:
                problems.append(min(found, key=lambda p: p[0]))
                break
    _KEY_INDEX.clear()
    if problems:
        _order, parts, message = min(problems, key=lambda p: p[0])
        raise ConstraintSetError(message, path, json_path(parts))
