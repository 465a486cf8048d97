"""BVH reader: parse first (tokens with line numbers -> a plain intermediate form), then build.

Real files are untidy, so the reader accepts what animators' tools actually write: CRLF, lone CR
and mixed line endings, tabs, trailing spaces, no final newline, keywords in any case (``End
Site``, ``End site``), names with spaces, colons, dots or non-ASCII letters, joints named
``*_End`` that are JOINTs, leaf JOINTs with no End Site, several ROOTs, 0/3/6 channels per
joint in any order, and a ``Frames:`` count that disagrees with the rows (the rows win, with a
warning). Anything it cannot make sense of raises `BVHError` naming the file, the 1-based line
and what is wrong.

Hostile and huge input is refused before the work it would cost (`solver.limits`,
docs/limits.md): the file's size, the hierarchy's size, joints, End Sites, depth, channels per
joint, name length, frames, frames × channels, frames × joints, the length of a number or a row
and the range of every value. Numbers are ASCII (``[+-]?digits[.digits][e[+-]digits]``; Python's
``int``/``float`` would take other scripts' digits) and integers are bounded before conversion.

The file is read as bytes. The hierarchy (small) is decoded as UTF-8, a byte outside a UTF-8
character read as latin-1 (`_decode`), and tokenized lazily; the MOTION rows (ASCII) are parsed
in chunks of a few MB straight from the bytes: a character check, a vectorised count of values
per row, then numpy's C number parser, into one preallocated (F, C) array. Time and memory stay
linear in the file's size: the peak is about the file plus twice the channel array.
"""

from __future__ import annotations

import codecs
import io
import logging
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from solver import limits
from solver.clip import Clip
from solver.errors import BVHError
from solver.skeleton import CHANNEL_NAMES, Joint, Skeleton

log = logging.getLogger(__name__)

_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}
# ASCII digits only: `\d` (and Python's int/float) also take Arabic-Indic and other digits.
_NUMBER_PATTERN = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_NUMBER = re.compile(_NUMBER_PATTERN)
_NUMBER_BYTES = re.compile(_NUMBER_PATTERN.encode("ascii"))
_INTEGER = re.compile(r"[+-]?[0-9]+")
_INTEGER_BYTES = re.compile(rb"[+-]?[0-9]+")
_MOTION_LINE = re.compile(rb"^[ \t]*MOTION[ \t]*$", re.IGNORECASE | re.MULTILINE)
_FRAMES = re.compile(rb"^frames\s*:\s*(.*)$", re.IGNORECASE)
_FRAME_TIME = re.compile(rb"^frame\s*time\s*:\s*(.*)$", re.IGNORECASE)
_NON_SPACE = re.compile(rb"\S")
_HIERARCHY_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_NON_BLANK_LINE = re.compile(r"^[^\S\n]*(\S[^\n]*)", re.MULTILINE)
# Only these bytes may appear in motion rows; anything else (letters of nan/inf, '_', ',', any
# non-ASCII byte) is refused before numpy converts, because numpy's parsing is more lenient.
_MOTION_CHARS = b"0123456789eE+-. \t\n"
_MOTION_BAD_CHAR = re.compile(rb"[^0-9eE+\-. \t\n]")
_CHUNK_BYTES = 4 * 1024 * 1024
_MAX_LINE_TOKENS = 64  # words after OFFSET, CHANNELS or End on their line
_BOM = b"\xef\xbb\xbf"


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
    """The MOTION header; the rows are parsed later, straight from the file's bytes."""

    frames_declared: int
    frames_line: int
    frame_time_text: str
    rows_start: int
    first_row_line: int


# --------------------------------------------------------------------------- entry points
def read_bvh(
    path: str | os.PathLike[str], progress: Callable[[int, int], None] | None = None
) -> Clip:
    """Read a BVH file (hierarchy decoded as UTF-8, stray bytes as latin-1). Never writes to it.

    `progress(done, total)`, when given, hears the bytes of motion rows parsed so far after each
    chunk of them."""
    name = os.fspath(path)
    holder = [read_bvh_bytes(name)]  # the parser drops the bytes once the rows are read
    return _parse(holder, name, progress)


