"""BVH writer: the hierarchy as the skeleton holds it, the motion at the source's precision.

Output is canonical: '\\n' line endings, tab indentation, ``End Site``, one value separator.
What the file *means* is kept: names, parents, offsets (shortest text that reads back as the same
float), channel lists and orders, End Sites, several ROOTs, the frame count and the frame time
exactly as the source wrote it. Channel values are printed with ``Clip.decimals`` decimals (the
source's precision), or as the shortest exact representation when that is None, so an unchanged
clip reads back to identical floats.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator

import numpy as np

from solver import limits
from solver.clip import Clip
from solver.files.atomic import atomic_write_chunks
from solver.skeleton import Skeleton

# Decimals at least of an edited frame's values (1e-6 of a unit: a micrometre in metres).
EDIT_DECIMALS = 6
# Lines are indented one tab per level down to this depth, no further: real rigs are at most a
# dozen levels deep and are written exactly as before, while a deep chain (10,000 joints) is
# written in a size linear in its joints instead of quadratic (251 MB for 0.5 MB read).
MAX_INDENT = 32
# Values of motion rows formatted at a time: about 2 MB of text, 8 MB of Python floats.
ROW_CHUNK_VALUES = 1 << 18
# What is written is always read back by our reader (solver.limits): a source printed with
# more decimals than this (the reader takes hundreds in one value, and the source's precision
# applies to every value) is written in the shortest exact form, so that no value takes more
# than limits.MAX_WRITTEN_VALUE_CHARS characters (±1e9 with 12 decimals, or a double's repr).
MAX_FIXED_DECIMALS = 12
# OFFSET numbers longer than this in positional form are written in exponent form.
MAX_POSITIONAL_CHARS = 32


def write_bvh(
    clip: Clip,
    path: str | os.PathLike[str],
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Write `clip` to `path` atomically (a failed write leaves any existing file untouched).

    The text is formatted and written a chunk of rows at a time, never held whole: the writer's
    memory is a few MB over the clip whatever its length (the whole text of a 100,000-frame
    clip was some 8 times its channel array in Python strings). `progress(rows, total)`, when
    given, is called after each chunk is written, with the rows written so far."""
    atomic_write_chunks(path, bvh_file_chunks(clip, progress))


def bvh_file_chunks(
    clip: Clip, progress: Callable[[int, int], None] | None = None
) -> Iterator[bytes]:
    """The UTF-8 bytes of `clip`'s BVH file, the header then a chunk of rows at a time, for an
    atomic write (`write_bvh`; an edit's output and report written together). The hierarchy is
    checked here, before the first chunk is asked for. `progress(rows, total)` as `write_bvh`'s,
    called once each chunk has been taken."""
    total = clip.n_frames
    step = _rows_per_chunk(clip.skeleton.n_channels)
    chunks = bvh_chunks(clip)  # checked before the file is opened

    def encoded() -> Iterator[bytes]:
        yield next(chunks).encode("utf-8")  # the header
        for k, chunk in enumerate(chunks, 1):
            yield chunk.encode("utf-8")
            if progress is not None:
                progress(min(k * step, total), total)

    return encoded()


def format_bvh(clip: Clip) -> str:
    """The BVH text of `clip` ('\\n' line endings, final newline)."""
    return "".join(bvh_chunks(clip))


def bvh_chunks(clip: Clip) -> Iterator[str]:
    """The BVH text of `clip` in pieces (the header, then rows of about ROW_CHUNK_VALUES values
    each), whose concatenation is `format_bvh`'s text. The checks (finite values, writable
    names) run before the first piece is returned: a clip that cannot be written fails here."""
    channels = clip.channels
    _check_values(channels)
    parts = ["HIERARCHY"]
    order = _hierarchy(clip.skeleton, parts)
    columns = None
    if order != list(range(clip.skeleton.n_joints)):
        # Joints listed out of depth-first order: the file's columns follow the written order.
        columns = np.array([c for j in order for c in clip.skeleton.columns(j)], dtype=np.intp)
    parts.append("MOTION")
    parts.append(f"Frames: {clip.n_frames}")
    parts.append(f"Frame Time: {_frame_time_text(clip)}")
    head = "\n".join(parts) + "\n"
    decimals = clip.decimals
    if decimals is not None and decimals > MAX_FIXED_DECIMALS:
        decimals = None
    return itertools.chain((head,), _row_chunks(channels, columns, decimals))


def hierarchy_bytes(skeleton: Skeleton) -> int:
    """The size in bytes of the hierarchy as `format_bvh` writes it (up to the MOTION line)."""
    parts = ["HIERARCHY"]
    _hierarchy(skeleton, parts)
    return sum(len(p.encode("utf-8")) + 1 for p in parts)


