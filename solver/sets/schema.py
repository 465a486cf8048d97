"""The JSON Schema pass over a constraint-set document, with errors in our words.

The header (`format`, `version`) is checked first so that a foreign or newer file is refused
with that reason; then the published schema `resources/constraint-set-v1.schema.json` (types,
required fields, enums, array lengths). Of all schema errors the one earliest in the document
is reported, translated from jsonschema's wording and path to a `ConstraintSetError`.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError

from defmove_resources import resource_path
from solver.errors import ConstraintSetError
from solver.sets.strict_json import json_path, short

FORMAT = "defmove.constraints"
VERSION = 1
SCHEMA_RESOURCE = "constraint-set-v1.schema.json"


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
        raise ConstraintSetError(
            f"required field is missing (this program reads version {VERSION})", path, "version"
        )
    version = doc["version"]
    if isinstance(version, bool) or version != VERSION:
        raise ConstraintSetError(
            f"unsupported version {short(version)}: this program reads version {VERSION}",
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
        seen: list[Any] = []
        for i, item in enumerate(inst):
            if item in seen:
                return [*parts, i], f"{short(item)} is listed twice"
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


def schema_check(doc: Any, path: str | None) -> None:
    """Refuse `doc` at the first schema error in document order (header errors first)."""
    _check_header(doc, path)
    errors = list(_validator().iter_errors(doc))
    if errors:
        parts, message = _translate(doc, _first(doc, errors))
        raise ConstraintSetError(message, path, json_path(parts))