def read_bvh_bytes(path: str | os.PathLike[str]) -> bytes:
    """The bytes of the BVH file `path`, refused as `read_bvh` refuses a file it cannot read or
    one over the size limit (what `batch` on a cluster sends to a worker)."""
    name = os.fspath(path)
    try:
        data = read_limited(name, limits.MAX_BVH_BYTES)
    except OSError as e:
        raise BVHError(f"cannot read file: {e.strerror or e}", name) from None
    if data is None:
        raise _too_big(os.stat(name).st_size, name)
    return data


def parse_bvh_bytes(
    data: bytes, path: str | None = None, progress: Callable[[int, int], None] | None = None
) -> Clip:
    """Parse the bytes of a BVH file (as `read_bvh` reads them) into a Clip; `path` is only used
    in messages and as `Clip.source`."""
    if len(data) > limits.MAX_BVH_BYTES:
        raise _too_big(len(data), path)
    return _parse([data], path, progress)


def read_limited(path: str | os.PathLike[str], limit: int) -> bytes | None:
    """The whole of the file `path`, or None as soon as it is known to exceed `limit` bytes
    (its size first; a pipe, or a file that grows while read, in chunks of 1 MiB). Raises
    `OSError` where the file cannot be opened or read."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            return None
        chunks = [f.read(size + 1)] if size else []
        total = sum(map(len, chunks))
        while total <= limit:
            more = f.read(1 << 20)
            if not more:
                return chunks[0] if len(chunks) == 1 else b"".join(chunks)
            chunks.append(more)
            total += len(more)
    return None


def parse_bvh(text: str, path: str | None = None) -> Clip:
    """Parse BVH `text` into a Clip; `path` is only used in messages and as `Clip.source`."""
    if len(text) > limits.MAX_BVH_BYTES:
        raise _too_big(len(text), path)
    return _parse([text.encode("utf-8", "surrogatepass")], path)


def _too_big(size: int, path: str | None) -> BVHError:
    return BVHError(
        f"file too large: {size:,} bytes; the limit is {limits.MAX_BVH_BYTES:,} bytes "
        f"({limits.MAX_BVH_BYTES / 2**30:g} GiB)",
        path,
    )


def _parse(
    holder: list[bytes], path: str | None, progress: Callable[[int, int], None] | None = None
) -> Clip:
    data = holder.pop()
    start = len(_BOM) if data.startswith(_BOM) else 0
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if _NON_SPACE.search(data, start) is None:
        raise BVHError("empty file (expected 'HIERARCHY')", path, 1)
    nul = data.find(b"\x00", start)
    if nul >= 0:
        raise BVHError("binary data (NUL byte): not a BVH text file", path, _line_of(data, nul))
    m = _MOTION_LINE.search(data, start)
    # The match's offsets only: a match object holds the bytes it searched, which `del data`
    # below must free (held, they were a third of the reader's peak).
    motion_at = None if m is None else (m.start(), m.end())
    del m
    hierarchy_end = len(data) if motion_at is None else motion_at[0]
    if hierarchy_end - start > limits.MAX_HIERARCHY_BYTES:
        raise BVHError(
            f"the hierarchy (the text before MOTION) is over the limit of "
            f"{limits.MAX_HIERARCHY_BYTES:,} bytes (16 MiB)",
            path,
            _line_of(data, start + limits.MAX_HIERARCHY_BYTES),
        )
    joints = _parse_hierarchy(_decode(data[start:hierarchy_end]), path)
    if motion_at is None:
        raise BVHError("no MOTION section after the hierarchy", path, _line_of(data, len(data)))
    motion = _parse_motion_header(data, motion_at[1], _line_of(data, motion_at[0]), path)
    skeleton = _skeleton(joints, path)
    if hierarchy_end - start > limits.WRITTEN_HIERARCHY_CHECK_BYTES:
        _check_written_hierarchy(skeleton, path, joints[0].line)
    channels, decimals = _parse_rows(data, motion, skeleton, path, progress)
    del data  # before the Clip copies the channels: the peak stays file + 2 channel arrays
    return _build(joints, skeleton, motion, channels, decimals, path)


def _check_written_hierarchy(skeleton: Skeleton, path: str | None, line: int) -> None:
    """Refuse a hierarchy that the writer would write over MAX_HIERARCHY_BYTES (indented, each
    OFFSET and CHANNELS line written, names in UTF-8): every clip read can be written and read
    back (only a large hierarchy can grow past the limit: limits.WRITTEN_HIERARCHY_CHECK_BYTES)."""
    from solver.files.bvh_writer import hierarchy_bytes

    try:
        size = hierarchy_bytes(skeleton)
    except ValueError:  # a name the writer refuses: writing it says so
        return
    if size > limits.MAX_HIERARCHY_BYTES:
        raise BVHError(
            f"the hierarchy as DefMove writes it (indented, every OFFSET and CHANNELS line, names "
            f"in UTF-8) would take {size:,} bytes, over the limit of "
            f"{limits.MAX_HIERARCHY_BYTES:,} bytes (16 MiB)",
            path,
            line,
        )


def _decode(data: bytes) -> str:
    """The hierarchy's text: UTF-8, a byte that is not part of a UTF-8 character read as
    latin-1 (old exporters wrote names in a legacy code page), so one legacy name does not
    change how the file's other names read."""
    return data.decode("utf-8", errors=_LATIN1_FALLBACK)


