"""BVH writer: the hierarchy as the skeleton holds it, the motion at the source's precision.

Output is canonical: '\\n' line endings, tab indentation, ``End Site``, one value separator.
What the file *means* is kept: names, parents, offsets (shortest text that reads back as the same
float), channel lists and orders, End Sites, several ROOTs, the frame count and the frame time
exactly as the source wrote it. Channel values are printed with ``Clip.decimals`` decimals (the
source's precision), or as the shortest exact representation when that is None, so an unchanged
clip reads back to identical floats.
"""

from __future__ import annotations

import os

import numpy as np

from solver.clip import Clip
from solver.files.atomic import atomic_write_text
from solver.skeleton import Skeleton

# Decimals at least of an edited frame's values (1e-6 of a unit: a micrometre in metres).
EDIT_DECIMALS = 6
# Lines are indented one tab per level down to this depth, no further: real rigs are at most a
# dozen levels deep and are written exactly as before, while a deep chain (10,000 joints) is
# written in a size linear in its joints instead of quadratic (251 MB for 0.5 MB read).
MAX_INDENT = 32


def write_bvh(clip: Clip, path: str | os.PathLike[str]) -> None:
    """Write `clip` to `path` atomically (a failed write leaves any existing file untouched)."""
    atomic_write_text(path, format_bvh(clip))


def format_bvh(clip: Clip) -> str:
    """The BVH text of `clip` ('\\n' line endings, final newline)."""
    channels = clip.channels
    if not np.isfinite(channels).all():
        f, c = np.argwhere(~np.isfinite(channels))[0]
        raise ValueError(f"channel value {channels[f, c]} (frame {f}, column {c}) is not finite")
    parts = ["HIERARCHY"]
    order = _hierarchy(clip.skeleton, parts)
    if order != list(range(clip.skeleton.n_joints)):
        # Joints listed out of depth-first order: the file's columns follow the written order.
        channels = channels[:, [c for j in order for c in clip.skeleton.columns(j)]]
    parts.append("MOTION")
    parts.append(f"Frames: {clip.n_frames}")
    parts.append(f"Frame Time: {_frame_time_text(clip)}")
    if clip.n_frames:
        parts.append(_rows(channels, clip.decimals))
    return "\n".join(parts) + "\n"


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
        out.append(f"{tab}{'ROOT' if spec.parent < 0 else 'JOINT'} {spec.name}")
        out.append(f"{tab}{{")
        out.append(f"{inner}OFFSET {_vector(spec.offset)}")
        out.append(f"{inner}CHANNELS {' '.join([str(len(spec.channels)), *spec.channels])}")
        order.append(j)
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))
    return order


def _vector(v: tuple[float, float, float]) -> str:
    # Positional shortest-unique digits: reads back as the same float, never in exponent form.
    return " ".join(np.format_float_positional(float(x), unique=True, trim="-") for x in v)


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