def _check_values(channels: np.ndarray) -> None:
    """Every value finite and within the reader's range (what is written can be read)."""
    step = _rows_per_chunk(channels.shape[1])
    for start in range(0, channels.shape[0], step):
        block = channels[start : start + step]
        bad = ~(np.abs(block) <= limits.MAX_ABS_BVH_NUMBER)  # NaN compares False too
        if bad.any():
            f, c = np.argwhere(bad)[0]
            what = "is not finite" if not np.isfinite(block[f, c]) else "is out of range"
            raise ValueError(
                f"channel value {block[f, c]} (frame {start + f}, column {c}) {what}: "
                f"BVH values lie within ±{limits.MAX_ABS_BVH_NUMBER:g}"
            )


def _rows_per_chunk(n_channels: int) -> int:
    return max(1, ROW_CHUNK_VALUES // max(n_channels, 1))


def _row_chunks(
    channels: np.ndarray, columns: np.ndarray | None, decimals: int | None
) -> Iterator[str]:
    """The motion rows, a chunk of rows at a time, each row ended by '\\n'."""
    step = _rows_per_chunk(channels.shape[1])
    for start in range(0, channels.shape[0], step):
        block = channels[start : start + step]
        if columns is not None:
            block = block[:, columns]
        yield _rows(block, decimals) + "\n"


def _frame_time_text(clip: Clip) -> str:
    text = clip.frame_time_text
    # The source's text wins unless the clip's frame time was changed since it was read.
    try:
        if text is not None and float(text) == clip.frame_time and "\n" not in text:
            return text.strip()
    except ValueError:
        pass
    return repr(float(clip.frame_time))


def _hierarchy(skeleton: Skeleton, out: list[str]) -> list[int]:
    """Append the ROOT blocks and return the joints in written (depth-first) order.

    An explicit stack, not recursion, so that any depth can be written; indentation stops
    growing at MAX_INDENT levels, so that the text's size stays linear in the joints.
    """
    order: list[int] = []
    children: list[list[int]] = [[] for _ in range(skeleton.n_joints)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[p].append(j)
    tabs = ["\t" * level for level in range(MAX_INDENT + 1)]
    stack = [(root, 0, False) for root in reversed(skeleton.roots)]
    while stack:
        j, depth, closing = stack.pop()
        spec = skeleton.joints[j]
        tab, inner, site_inner = (tabs[min(depth + k, MAX_INDENT)] for k in range(3))
        if closing:
            for site in spec.end_sites:
                out.append(f"{inner}End Site")
                out.append(f"{inner}{{")
                out.append(f"{site_inner}OFFSET {_vector(site)}")
                out.append(f"{inner}}}")
            out.append(f"{tab}}}")
            continue
        if not spec.name or spec.name != spec.name.strip() or "\n" in spec.name:
            raise ValueError(f"joint name {spec.name!r} cannot be written to BVH")
        keyword = "ROOT" if spec.parent < 0 else "JOINT"
        if spec.name.endswith("{"):  # "JOINT a{" reads as "a" and a brace: "JOINT a{ {"
            out.append(f"{tab}{keyword} {spec.name} {{")
        else:
            out.append(f"{tab}{keyword} {spec.name}")
            out.append(f"{tab}{{")
        out.append(f"{inner}OFFSET {_vector(spec.offset)}")
        out.append(f"{inner}CHANNELS {' '.join([str(len(spec.channels)), *spec.channels])}")
        order.append(j)
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))
    return order


def _vector(v: tuple[float, float, float]) -> str:
    return " ".join(map(_number, v))


def _number(x: float) -> str:
    # Positional shortest-unique digits, which read back as the same float; the exponent form
    # (repr, at most 24 characters) where positional would be longer than MAX_POSITIONAL_CHARS
    # (a tiny offset such as 1e-300 takes 300 digits: the hierarchy as written must stay within
    # the reader's limit; real rigs have offsets such as -0.0000000000000000635784429).
    text = np.format_float_positional(float(x), unique=True, trim="-")
    return text if len(text) <= MAX_POSITIONAL_CHARS else repr(float(x))


def _rows(channels: np.ndarray, decimals: int | None) -> str:
    """(F, C) values -> one text line per frame, values separated by single spaces.

    A row whose every value has at most `decimals` decimals (an unchanged frame) is printed at
    the source's precision; any other row (an edited frame) with at least EDIT_DECIMALS, so that
    a coarse source (integers, one decimal in metres) does not round the edit away.
    """
    rows = channels.tolist()  # Python floats: repr is shortest round-trip, '%' is correctly rounded
    if decimals is None:
        return "\n".join(" ".join(map(repr, row)) for row in rows)
    fmt = " ".join([f"%.{decimals}f"] * channels.shape[1])
    if decimals >= EDIT_DECIMALS:
        return "\n".join(fmt % tuple(row) for row in rows)
    fine = " ".join([f"%.{EDIT_DECIMALS}f"] * channels.shape[1])
    scaled = channels * 10.0**decimals
    at_source = np.all(np.abs(scaled - np.round(scaled)) <= 1e-9 * np.maximum(1.0, abs(scaled)), 1)
    return "\n".join(
        (fmt if ok else fine) % tuple(row) for row, ok in zip(rows, at_source, strict=True)
    )