def _latin1_fallback(exc: UnicodeError) -> tuple[str, int]:
    if not isinstance(exc, UnicodeDecodeError):
        raise exc
    return exc.object[exc.start : exc.end].decode("latin-1"), exc.end


_LATIN1_FALLBACK = "defmove-latin1-fallback"
codecs.register_error(_LATIN1_FALLBACK, _latin1_fallback)


def _line_of(data: bytes | str, index: int) -> int:
    newline = b"\n" if isinstance(data, bytes) else "\n"
    return data.count(newline, 0, index) + 1  # type: ignore[arg-type]


def _show_bytes(value: bytes, limit: int = 40) -> str:
    text = value.decode("utf-8", "replace")
    return repr(text if len(text) <= limit else text[:limit] + "...")


# --------------------------------------------------------------------------- hierarchy
def _lines(text: str) -> Iterator[tuple[int, str]]:
    """(1-based line number, stripped line) of the lines that are not blank, lazily: blank
    lines are skipped by the regex engine, and counted by str.count (16 MB of them took 8 s
    one by one)."""
    n, counted = 1, 0
    for m in _NON_BLANK_LINE.finditer(text):
        n += text.count("\n", counted, m.start())
        counted = m.start()
        yield n, m.group(1).rstrip()


def _tokenize(text: str) -> Iterator[tuple[str, int]]:
    """(token, line) pairs, lazily. ``ROOT name`` / ``JOINT name`` become one token
    'ROOT\\0name' since names may hold spaces; braces are tokens of their own even when glued to
    a word."""
    for n, stripped in _lines(text):
        head, _, rest = stripped.replace("\t", " ").partition(" ")
        if head.upper() in ("ROOT", "JOINT"):
            name = rest.strip().removesuffix("{").strip()  # "JOINT name {" is seen too
            yield f"{head.upper()}\0{name}", n
            if rest.rstrip().endswith("{"):
                yield "{", n
            continue
        for t in _HIERARCHY_TOKEN.finditer(stripped):
            yield t.group(), n


