"""BVH reader: parse first (tokens with line numbers -> a plain intermediate form), then build.

Real files are untidy, so the reader accepts what animators' tools actually write: CRLF, lone CR
and mixed line endings, tabs, trailing spaces, no final newline, keywords in any case (``End
Site``, ``End site``), names with spaces, colons, dots or non-ASCII letters, joints named
``*_End`` that are JOINTs, leaf JOINTs with no End Site, several ROOTs, 0/3/6 channels per
joint in any order, and a ``Frames:`` count that disagrees with the rows (the rows win, with a
warning). Anything it cannot make sense of raises `BVHError` naming the file, the 1-based line
and what is wrong.

The MOTION block is parsed with numpy in one go: a character check over the whole block, a
vectorised count of values per row, then one ``np.array(tokens, float)``.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field

import numpy as np

from solver.clip import Clip
from solver.errors import BVHError
from solver.skeleton import CHANNEL_NAMES, Joint, Skeleton

log = logging.getLogger(__name__)

_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t]*$", re.IGNORECASE | re.MULTILINE)
_FRAMES = re.compile(r"^frames\s*:\s*(.*)$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^frame\s*time\s*:\s*(.*)$", re.IGNORECASE)
# Only these characters may appear in motion rows; anything else (letters of nan/inf, '_', ',')
# is refused before numpy converts, because numpy's float parsing is more lenient than BVH.
_MOTION_BAD_CHAR = re.compile(r"[^0-9eE+\-. \t\n]")


# --------------------------------------------------------------------------- intermediate form
@dataclass
class JointDecl:
    """A ROOT or JOINT as written: everything plain, with the lines it came from."""

    name: str
    parent: int
    line: int
    offset: tuple[float, float, float] | None = None
    channels: tuple[str, ...] = ()
    channels_line: int = 0
    end_sites: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass
class MotionDecl:
    """The MOTION header and the raw text of its rows (line endings already '\\n')."""

    frames_declared: int
    frame_time_text: str
    rows_text: str
    first_row_line: int


# --------------------------------------------------------------------------- entry points
def read_bvh(path: str | os.PathLike[str]) -> Clip:
    """Read a BVH file (bytes decoded as UTF-8, falling back to latin-1). Never writes to it."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as f:
            data = f.read()
    except OSError as e:
        raise BVHError(f"cannot read file: {e.strerror or e}", name) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_bvh(text, name)


def parse_bvh(text: str, path: str | None = None) -> Clip:
    """Parse BVH `text` into a Clip; `path` is only used in messages and as `Clip.source`."""
    text = text.removeprefix("\ufeff").replace("\r\n", "\n").replace("\r", "\n")
    if not text.strip():
        raise BVHError("empty file (expected 'HIERARCHY')", path, 1)
    nul = text.find("\x00")
    if nul >= 0:
        raise BVHError("binary data (NUL byte): not a BVH text file", path, _line_of(text, nul))
    m = _MOTION_LINE.search(text)
    hierarchy_text = text if m is None else text[: m.start()]
    joints = _parse_hierarchy(hierarchy_text, path)
    if m is None:
        raise BVHError("no MOTION section after the hierarchy", path, _line_of(text, len(text)))
    motion = _parse_motion_header(text, m.end(), _line_of(text, m.start()), path)
    return _build(joints, motion, path)


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


