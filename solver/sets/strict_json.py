"""Strict JSON for constraint sets: parsing with line/column errors, limits, JSON-path helpers.

`parse_json` refuses what `json.loads` would accept silently and a constraint set must not
contain: NaN/Infinity, numbers that overflow a double (an integer literal of more than 309 digits
is refused before Python converts it: past 4,300 digits `int` raises its own error), keys
repeated in one object, strings holding a lone surrogate (``"\\ud800"``: not Unicode text), and
anything beyond the limits of `solver.limits` (text size, nesting depth, items of an array or
object, characters of a string). `check_tree` applies the same rules to a document built in
code. Every refusal names the JSON path of the value (line and column where the text itself is
at fault). `json_path` writes that location the way error messages name it
(``constraints[2].goals[0].timing``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

from solver import limits
from solver.errors import ConstraintSetError

JsonPath = Sequence[str | int]

TOO_DEEP = (
    f"invalid JSON: arrays and objects are nested deeper than the limit of "
    f"{limits.MAX_JSON_DEPTH} levels"
)

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SURROGATE = re.compile(r"[\ud800-\udfff]")
# Strings (skipped) and brackets, to find where the text nests too deeply.
_NESTING_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.DOTALL)
_MAX_DOUBLE_INT = int(limits.MAX_JSON_NUMBER)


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
            shown = part if len(part) <= 60 else part[:57] + "..."
            out += f"[{json.dumps(shown, ensure_ascii=True)}]"
    return out


def line_and_column(text: str, offset: int) -> tuple[int, int]:
    """Line and column (1-based, in characters as an editor counts them) of the character at
    `offset` in `text`, lines ending at "\\n" (json's own count: its `lineno` and `colno`)."""
    return text.count("\n", 0, offset) + 1, offset - text.rfind("\n", 0, offset)


def short(value: Any, limit: int = 60) -> str:
    """`value` as JSON for an error message, cut to `limit` characters."""
    if isinstance(value, str) and len(value) > limit:
        value = value[:limit]
    elif isinstance(value, list | tuple) and len(value) > limit:
        value = list(value[:limit])
    try:
        text = json.dumps(value, ensure_ascii=False)
    except (TypeError, ValueError, RecursionError):
        text = repr(value)
    if _SURROGATE.search(text):
        text = text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Refused:
    """What a json.loads hook returns for a value it refuses: the tree check reports it at its
    JSON path (a hook cannot know where it is)."""

    __slots__ = ("message",)

    def __init__(self, message: str):
        self.message = message


class _DuplicateKeys(dict):
    """An object whose source repeated a key (json.loads would silently keep the last one)."""

    duplicate: str = ""


def _object_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    seen: set[str] = set()
    duplicate = ""
    for key, _value in pairs:
        if key in seen:
            duplicate = key
            break
        seen.add(key)
    marked = _DuplicateKeys(out)
    marked.duplicate = duplicate
    return marked


def _too_large(text: str) -> str:
    shown = text if len(text) <= 30 else f"{text[:12]}...{text[-6:]} ({len(text):,} characters)"
    return f"the number {shown} is too large: a number must be a finite double (at most 1.8e308)"


def _parse_int(text: str) -> int | _Refused:
    digits = len(text) - text.startswith("-")
    if digits > limits.MAX_JSON_INTEGER_DIGITS:  # bounded before conversion
        return _Refused(_too_large(text))
    value = int(text)
    return _Refused(_too_large(text)) if abs(value) > _MAX_DOUBLE_INT else value


def _parse_float(text: str) -> float | _Refused:
    value = float(text)
    return value if math.isfinite(value) else _Refused(_too_large(text))


def _parse_constant(name: str) -> _Refused:
    return _Refused(f"{name} is not a JSON number")


def loads(text: str, path: str | None = None) -> Any:
    """The JSON value of `text`, with refused values marked (`check_tree` reports them).

    Refuses a text over the size limit, invalid JSON (line and column) and nesting too deep to
    parse."""
    if len(text) > limits.MAX_JSON_BYTES:
        raise ConstraintSetError(
            f"the text is {len(text):,} characters: the limit is {limits.MAX_JSON_BYTES:,} "
            "bytes (16 MiB)",
            path,
        )
    try:
        return json.loads(
            text,
            object_pairs_hook=_object_pairs,
            parse_constant=_parse_constant,
            parse_float=_parse_float,
            parse_int=_parse_int,
        )
    except json.JSONDecodeError as exc:
        raise ConstraintSetError(
            f"invalid JSON at line {exc.lineno}, column {exc.colno}: {_plain(exc)}", path
        ) from None
    except RecursionError:
        raise ConstraintSetError(_too_deep_at(text), path) from None


# Control characters JSON strings must escape, by the name an editor shows them with.
_CONTROL_NAMES = {"\t": "a tab", "\n": "a line break", "\r": "a carriage return"}


def _plain(exc: json.JSONDecodeError) -> str:
    """json's message in plain words where it has none: two of its messages end in a bare "at"
    (the position, given separately)."""
    if exc.msg == "Invalid control character at":
        char = exc.doc[exc.pos]
        name = _CONTROL_NAMES.get(char, "a control character")
        escape = json.dumps(char)[1:-1]
        forgot = " (or the string's closing \" is missing)" if char == "\n" else ""
        return (
            f"{name} (U+{ord(char):04X}) inside a string{forgot}: JSON strings must write it "
            f"as the escape {escape}"
        )
    if exc.msg == "Unterminated string starting at":
        return 'a string starts here and is never closed (its closing " is missing)'
    return exc.msg


def _too_deep_at(text: str) -> str:
    """TOO_DEEP with the line and column where the text first nests past the limit."""
    depth = 0
    for m in _NESTING_TOKEN.finditer(text):
        token = m.group()
        if token in "[{":
            depth += 1
            if depth > limits.MAX_JSON_DEPTH:
                line, column = line_and_column(text, m.start())
                return (
                    f"invalid JSON at line {line}, column {column}: arrays and objects are "
                    f"nested deeper than the limit of {limits.MAX_JSON_DEPTH} levels"
                )
        elif token in "]}":
            depth -= 1
    return TOO_DEEP  # pragma: no cover - json.loads only recurses this deep on nesting


def parse_json(text: str, path: str | None = None) -> Any:
    """Parse JSON text strictly: no NaN/Infinity, no overflowing numbers, no repeated keys, no
    lone surrogates, nothing beyond the limits (`solver.limits`)."""
    doc = loads(text, path)
    check_tree(doc, path)
    return doc


def _string_problem(s: str) -> str | None:
    if len(s) > limits.MAX_JSON_STRING_CHARS:
        return f"a string of {len(s):,} characters: the limit is {limits.MAX_JSON_STRING_CHARS:,}"
    m = _SURROGATE.search(s)
    if m is not None:
        return (
            f"the string holds a lone surrogate (\\u{ord(m.group()):04x}), which is not a "
            "character: strings must be Unicode text"
        )
    return None


def check_tree(doc: Any, path: str | None = None) -> None:
    """Refuse, at its JSON path, the first value (in document order) that parsing refused or
    that breaks a limit: nesting depth, items of an array or object, string length, lone
    surrogates, repeated keys, non-finite or overflowing numbers (also in a document built in
    code). One pass with an explicit stack: linear in the document's size, never recursive."""
    parts: list[str | int] = []
    stack: list[Any] = []  # iterators over the (key, child) pairs of the open containers
    node = doc
    while True:
        problem: str | None = None
        where: list[str | int] = parts
        kind = type(node)
        if kind is str:
            problem = _string_problem(node)
        elif kind is float:
            if not math.isfinite(node):
                problem = f"must be a finite number, got {node!r}"
        elif kind is int:
            if abs(node) > _MAX_DOUBLE_INT:
                text = str(node) if node.bit_length() < 10_000 else f"of {node.bit_length()} bits"
                problem = _too_large(text)
        elif isinstance(node, _Refused):
            problem = node.message
        elif isinstance(node, dict | list | tuple):
            if len(stack) >= limits.MAX_JSON_DEPTH:
                problem = (
                    f"arrays and objects nested deeper than the limit of "
                    f"{limits.MAX_JSON_DEPTH} levels"
                )
            elif len(node) > limits.MAX_JSON_ITEMS:
                what = "an object of" if isinstance(node, dict) else "an array of"
                unit = "members" if isinstance(node, dict) else "items"
                problem = f"{what} {len(node):,} {unit}: the limit is {limits.MAX_JSON_ITEMS:,}"
            elif isinstance(node, _DuplicateKeys):
                problem = f"field {node.duplicate!r} appears twice in the same object"
                where = [*parts, node.duplicate]
            elif isinstance(node, dict):
                for key in node:
                    if type(key) is not str:
                        problem, where = f"object keys must be strings, got {key!r}", parts
                        break
                    bad = _string_problem(key)
                    if bad is not None:
                        problem, where = f"field name: {bad}", [*parts, key]
                        break
            if problem is None:
                stack.append(iter(node.items() if isinstance(node, dict) else enumerate(node)))
                parts.append(0)
        if problem is not None:
            raise ConstraintSetError(problem, path, json_path(where))
        while stack:
            step = next(stack[-1], None)
            if step is not None:
                parts[-1], node = step
                break
            stack.pop()
            parts.pop()
        else:
            return