class _Tokens:
    def __init__(self, text: str, path: str | None, end_line: int):
        self._source = _tokenize(text)
        self._ahead: list[tuple[str, int]] = []  # peeked or pushed-back tokens, next one last
        self.path = path
        self.end_line = end_line

    def peek(self) -> tuple[str, int] | None:
        if not self._ahead:
            tok = next(self._source, None)
            if tok is None:
                return None
            self._ahead.append(tok)
        return self._ahead[-1]

    def advance(self) -> None:
        self._ahead.pop()

    def push_back(self, tok: tuple[str, int]) -> None:
        self._ahead.append(tok)

    def next(self, what: str) -> tuple[str, int]:
        tok = self.peek()
        if tok is None:
            # Running out inside a block means a '{' was never closed.
            kind = "unbalanced braces" if what.startswith("'}'") else "unexpected end of hierarchy"
            raise BVHError(f"{kind}: expected {what}", self.path, self.end_line)
        self.advance()
        return tok

    def expect(self, value: str, context: str) -> int:
        tok, line = self.next(f"'{value}' {context}")
        if tok != value:
            raise BVHError(f"expected '{value}' {context}, found {_show(tok)}", self.path, line)
        return line

    def same_line(self, line: int) -> list[str]:
        """The remaining tokens on `line` (consumed); more than _MAX_LINE_TOKENS is an error."""
        out = []
        while (tok := self.peek()) is not None and tok[1] == line and tok[0] not in ("{", "}"):
            if len(out) == _MAX_LINE_TOKENS:
                raise self.error(f"more than {_MAX_LINE_TOKENS} words on one line", line)
            out.append(tok[0])
            self.advance()
        return out

    def error(self, message: str, line: int) -> BVHError:
        return BVHError(message, self.path, line)


def _show(token: str, limit: int = 40) -> str:
    kind, sep, name = token.partition("\0")
    text = f"{kind} {name}" if sep else token
    if len(text) > limit:
        text = text[:limit] + "..."
    return f"'{text}'" if sep else repr(text)


def _parse_hierarchy(text: str, path: str | None) -> list[JointDecl]:
    end_line = _line_of(text, len(text))
    ts = _Tokens(text, path, end_line)
    tok = ts.peek()
    if tok is None or tok[0].upper() != "HIERARCHY":
        found = "nothing" if tok is None else _show(tok[0])
        raise BVHError(
            f"expected 'HIERARCHY' at the start, found {found}", path, tok[1] if tok else 1
        )
    ts.advance()
    joints: list[JointDecl] = []
    seen: dict[str, int] = {}
    sites = [0]
    while (tok := ts.peek()) is not None:
        word, line = tok
        if word == "}":
            raise ts.error("unbalanced braces: '}' with no open block", line)
        if not word.startswith("ROOT\0"):
            raise ts.error(f"expected 'ROOT' or 'MOTION', found {_show(word)}", line)
        _parse_joint(ts, joints, seen, sites, parent=-1)
    if not joints:
        raise BVHError("the hierarchy declares no ROOT", path, end_line)
    return joints


def _parse_joint(
    ts: _Tokens, joints: list[JointDecl], seen: dict[str, int], sites: list[int], parent: int
) -> None:
    """One ROOT block with everything under it. An explicit stack of open joints (not
    recursion), its depth bounded by `limits.MAX_DEPTH`."""
    stack = [_open_joint(ts, joints, seen, parent)]
    while stack:
        decl = joints[stack[-1]]
        word, wline = ts.next(f"'}}' closing {_show(decl.name)} (opened at line {decl.line})")
        upper = word.upper()
        if word == "}":
            stack.pop()
        elif upper == "OFFSET":
            if decl.offset is not None:
                raise ts.error(f"second OFFSET in joint {_show(decl.name)}", wline)
            decl.offset = _offset(ts, wline)
        elif upper == "CHANNELS":
            if decl.channels_line:
                raise ts.error(f"second CHANNELS in joint {_show(decl.name)}", wline)
            decl.channels = _channels(ts, wline, decl.name)
            decl.channels_line = wline
        elif word.startswith("JOINT\0"):
            if len(stack) >= limits.MAX_DEPTH:
                raise ts.error(
                    f"joints nested deeper than the limit of {limits.MAX_DEPTH:,} levels", wline
                )
            ts.push_back((word, wline))
            stack.append(_open_joint(ts, joints, seen, stack[-1]))
        elif upper == "END":
            site = ts.same_line(wline)
            if [w.upper() for w in site] != ["SITE"]:
                found = " ".join(["End", *site])
                raise ts.error(f"expected 'End Site', found {_show(found)}", wline)
            decl.end_sites.append(_end_site(ts, wline, sites))
        elif upper == "ENDSITE":
            decl.end_sites.append(_end_site(ts, wline, sites))
        elif word.startswith("ROOT\0"):
            raise ts.error(f"ROOT inside joint {_show(decl.name)} (missing '}}' before it?)", wline)
        else:
            raise ts.error(f"unexpected {_show(word)} in joint {_show(decl.name)}", wline)


