"""Mutators of real BVH clips and constraint sets, shared by the CI fuzz tests and `scripts/fuzz`.

Every mutator draws its decisions from a `Chooser`, so the same code is driven by hypothesis
(the CI tests, and `scripts/fuzz` without atheris: `HypothesisChooser`), by atheris' data
provider (coverage-guided, `scripts/fuzz`: `AtherisChooser`) or by a seeded `random.Random`
(`RandomChooser`). `big` bounds the sizes a mutation may reach: small in CI (all fuzz tests
together in well under a minute), large in the campaign (inputs beyond every limit).
"""

from __future__ import annotations

import json
import random
import re
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any, Protocol, TypeVar

REPO = Path(__file__).resolve().parents[2]
SHARED_BVH = REPO.parent / "shared" / "data" / "bvh"
RESOURCES = REPO / "resources"
TEST_SETS = REPO / "tests" / "data" / "sets"

T = TypeVar("T")


class Chooser(Protocol):
    def integer(self, lo: int, hi: int) -> int: ...


def choice(ch: Chooser, seq: Sequence[T]) -> T:
    return seq[ch.integer(0, len(seq) - 1)]


def size(ch: Chooser, big: bool, small: int, large: int) -> int:
    """A size up to `small`, or (when `big`) sometimes up to `large`, skewed towards small."""
    top = large if big and ch.integer(0, 3) == 0 else small
    return ch.integer(0, ch.integer(1, max(1, top)))


class RandomChooser:
    def __init__(self, rng: random.Random):
        self.rng = rng

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)


class HypothesisChooser:
    def __init__(self, data: Any):
        from hypothesis import strategies as st

        self._data, self._st = data, st

    def integer(self, lo: int, hi: int) -> int:
        return self._data.draw(self._st.integers(lo, hi))


class AtherisChooser:
    def __init__(self, fdp: Any):
        self.fdp = fdp

    def integer(self, lo: int, hi: int) -> int:
        return self.fdp.ConsumeIntInRange(lo, hi)


# ----------------------------------------------------------------------------- seeds
SMALL_CLIPS = (
    "simple_2joints.bvh",
    "frame_time_23976fps_2joints.bvh",
    "sinusoidal_4joints_60fps.bvh",
    "pfnn_hierarchy_meters_crlf.bvh",
    "geno_lafan1_resolved_bind_fingers.bvh",
    "bandai_run_normal_001.bvh",
    "pybvh_test2_yxz_crlf.bvh",
)


@cache
def clip_seeds(all_clips: bool = False) -> tuple[bytes, ...]:
    """The shared clips (the small ones unless `all_clips`) and the demo clip, as bytes."""
    files = sorted(SHARED_BVH.glob("*.bvh")) if all_clips else [SHARED_BVH / n for n in SMALL_CLIPS]
    if not files or not all(f.is_file() for f in files):
        raise RuntimeError(f"the shared clips are missing under {SHARED_BVH}")
    if all_clips:
        files.append(RESOURCES / "demo_dance.bvh")
    return tuple(f.read_bytes() for f in files)


@cache
def set_seeds() -> tuple[str, ...]:
    """The demo sets of resources/ and the valid sets of the tests, as text."""
    files = sorted(RESOURCES.glob("demo_*.json")) + sorted(TEST_SETS.glob("valid_*.json"))
    files.append(TEST_SETS / "spec_example.json")
    return tuple(f.read_text(encoding="utf-8") for f in files)


# ----------------------------------------------------------------------------- numbers
NON_ASCII_DIGITS = ("٣", "۷", "३", "০", "๕", "３", "𝟙", "²", "½", "߀")
NUMBER_TEXTS = (
    "nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-1e400", "1e308", "1.7976931348623157e308",
    "1e9", "1000000001", "-1e10", "5e-324", "1e-400", "0", "-0", "1.", ".5", "+.5", "1e", ".",
    "-", "1.2.3", "0x10", "1_000", "١٢", "1,5", "--1", "1e+", "+-1", "00000000000000000000001",
)  # fmt: skip


def huge_integer(ch: Chooser, big: bool) -> str:
    digits = ch.integer(1, 6000 if big else 400)
    return choice(ch, ("", "-", "+")) + "9" * digits


