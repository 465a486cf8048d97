"""Strict JSON for constraint sets: parsing with line/column errors, and JSON-path helpers.

`parse_json` refuses what `json.loads` would accept silently and a constraint set must not
contain: NaN/Infinity, numbers that overflow a float and keys repeated in one object.
`json_path` writes the location of a problem the way error messages name it
(``constraints[2].goals[0].timing``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

from solver.errors import ConstraintSetError

JsonPath = Sequence[str | int]

TOO_DEEP = "invalid JSON: arrays and objects are nested too deeply"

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


def short(value: Any, limit: int = 60) -> str:
    """`value` as JSON for an error message, cut to `limit` characters."""
    try:
        text = json.dumps(value, ensure_ascii=False)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def walk(node: Any, parts: list[str | int]) -> Iterator[tuple[list[str | int], Any]]:
    """Every value of a parsed document with its path parts, in document order (pre-order)."""
    yield parts, node
    if isinstance(node, dict):
        items: Iterable[tuple[str | int, Any]] = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return
    for key, item in items:
        yield from walk(item, [*parts, key])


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
        raise ConstraintSetError(TOO_DEEP, path) from None
    for parts, node in walk(doc, []):
        if isinstance(node, _DuplicateKeys):
            raise ConstraintSetError(
                f"field {node.duplicate!r} appears twice in the same object",
                path,
                json_path([*parts, node.duplicate]),
            )
    return doc


def refuse_huge_integers(doc: Any, path: str | None) -> None:
    """Integers too large for a float (e.g. a 400-digit target) are refused where they are."""
    for parts, node in walk(doc, []):
        if isinstance(node, int) and not isinstance(node, bool) and abs(node) > 2**1023:
            raise ConstraintSetError("number too large", path, json_path(parts))