def _open_joint(ts: _Tokens, joints: list[JointDecl], seen: dict[str, int], parent: int) -> int:
    """Read ``ROOT name {`` / ``JOINT name {``; append its declaration and return its index."""
    word, line = ts.next("a joint")
    kind, _, name = word.partition("\0")
    if not name:
        raise ts.error(f"{kind} without a name", line)
    if len(name) > limits.MAX_NAME_CHARS:
        raise ts.error(
            f"joint name of {len(name):,} characters: the limit is {limits.MAX_NAME_CHARS:,}", line
        )
    if name in seen:
        raise ts.error(
            f"duplicate joint name {_show(name)} (first declared at line {seen[name]})", line
        )
    if len(joints) >= limits.MAX_JOINTS:
        raise ts.error(f"more joints than the limit of {limits.MAX_JOINTS:,}", line)
    seen[name] = line
    joints.append(JointDecl(name=name, parent=parent, line=line))
    ts.expect("{", f"after {kind} {name[:40]}")
    return len(joints) - 1


def _end_site(ts: _Tokens, line: int, sites: list[int]) -> tuple[float, float, float]:
    if sites[0] >= limits.MAX_END_SITES:
        raise ts.error(f"more End Sites than the limit of {limits.MAX_END_SITES:,}", line)
    sites[0] += 1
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
    if len(text) > limits.MAX_NUMBER_CHARS or not _NUMBER.fullmatch(text):
        what = "number too long" if _NUMBER.fullmatch(text) else "not a number"
        raise ts.error(f"{what}: {_show(text)}", line)
    value = float(text)
    if not abs(value) <= limits.MAX_ABS_BVH_NUMBER:
        bound = limits.MAX_ABS_BVH_NUMBER
        raise ts.error(f"number out of range: {_show(text)} (the limit is ±{bound:g})", line)
    return value


def _channels(ts: _Tokens, line: int, joint: str) -> tuple[str, ...]:
    words = ts.same_line(line)
    if not words or not _INTEGER.fullmatch(words[0]):
        found = _show(words[0]) if words else "nothing"
        raise ts.error(f"CHANNELS needs a count, found {found}", line)
    names = words[1:]
    digits = words[0].lstrip("+-").lstrip("0")
    count = int(words[0]) if len(digits) <= 3 else None  # bounded before conversion
    if count is None or not 0 <= count <= limits.MAX_CHANNELS_PER_JOINT:
        raise ts.error(
            f"CHANNELS count {_show(words[0])}: a joint has 0 to "
            f"{limits.MAX_CHANNELS_PER_JOINT} channels",
            line,
        )
    if count != len(names):
        raise ts.error(f"CHANNELS says {count} but lists {len(names)} channel names", line)
    out = []
    for n in names:
        canonical = _CHANNEL_BY_LOWER.get(n.lower())
        if canonical is None:
            raise ts.error(
                f"unknown channel {_show(n)} (expected one of {', '.join(CHANNEL_NAMES)})", line
            )
        if canonical in out:
            raise ts.error(f"channel {canonical} listed twice for joint {_show(joint)}", line)
        out.append(canonical)
    return tuple(out)