def weird_number(ch: Chooser, big: bool) -> str:
    kind = ch.integer(0, 3)
    if kind == 0:
        return huge_integer(ch, big)
    if kind == 1:
        return choice(ch, NUMBER_TEXTS)
    if kind == 2:
        return "".join(choice(ch, NON_ASCII_DIGITS) for _ in range(ch.integer(1, 4)))
    return f"{ch.integer(0, 99)}{choice(ch, NON_ASCII_DIGITS)}.{ch.integer(0, 999)}"


# ----------------------------------------------------------------------------- BVH
_NUMBER_RE = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _pick_line(ch: Chooser, lines: list[bytes], pattern: bytes | None = None) -> int | None:
    idx = [i for i, line in enumerate(lines) if pattern is None or pattern in line]
    return choice(ch, idx) if idx else None


def bvh_flip(ch: Chooser, data: bytes, big: bool) -> bytes:
    if not data:
        return data
    b = bytearray(data)
    for _ in range(ch.integer(1, 8)):
        b[ch.integer(0, len(b) - 1)] = ch.integer(0, 255)
    return bytes(b)


def bvh_truncate(ch: Chooser, data: bytes, big: bool) -> bytes:
    return data[: ch.integer(0, len(data))]


def bvh_delete_line(ch: Chooser, data: bytes, big: bool) -> bytes:
    lines = _lines(data)
    for _ in range(ch.integer(1, 3)):
        if lines:
            del lines[ch.integer(0, len(lines) - 1)]
    return b"\n".join(lines)


def bvh_duplicate_line(ch: Chooser, data: bytes, big: bool) -> bytes:
    lines = _lines(data)
    i = ch.integer(0, len(lines) - 1)
    times = size(ch, big, 3, 100_000)
    lines[i:i] = [lines[i]] * times
    return b"\n".join(lines)


def bvh_number(ch: Chooser, data: bytes, big: bool) -> bytes:
    """Replace a number (OFFSET, CHANNELS count, Frames, Frame Time or a motion value)."""
    matches = list(_NUMBER_RE.finditer(data, 0, min(len(data), 200_000)))
    if not matches:
        return data
    m = choice(ch, matches)
    new = weird_number(ch, big).encode("utf-8")
    return data[: m.start()] + new + data[m.end() :]


def bvh_header(ch: Chooser, data: bytes, big: bool) -> bytes:
    """A hostile `Frames:` / `Frame Time:` / CHANNELS count; sometimes every joint without
    channels (the zero-channel clip with a huge frame count)."""
    out = data
    kind = ch.integer(0, 3)
    if kind == 0:
        value = choice(ch, [b"1000000000", b"2000001", b"99999999999999999999", b"-5", b"1e3"])
        if ch.integer(0, 1):
            value = huge_integer(ch, big).encode()
        out = re.sub(rb"Frames:[^\n]*", b"Frames: " + value, out, count=1)
    elif kind == 1:
        value = choice(ch, [b"0", b"1e-9", b"1e300", b"7200", b"nan", b"-0.1", b".0000001"])
        out = re.sub(rb"Frame Time:[^\n]*", b"Frame Time: " + value, out, count=1)
    elif kind == 2:
        out = re.sub(rb"CHANNELS[^\n]*", b"CHANNELS 0", out)
        cut = out.find(b"Frame Time:")
        if cut >= 0:
            end = out.find(b"\n", cut)
            out = out[: len(out) if end < 0 else end + 1]
        frames = choice(ch, [b"1000000000", b"3", b"2000000", b"2000001"])
        out = re.sub(rb"Frames:[^\n]*", b"Frames: " + frames, out, count=1)
    else:
        value = choice(ch, [b"7", b"99999999999999", b"-1", b"3"])
        if ch.integer(0, 1):
            value = huge_integer(ch, big).encode()
        out = re.sub(rb"CHANNELS [0-9]+", b"CHANNELS " + value, out, count=1)
    return out


def bvh_deep(ch: Chooser, data: bytes, big: bool) -> bytes:
    """A chain of nested JOINTs inserted after a joint's opening brace."""
    lines = _lines(data)
    i = _pick_line(ch, lines, b"JOINT")
    if i is None:
        return data
    depth = size(ch, big, 30, 12_000)
    chans = choice(ch, [b"", b"CHANNELS 3 Zrotation Xrotation Yrotation", b"CHANNELS 0"])
    opening = [b"JOINT deep%d\n{\nOFFSET 0 1 0\n%s" % (k, chans) for k in range(depth)]
    closing = [b"}"] * (depth if ch.integer(0, 4) else max(0, depth - 1))
    lines[i + 2 : i + 2] = [b"\n".join(opening), b"\n".join(closing)]
    return b"\n".join(lines)