# --------------------------------------------------------------------------- hierarchy
def _tokenize(text: str) -> list[tuple[str, int]]:
    """(token, line) pairs. ``ROOT name`` / ``JOINT name`` become one token 'ROOT\\0name' since
    names may hold spaces; braces are tokens of their own even when glued to a word."""
    tokens: list[tuple[str, int]] = []
    for n, line in enumerate(text.split("\n"), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        head, _, rest = stripped.replace("\t", " ").partition(" ")
        if head.upper() in ("ROOT", "JOINT"):
            name = rest.strip().removesuffix("{").strip()  # "JOINT name {" is seen too
            tokens.append((f"{head.upper()}\0{name}", n))
            if rest.rstrip().endswith("{"):
                tokens.append(("{", n))
            continue
        tokens.extend((t, n) for t in re.findall(r"[{}]|[^\s{}]+", stripped))
    return tokens


class _Tokens:
    def __init__(self, tokens: list[tuple[str, int]], path: str | None, end_line: int):
        self.tokens = tokens
        self.i = 0
        self.path = path
        self.end_line = end_line

    def peek(self) -> tuple[str, int] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def next(self, what: str) -> tuple[str, int]:
        tok = self.peek()
        if tok is None:
            # Running out inside a block means a '{' was never closed.
            kind = "unbalanced braces" if what.startswith("'}'") else "unexpected end of hierarchy"
            raise BVHError(f"{kind}: expected {what}", self.path, self.end_line)
        self.i += 1
        return tok

    def expect(self, value: str, context: str) -> int:
        tok, line = self.next(f"'{value}' {context}")
        if tok != value:
            raise BVHError(f"expected '{value}' {context}, found {_show(tok)}", self.path, line)
        return line

    def same_line(self, line: int) -> list[str]:
        """The remaining tokens on `line` (consumed)."""
        out = []
        while (tok := self.peek()) is not None and tok[1] == line and tok[0] not in ("{", "}"):
            out.append(tok[0])
            self.i += 1
        return out

    def error(self, message: str, line: int) -> BVHError:
        return BVHError(message, self.path, line)


def _show(token: str) -> str:
    kind, sep, name = token.partition("\0")
    return f"'{kind} {name}'" if sep else repr(token)


def _parse_hierarchy(text: str, path: str | None) -> list[JointDecl]:
    end_line = _line_of(text, len(text))
    ts = _Tokens(_tokenize(text), path, end_line)
    tok = ts.peek()
    if tok is None or tok[0].upper() != "HIERARCHY":
        found = "nothing" if tok is None else _show(tok[0])
        raise BVHError(
            f"expected 'HIERARCHY' at the start, found {found}", path, tok[1] if tok else 1
        )
    ts.i += 1
    joints: list[JointDecl] = []
    seen: dict[str, int] = {}
    while (tok := ts.peek()) is not None:
        word, line = tok
        if word == "}":
            raise ts.error("unbalanced braces: '}' with no open block", line)
        if not word.startswith("ROOT\0"):
            raise ts.error(f"expected 'ROOT' or 'MOTION', found {_show(word)}", line)
        _parse_joint(ts, joints, seen, parent=-1)
    if not joints:
        raise BVHError("the hierarchy declares no ROOT", path, end_line)
    return joints


def _parse_joint(ts: _Tokens, joints: list[JointDecl], seen: dict[str, int], parent: int) -> None:
    """One ROOT block with everything under it. An explicit stack of open joints (not
    recursion) so that no chain is too deep to read."""
    stack = [_open_joint(ts, joints, seen, parent)]
    while stack:
        decl = joints[stack[-1]]
        word, wline = ts.next(f"'}}' closing {decl.name!r} (opened at line {decl.line})")
        upper = word.upper()
        if word == "}":
            stack.pop()
        elif upper == "OFFSET":
            if decl.offset is not None:
                raise ts.error(f"second OFFSET in joint {decl.name!r}", wline)
            decl.offset = _offset(ts, wline)
        elif upper == "CHANNELS":
            if decl.channels_line:
                raise ts.error(f"second CHANNELS in joint {decl.name!r}", wline)
            decl.channels = _channels(ts, wline, decl.name)
            decl.channels_line = wline
        elif word.startswith("JOINT\0"):
            ts.i -= 1
            stack.append(_open_joint(ts, joints, seen, stack[-1]))
        elif upper == "END":
            site = ts.same_line(wline)
            if [w.upper() for w in site] != ["SITE"]:
                raise ts.error(f"expected 'End Site', found {' '.join(['End', *site])!r}", wline)
            decl.end_sites.append(_end_site(ts, wline))
        elif upper == "ENDSITE":
            decl.end_sites.append(_end_site(ts, wline))
        elif word.startswith("ROOT\0"):
            raise ts.error(f"ROOT inside joint {decl.name!r} (missing '}}' before it?)", wline)
        else:
            raise ts.error(f"unexpected {_show(word)} in joint {decl.name!r}", wline)


def _open_joint(ts: _Tokens, joints: list[JointDecl], seen: dict[str, int], parent: int) -> int:
    """Read ``ROOT name {`` / ``JOINT name {``; append its declaration and return its index."""
    word, line = ts.next("a joint")
    kind, _, name = word.partition("\0")
    if not name:
        raise ts.error(f"{kind} without a name", line)
    if name in seen:
        raise ts.error(f"duplicate joint name {name!r} (first declared at line {seen[name]})", line)
    seen[name] = line
    joints.append(JointDecl(name=name, parent=parent, line=line))
    ts.expect("{", f"after {kind} {name}")
    return len(joints) - 1


def _end_site(ts: _Tokens, line: int) -> tuple[float, float, float]:
    ts.expect("{", "after End Site")
    offset = None
    while True:
        word, wline = ts.next(f"'}}' closing the End Site of line {line}")
        if word == "}":
            break
        if word.upper() == "OFFSET" and offset is None:
            offset = _offset(ts, wline)
        else:
            raise ts.error(f"unexpected {_show(word)} in an End Site", wline)
    if offset is None:
        raise ts.error("End Site without OFFSET", line)
    return offset


def _offset(ts: _Tokens, line: int) -> tuple[float, float, float]:
    values = ts.same_line(line)
    if len(values) != 3:
        raise ts.error(f"OFFSET needs 3 numbers, found {len(values)}", line)
    x, y, z = (_number(ts, v, line) for v in values)
    return x, y, z


def _number(ts: _Tokens, text: str, line: int) -> float:
    if not _NUMBER.fullmatch(text):
        raise ts.error(f"not a number: {text!r}", line)
    value = float(text)
    if not np.isfinite(value):
        raise ts.error(f"number out of range: {text!r}", line)
    return value


def _channels(ts: _Tokens, line: int, joint: str) -> tuple[str, ...]:
    words = ts.same_line(line)
    if not words or not _INTEGER.fullmatch(words[0]):
        found = repr(words[0]) if words else "nothing"
        raise ts.error(f"CHANNELS needs a count, found {found}", line)
    count, names = int(words[0]), words[1:]
    if count != len(names):
        raise ts.error(f"CHANNELS says {count} but lists {len(names)} channel names", line)
    out = []
    for n in names:
        canonical = _CHANNEL_BY_LOWER.get(n.lower())
        if canonical is None:
            raise ts.error(
                f"unknown channel {n!r} (expected one of {', '.join(CHANNEL_NAMES)})", line
            )
        if canonical in out:
            raise ts.error(f"channel {canonical} listed twice for joint {joint!r}", line)
        out.append(canonical)
    return tuple(out)


# --------------------------------------------------------------------------- motion
def _parse_motion_header(text: str, start: int, motion_line: int, path: str | None) -> MotionDecl:
    """Read ``Frames:`` and ``Frame Time:`` (either order) after the MOTION line at `start`."""
    frames: int | None = None
    frame_time_text: str | None = None
    line_no = motion_line
    pos = start + 1 if text.startswith("\n", start) else start
    while frames is None or frame_time_text is None:
        if pos >= len(text):
            missing = "Frames:" if frames is None else "Frame Time:"
            raise BVHError(f"missing '{missing}' after MOTION", path, line_no)
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end
        line = text[pos:end].strip()
        line_no += 1
        pos = end + 1
        if not line:
            continue
        if (m := _FRAMES.match(line)) and frames is None:
            value = m.group(1).strip()
            if not _INTEGER.fullmatch(value):
                raise BVHError(f"'Frames:' needs a whole number, found {value!r}", path, line_no)
            frames = int(value)
            if frames < 0:
                raise BVHError(f"negative frame count {frames}", path, line_no)
        elif (m := _FRAME_TIME.match(line)) and frame_time_text is None:
            value = m.group(1).strip()
            if not _NUMBER.fullmatch(value):
                raise BVHError(f"'Frame Time:' needs a number, found {value!r}", path, line_no)
            if not 0 < float(value) < np.inf:
                raise BVHError(f"frame time must be positive, found {value}", path, line_no)
            frame_time_text = value
        else:
            missing = "Frames:" if frames is None else "Frame Time:"
            raise BVHError(f"missing '{missing}' after MOTION (found {line[:40]!r})", path, line_no)
    return MotionDecl(frames, frame_time_text, text[pos:], line_no + 1)


def _parse_rows(
    motion: MotionDecl, n_channels: int, path: str | None
) -> tuple[np.ndarray, int | None]:
    """Motion rows -> (F, C) float array and the printed precision (None: exponent notation)."""
    body = motion.rows_text
    bad = _MOTION_BAD_CHAR.search(body)
    if bad is not None:
        line = motion.first_row_line + body.count("\n", 0, bad.start())
        token = _token_at(body, bad.start())
        if token.lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise BVHError(f"non-finite motion value {token!r}", path, line)
        raise BVHError(f"non-numeric motion value {token!r}", path, line)
    if n_channels == 0 and not body.split():
        # No channels, so no values to count rows by: the header's frame count is all there is.
        return np.zeros((motion.frames_declared, 0)), None
    b = np.frombuffer(body.encode("ascii"), dtype=np.uint8)
    if b.size == 0:
        return np.zeros((0, n_channels)), None
    newline = b == 10
    is_ws = newline | (b == 32) | (b == 9)
    starts = np.flatnonzero(~is_ws & np.concatenate(([True], is_ws[:-1])))  # value starts
    newlines = np.flatnonzero(newline)
    # 0-based line (within the body) of each value = how many newlines precede it.
    counts = np.bincount(np.searchsorted(newlines, starts), minlength=newlines.size + 1)
    used = np.flatnonzero(counts)  # blank lines (trailing ones, mostly) are skipped
    wrong = used[counts[used] != n_channels]
    if wrong.size:
        k = int(wrong[0])
        got = int(counts[k])
        what = "short" if got < n_channels else "long"
        raise BVHError(
            f"{what} motion row: {got} values, expected {n_channels}",
            path,
            motion.first_row_line + k,
        )
    tokens = body.split()
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        values = None
    if values is None or not np.isfinite(values).all():
        _raise_bad_value(body, motion.first_row_line, path)
    data = values.reshape(used.size, n_channels)
    return data, _decimals(b, is_ws)


def _token_at(body: str, index: int) -> str:
    start = max(body.rfind(" ", 0, index), body.rfind("\t", 0, index), body.rfind("\n", 0, index))
    ends = [e for e in (body.find(c, index) for c in " \t\n") if e >= 0]
    return body[start + 1 : min(ends) if ends else len(body)]


def _raise_bad_value(body: str, first_line: int, path: str | None) -> None:
    """Slow path, errors only: find the first value that is not a finite number."""
    for k, line in enumerate(body.split("\n")):
        for token in line.split():
            if not _NUMBER.fullmatch(token):
                raise BVHError(f"non-numeric motion value {token!r}", path, first_line + k)
            if not np.isfinite(float(token)):
                raise BVHError(f"motion value out of range {token!r}", path, first_line + k)
    raise BVHError("unreadable motion values", path, first_line)  # pragma: no cover


def _decimals(b: np.ndarray, is_ws: np.ndarray) -> int | None:
    """Most digits after a decimal point over all values; None if any value uses an exponent."""
    if np.any((b == ord("e")) | (b == ord("E"))):
        return None
    dots = np.flatnonzero(b == ord("."))
    if dots.size == 0:
        return 0
    ws = np.append(np.flatnonzero(is_ws), b.size)
    value_end = ws[np.searchsorted(ws, dots)]
    return int((value_end - dots - 1).max())


# --------------------------------------------------------------------------- build
def _build(decls: list[JointDecl], motion: MotionDecl, path: str | None) -> Clip:
    joints = [
        Joint(
            name=d.name,
            parent=d.parent,
            offset=d.offset if d.offset is not None else (0.0, 0.0, 0.0),
            channels=d.channels,
            end_sites=tuple(d.end_sites),
        )
        for d in decls
    ]
    try:
        skeleton = Skeleton(joints)
    except ValueError as e:  # the parser checks all of these; this is a safety net
        raise BVHError(f"invalid hierarchy: {e}", path) from None
    channels, decimals = _parse_rows(motion, skeleton.n_channels, path)
    warnings: list[str] = []
    missing = [d.name for d in decls if d.offset is None]
    if missing:
        warnings.append(f"no OFFSET for joint(s) {', '.join(map(repr, missing))}: using 0 0 0")
    if channels.shape[0] != motion.frames_declared:
        warnings.append(
            f"Frames: says {motion.frames_declared} but {channels.shape[0]} rows were read"
        )
    for w in warnings:
        log.warning("%s: %s", path or "<bvh text>", w)
    return Clip(
        skeleton=skeleton,
        channels=channels,
        frame_time=float(motion.frame_time_text),
        frame_time_text=motion.frame_time_text,
        decimals=decimals,
        source=path,
        warnings=tuple(warnings),
    )