# --------------------------------------------------------------------------- motion
def _parse_motion_header(data: bytes, start: int, motion_line: int, path: str | None) -> MotionDecl:
    """Read ``Frames:`` and ``Frame Time:`` (either order) after the MOTION line at `start`."""
    frames: int | None = None
    frames_line = 0
    frame_time_text: str | None = None
    line_no = motion_line
    pos = start + 1 if data.startswith(b"\n", start) else start
    while frames is None or frame_time_text is None:
        missing = "Frames:" if frames is None else "Frame Time:"
        if pos >= len(data):
            raise BVHError(f"missing '{missing}' after MOTION", path, line_no)
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        line_no += 1
        # A header line longer than the limit is judged by its beginning (never copied whole).
        long = end - pos > limits.MAX_HEADER_LINE_BYTES
        line = data[pos : min(end, pos + limits.MAX_HEADER_LINE_BYTES)].strip()
        pos = end + 1
        if not line:
            continue
        if (m := _FRAMES.match(line)) and frames is None:
            value = m.group(1).strip()
            if long and _INTEGER_BYTES.fullmatch(value):
                raise BVHError(
                    f"'Frames:' {_show_bytes(value)} is over the limit of "
                    f"{limits.MAX_FRAMES:,} frames",
                    path,
                    line_no,
                )
            frames = _frames_value(value + (b"..." if long else b""), path, line_no)
            frames_line = line_no
        elif (m := _FRAME_TIME.match(line)) and frame_time_text is None:
            value = m.group(1).strip()
            frame_time_text = _frame_time_value(value + (b"..." if long else b""), path, line_no)
        elif long:
            raise BVHError(
                f"missing '{missing}' after MOTION (found a line of {end - pos + 1:,} bytes)",
                path,
                line_no,
            )
        else:
            raise BVHError(
                f"missing '{missing}' after MOTION (found {_show_bytes(line)})", path, line_no
            )
    return MotionDecl(frames, frames_line, frame_time_text, pos, line_no + 1)


def _frames_value(value: bytes, path: str | None, line: int) -> int:
    if not _INTEGER_BYTES.fullmatch(value):
        raise BVHError(f"'Frames:' needs a whole number, found {_show_bytes(value)}", path, line)
    if value.startswith(b"-") and value.strip(b"-0"):
        text = value.decode("ascii")
        raise BVHError(f"negative frame count {text[:40]}", path, line)
    digits = value.lstrip(b"+-").lstrip(b"0")
    if len(digits) > len(str(limits.MAX_FRAMES)) or int(digits or b"0") > limits.MAX_FRAMES:
        raise BVHError(
            f"'Frames:' {_show_bytes(value)} is over the limit of {limits.MAX_FRAMES:,} frames",
            path,
            line,
        )
    return int(digits or b"0")


def _frame_time_value(value: bytes, path: str | None, line: int) -> str:
    if len(value) > limits.MAX_NUMBER_CHARS or not _NUMBER_BYTES.fullmatch(value):
        raise BVHError(f"'Frame Time:' needs a number, found {_show_bytes(value)}", path, line)
    text = value.decode("ascii")
    seconds = float(text)
    if not seconds > 0:
        raise BVHError(f"frame time must be positive, found {text}", path, line)
    if not limits.MIN_FRAME_TIME <= seconds <= limits.MAX_FRAME_TIME:
        raise BVHError(
            f"frame time {text} s is outside the limits [{limits.MIN_FRAME_TIME:g}, "
            f"{limits.MAX_FRAME_TIME:g}] s",
            path,
            line,
        )
    return text