def bvh_long_line(ch: Chooser, data: bytes, big: bool) -> bytes:
    lines = _lines(data)
    i = ch.integer(0, len(lines))
    unit = choice(ch, [b"0 ", b"1.5 ", b"{ ", b"x", b" ", b"9", b"\t", b"JOINT a { "])
    lines.insert(i, unit * size(ch, big, 2_000, 3_000_000))
    return b"\n".join(lines)


def bvh_extreme_rows(ch: Chooser, data: bytes, big: bool) -> bytes:
    """Motion values replaced by extreme ones (near the limit, beyond it, tiny, huge)."""
    cut = data.find(b"Frame Time:")
    if cut < 0:
        return data
    start = data.find(b"\n", cut) + 1
    value = choice(
        ch, [b"1e9", b"-1e9", b"999999999.9", b"1e308", b"1e-320", b"180", b"1e6", b"-1e7"]
    )
    body = data[start:]
    tokens = body.split(b" ")
    for _ in range(size(ch, big, 20, 2_000)):
        if tokens:
            k = ch.integer(0, len(tokens) - 1)
            tail = b"\n" if tokens[k].endswith(b"\n") else b""
            tokens[k] = value + tail
    return data[:start] + b" ".join(tokens)


def bvh_many_frames(ch: Chooser, data: bytes, big: bool) -> bytes:
    """The motion rows repeated (a long clip), with the Frames: line left as it was."""
    cut = data.find(b"Frame Time:")
    if cut < 0:
        return data
    start = data.find(b"\n", cut) + 1
    rows = data[start:].rstrip(b"\n") + b"\n"
    return data[:start] + rows * size(ch, big, 4, 200)


def bvh_offsets(ch: Chooser, data: bytes, big: bool) -> bytes:
    value = choice(ch, [b"1e9 1e9 1e9", b"1e300 0 0", b"0 0 0", b"-1e9 5e-324 1e9", b"1 2"])
    return re.sub(rb"OFFSET[^\n]*", b"OFFSET " + value, data, count=ch.integer(1, 20))


def bvh_long_decimals(ch: Chooser, data: bytes, big: bool) -> bytes:
    """Motion values with many decimals: the writer prints every value at the source's
    precision, so one long value decides the width of every row written (docs/limits.md)."""
    cut = data.find(b"Frame Time:")
    if cut < 0:
        return data
    start = data.find(b"\n", cut) + 1
    tokens = data[start:].split(b" ")
    for _ in range(size(ch, big, 3, 200)):
        if tokens:
            k = ch.integer(0, len(tokens) - 1)
            tail = b"\n" if tokens[k].endswith(b"\n") else b""
            digits = ch.integer(1, 5000 if big else 400)
            tokens[k] = (
                choice(ch, [b"", b"-"]) + b"%d." % ch.integer(0, 10**9) + b"7" * digits + tail
            )
    return data[:start] + b" ".join(tokens)


def bvh_names(ch: Chooser, data: bytes, big: bool) -> bytes:
    """A joint renamed to a name that is hard to write back (braces, spaces, non-ASCII)."""
    joints = list(re.finditer(rb"(?:JOINT|ROOT)[ \t]+([^\n{]*)", data[:200_000]))
    if not joints:
        return data
    m = choice(ch, joints)
    names = [b"a{", b"{", b"x}y", b"a {", b"}", b"\xe9t\xe9", "\u00e9\u4e2d".encode(), b"a\tb"]
    name = choice(ch, names) + b"%d" % ch.integer(0, 9)
    return data[: m.start(1)] + name + data[m.end(1) :]


BVH_MUTATORS: tuple[Callable[[Chooser, bytes, bool], bytes], ...] = (
    bvh_flip,
    bvh_truncate,
    bvh_delete_line,
    bvh_duplicate_line,
    bvh_number,
    bvh_header,
    bvh_deep,
    bvh_long_line,
    bvh_extreme_rows,
    bvh_many_frames,
    bvh_offsets,
    bvh_long_decimals,
    bvh_names,
)


# Mutations chain (rows repeated 200 times, then a line 100,000 times...): an input is cut at
# this size, beyond the reader's limits on everything but the file size (tested on its own).
MAX_CASE_BYTES = 64 * 1024 * 1024


def mutate_bvh(ch: Chooser, big: bool = False, all_clips: bool = False) -> bytes:
    data = choice(ch, clip_seeds(all_clips))
    for _ in range(ch.integer(1, 3)):
        data = choice(ch, BVH_MUTATORS)(ch, data, big)[:MAX_CASE_BYTES]
    return data


# ----------------------------------------------------------------------------- constraint sets
def _nodes(doc: Any) -> list[tuple[list[str | int], Any]]:
    out: list[tuple[list[str | int], Any]] = []
    stack: list[tuple[list[str | int], Any]] = [([], doc)]
    while stack:
        parts, node = stack.pop()
        out.append((parts, node))
        if isinstance(node, dict):
            stack.extend(([*parts, k], v) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend(([*parts, i], v) for i, v in enumerate(node))
    return out


def _set_at(doc: Any, parts: list[str | int], value: Any) -> Any:
    if not parts:
        return value
    node = doc
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = value
    return doc


class Raw:
    """A value written into the JSON text as is (a huge literal, a nested text, a NaN)."""

    counter = 0

    def __init__(self, text: str):
        Raw.counter += 1
        self.key = f"@@raw{Raw.counter}@@"
        self.text = text


def _random_value(ch: Chooser, big: bool) -> Any:
    kind = ch.integer(0, 14)
    if kind == 0:
        return None
    if kind == 1:
        return bool(ch.integer(0, 1))
    if kind == 2:
        return choice(ch, ["", "root", "point", "x", "Hips", "world", "\ud800", "é" * 3])
    if kind == 3:
        return choice(ch, [0, 1, -1, 2, 3, 2**53, 2**53 + 1, 10**20])
    if kind == 4:
        return choice(ch, [0.5, 1.0, 2.0, -0.0, 1e300, -1e308, 1e-320, 1e9, 1.0000001e9])
    if kind == 5:
        return []
    if kind == 6:
        return {}
    if kind == 7:
        return [choice(ch, [0, 1.5, "a", None])] * ch.integer(0, 5)
    if kind == 8:
        return Raw(huge_integer(ch, big))
    if kind == 9:
        return Raw(choice(ch, ["NaN", "Infinity", "-Infinity", "1e999", "-1e400", "1E+300"]))
    if kind == 10:
        depth = size(ch, big, 40, 100_000)
        return Raw("[" * depth + "]" * depth)
    if kind == 11:
        depth = size(ch, big, 40, 5_000)
        return Raw('{"a":' * depth + "1" + "}" * depth)
    if kind == 12:
        return Raw(json.dumps("x" * size(ch, big, 100, 200_000)))
    if kind == 13:
        n = size(ch, big, 100, 300_000)
        return Raw("[" + ",".join(["1"] * n) + "]")
    return Raw(choice(ch, ['"\\ud800"', '"a\\udfff"', '"\\ud83d\\ude00"', '"\\u0000"']))


def _dumps(doc: Any) -> str:
    raws: list[Raw] = []

    def default(o: Any) -> Any:
        if isinstance(o, Raw):
            raws.append(o)
            return o.key
        raise TypeError(type(o))

    text = json.dumps(doc, default=default, ensure_ascii=False)
    by_key = {r.key: r.text for r in raws}  # one pass: a Raw may be repeated 100,000 times
    if by_key:
        text = re.sub(r'"@@raw[0-9]+@@"', lambda m: by_key[m.group()[1:-1]], text)
    return text


def set_replace(ch: Chooser, doc: Any, big: bool) -> Any:
    nodes = _nodes(doc)
    parts, _ = choice(ch, nodes)
    return _set_at(doc, parts, _random_value(ch, big))


def set_delete(ch: Chooser, doc: Any, big: bool) -> Any:
    dicts = [(p, n) for p, n in _nodes(doc) if isinstance(n, dict) and n]
    if dicts:
        _, node = choice(ch, dicts)
        del node[choice(ch, list(node))]
    return doc


def set_integers(ch: Chooser, doc: Any, big: bool) -> Any:
    """priority / recruit / version as non-integers that JSON Schema calls integers."""
    value = choice(ch, [1.0, 2.0, 1e300, Raw("1e+300"), Raw("1E2"), 0, -1, 2**60, Raw("2.000")])
    targets = [p for p, _ in _nodes(doc) if p and p[-1] in ("priority", "recruit", "version")]
    if targets:
        _set_at(doc, choice(ch, targets), value)
    return doc


def set_extreme(ch: Chooser, doc: Any, big: bool) -> Any:
    """A number (target, offset, timing, limit, direction) made extreme."""
    numbers = [p for p, n in _nodes(doc) if type(n) in (int, float)]
    value = choice(ch, [1e308, -1e308, 1e300, 1e15, 1e9, 1e6 * 1.7, 1e-320, -1e9, 5e-324, 1e10])
    for _ in range(ch.integer(1, 3)):
        if numbers:
            _set_at(doc, choice(ch, numbers), value)
    return doc


def _first_goals(constraint: dict) -> Any:
    """A constraint's first 3 goals, or its `goals` as they are when they are not a list (a
    mutated set may hold null or a number there)."""
    goals = constraint.get("goals", [])
    return goals[:3] if isinstance(goals, list) else goals


def set_grow(ch: Chooser, doc: Any, big: bool) -> Any:
    """A long list: many goals, constraints, joint limits or recruit names."""
    n = size(ch, big, 50, 150_000)
    kind = ch.integer(0, 3)
    constraints = doc.get("constraints") if isinstance(doc, dict) else None
    if kind == 0 and isinstance(constraints, list) and constraints:
        c = constraints[0]
        if isinstance(c, dict) and isinstance(c.get("goals"), list) and c["goals"]:
            c["goals"] = c["goals"] * (n // len(c["goals"]) + 1)
    elif kind == 1 and isinstance(constraints, list) and constraints:
        doc["constraints"] = [  # copies keep 3 goals: grown goals times grown constraints
            dict(c, name=f"c{i}", goals=_first_goals(c)) if isinstance(c, dict) else c
            for i, c in enumerate(constraints * (n // len(constraints) + 1))
        ]
    elif kind == 2 and isinstance(doc, dict):
        bad = ch.integer(0, 1)
        doc["joint_limits"] = {
            f"unknown{i}": {"Qrotation" if bad else "Xrotation": [-1, 1]} for i in range(n)
        }
    elif isinstance(constraints, list) and constraints and isinstance(constraints[0], dict):
        constraints[0]["recruit"] = [f"j{i}" for i in range(n)] + ([1] if ch.integer(0, 1) else [])
    return doc


SET_MUTATORS: tuple[Callable[[Chooser, Any, bool], Any], ...] = (
    set_replace,
    set_delete,
    set_integers,
    set_extreme,
    set_grow,
)


def text_mutation(ch: Chooser, text: str, big: bool) -> str:
    kind = ch.integer(0, 4)
    if kind == 0:
        return text[: ch.integer(0, len(text))]
    if kind == 1 and text:
        i = ch.integer(0, len(text) - 1)
        return (
            text[:i]
            + choice(ch, ['"', "{", "]", ",", ":", "\\", "\ud800", "٣", "\x00"])
            + text[i + 1 :]
        )
    if kind == 2:  # a key repeated
        m = list(re.finditer(r'"[a-z_]+":\s*[^,{}\[\]]+', text))
        if m:
            k = choice(ch, m)
            return text[: k.end()] + ", " + k.group() + text[k.end() :]
        return text
    if kind == 3:
        lines = text.split("\n")
        i = ch.integer(0, len(lines) - 1)
        lines[i:i] = [lines[i]] * ch.integer(1, 3)
        return "\n".join(lines)
    m = list(re.finditer(r"-?[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?", text))
    if m:
        k = choice(ch, m)
        return text[: k.start()] + weird_number(ch, big) + text[k.end() :]
    return text


def mutate_set(ch: Chooser, big: bool = False) -> str:
    text = choice(ch, set_seeds())
    doc = json.loads(text)
    for _ in range(ch.integer(1, 3)):
        doc = choice(ch, SET_MUTATORS)(ch, doc, big)
    text = _dumps(doc)
    if ch.integer(0, 3) == 0:
        text = text_mutation(ch, text, big)
    return text