def _row_limits(skeleton: Skeleton) -> tuple[int, str]:
    """The most rows a clip of this skeleton may have, and the limit that says so."""
    C, J = skeleton.n_channels, skeleton.n_joints
    candidates = [(limits.MAX_FRAMES, f"the limit of {limits.MAX_FRAMES:,} frames")]
    if C:
        candidates.append(
            (
                limits.MAX_VALUES // C,
                f"the limit of {limits.MAX_VALUES:,} frames × channels ({C} channels)",
            )
        )
    candidates.append(
        (
            limits.MAX_JOINT_FRAMES // J,
            f"the limit of {limits.MAX_JOINT_FRAMES:,} frames × joints ({J} joints)",
        )
    )
    return min(candidates)


def _parse_rows(
    data: bytes,
    motion: MotionDecl,
    skeleton: Skeleton,
    path: str | None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, int | None]:
    """Motion rows -> (F, C) float array and the printed precision (None: exponent notation).

    Chunks of a few MB (whole lines) are checked and converted one at a time into one array, so
    the work and the memory stay linear in the file's size."""
    C = skeleton.n_channels
    max_rows, limit_text = _row_limits(skeleton)
    row_limit = limits.MAX_ROW_BYTES_PER_VALUE * C + limits.ROW_SLACK_BYTES
    chunk_bytes = max(_CHUNK_BYTES, 2 * row_limit)
    end = len(data)
    pos, line_no = motion.rows_start, motion.first_row_line
    capacity = min(max_rows, data.count(b"\n", pos) + 1) if C else 0
    out = np.empty((capacity, C)) if C else None
    rows = 0
    decimals: int | None = 0
    while pos < end:
        stop = min(pos + chunk_bytes, end)
        if stop < end:
            last = data.rfind(b"\n", pos, stop)
            if last < 0:  # one line longer than a chunk: far longer than any row may be
                nl = data.find(b"\n", stop)
                length = (end if nl < 0 else nl) - pos
                raise _row_too_long(length, row_limit, C, path, line_no)
            stop = last + 1
        chunk = data[pos:stop]
        n_rows, chunk_decimals = _check_chunk(chunk, C, row_limit, line_no, path)
        if n_rows:
            if rows + n_rows > max_rows:
                raise BVHError(
                    f"more motion rows than {limit_text}",
                    path,
                    _nth_row_line(chunk, max_rows - rows, line_no),
                )
            try:
                values = np.loadtxt(io.BytesIO(chunk), dtype=float, comments=None, ndmin=2)
            except ValueError:
                raise _bad_token(chunk, line_no, path) from None
            _check_values(values, chunk, line_no, path)
            out[rows : rows + n_rows] = values  # type: ignore[index]
            rows += n_rows
            decimals = (
                None
                if decimals is None or chunk_decimals is None
                else max(decimals, chunk_decimals)
            )
        line_no += chunk.count(b"\n")
        pos = stop
        if progress is not None:
            progress(pos - motion.rows_start, end - motion.rows_start)
    if C == 0:
        frames = motion.frames_declared
        if frames > max_rows:
            raise BVHError(f"'Frames:' {frames:,} is over {limit_text}", path, motion.frames_line)
        return np.zeros((frames, 0)), None
    if rows == 0:
        return np.zeros((0, C)), None
    return out[:rows], decimals  # type: ignore[index]


def _row_too_long(length: int, row_limit: int, C: int, path: str | None, line: int) -> BVHError:
    return BVHError(
        f"motion row of {length:,} bytes: the limit for {C} channels is {row_limit:,} bytes",
        path,
        line,
    )


def _nth_row_line(chunk: bytes, n: int, first_line: int) -> int:
    """Line of the n-th (0-based) non-blank line of `chunk`."""
    k = 0
    for i, line in enumerate(chunk.split(b"\n")):
        if line.strip():
            if k == n:
                return first_line + i
            k += 1
    return first_line  # pragma: no cover


def _check_chunk(
    chunk: bytes, C: int, row_limit: int, first_line: int, path: str | None
) -> tuple[int, int | None]:
    """Characters, row lengths and values per row of whole lines; (rows, decimals)."""
    if chunk.translate(None, _MOTION_CHARS):
        bad = _MOTION_BAD_CHAR.search(chunk)
        assert bad is not None
        line = first_line + chunk.count(b"\n", 0, bad.start())
        token = _token_at(chunk, bad.start())
        if token.lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise BVHError(f"non-finite motion value {token!r}", path, line)
        raise BVHError(f"non-numeric motion value {_show(token)}", path, line)
    b = np.frombuffer(chunk, dtype=np.uint8)
    newline = b == 10
    newlines = np.flatnonzero(newline)
    line_starts = np.concatenate(([0], newlines + 1))
    line_ends = np.append(newlines, b.size)
    long_lines = np.flatnonzero(line_ends - line_starts > row_limit)
    if long_lines.size:
        k = int(long_lines[0])
        length = int(line_ends[k] - line_starts[k])
        raise _row_too_long(length, row_limit, C, path, first_line + k)
    is_ws = newline | (b == 32) | (b == 9)
    starts = np.flatnonzero(~is_ws & np.concatenate(([True], is_ws[:-1])))  # value starts
    # 0-based line (within the chunk) of each value = how many newlines precede it.
    counts = np.bincount(np.searchsorted(newlines, starts), minlength=newlines.size + 1)
    used = np.flatnonzero(counts)  # blank lines (trailing ones, mostly) are skipped
    wrong = used[counts[used] != C]
    if wrong.size:
        k = int(wrong[0])
        got = int(counts[k])
        what = "short" if got < C else "long"
        raise BVHError(f"{what} motion row: {got} values, expected {C}", path, first_line + k)
    return int(used.size), _decimals(b, is_ws) if used.size else 0


def _check_values(values: np.ndarray, chunk: bytes, first_line: int, path: str | None) -> None:
    """Every value finite and within the limit; the first that is not names its line."""
    bad = ~(np.abs(values) <= limits.MAX_ABS_BVH_NUMBER)  # NaN compares False too
    if not bad.any():
        return
    k, col = (int(i) for i in np.argwhere(bad)[0])
    rows = [(i, line) for i, line in enumerate(chunk.split(b"\n")) if line.strip()]
    i, line = rows[k]
    token = _show(line.split()[col].decode("ascii"))
    raise BVHError(
        f"motion value out of range {token} (the limit is ±{limits.MAX_ABS_BVH_NUMBER:g})",
        path,
        first_line + i,
    )


def _bad_token(chunk: bytes, first_line: int, path: str | None) -> BVHError:
    """Slow path, errors only: the first value of `chunk` that is not a number."""
    for k, line in enumerate(chunk.split(b"\n")):
        for token in line.split():
            if not _NUMBER_BYTES.fullmatch(token):
                shown = _show(token.decode("ascii"))
                return BVHError(f"non-numeric motion value {shown}", path, first_line + k)
    return BVHError("unreadable motion values", path, first_line)  # pragma: no cover


def _token_at(body: bytes, index: int) -> str:
    start = max(body.rfind(c, 0, index) for c in (b" ", b"\t", b"\n"))
    ends = [e for e in (body.find(c, index) for c in (b" ", b"\t", b"\n")) if e >= 0]
    token = body[start + 1 : min(ends) if ends else len(body)]
    return token[:80].decode("utf-8", "replace")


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
def _skeleton(decls: list[JointDecl], path: str | None) -> Skeleton:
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
        return Skeleton(joints)
    except ValueError as e:  # the parser checks all of these; this is a safety net
        raise BVHError(f"invalid hierarchy: {e}", path) from None


def _build(
    decls: list[JointDecl],
    skeleton: Skeleton,
    motion: MotionDecl,
    channels: np.ndarray,
    decimals: int | None,
    path: str | None,
) -> Clip:
    warnings: list[str] = []
    missing = [d.name for d in decls if d.offset is None]
    if missing:
        shown = ", ".join(_show(n) for n in missing[:10]) + (", ..." if len(missing) > 10 else "")
        warnings.append(f"no OFFSET for joint(s) {shown}: using 0 0 0")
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
