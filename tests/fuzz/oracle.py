"""What a fuzzed input must do: be refused with the project's error, or be handled, finitely.

`check_bvh`, `check_set` and `check_apply` run one input in process and return None when it
behaves, or a `Finding`: a crash (any exception but the project's refusal, or a refusal without
its file and place), a hang (longer than the time budget), or a non-finite output (a clip, an
error or a report with NaN or an infinity). The CI tests assert None; `scripts/fuzz` minimizes
and writes every finding under fuzz-findings/.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
import traceback
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from solver import limits
from solver.errors import BVHError, ConstraintSetError, InputError, NonFiniteOutputError

# An input up to 10 MB is refused or read well within this (issue 9: a few seconds); a larger
# one gets as many times this as it has 10 MB (the work is linear). Beyond it the case hangs.
TIME_BUDGET_S = 10.0
MAX_MESSAGE_CHARS = 2_000
# How much slower the code runs here than in a plain interpreter (scripts/fuzz sets it under
# atheris' coverage instrumentation, and replays a candidate hang in a plain interpreter).
SLOWDOWN = 1.0


@dataclass(frozen=True)
class Finding:
    kind: str  # "crash", "hang", "nonfinite", "message"
    signature: str  # what stays the same while the input is minimized
    detail: str


def _crash(exc: BaseException) -> Finding:
    tb = traceback.extract_tb(exc.__traceback__)
    own = [f for f in tb if "/solver/" in f.filename] or tb
    where = f"{Path(own[-1].filename).name}:{own[-1].lineno}" if own else "?"
    detail = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return Finding("crash", f"crash {type(exc).__name__} at {where}", detail)


def _bad_message(exc: InputError, path: str, what: str) -> Finding | None:
    text = str(exc)
    if exc.path != path or not text.startswith(path):
        return Finding("message", f"message without the file ({what})", text[:500])
    if len(text) > MAX_MESSAGE_CHARS:
        return Finding("message", f"message too long ({what})", text[:500])
    if isinstance(exc, BVHError) and exc.line is None and "too large" not in text:
        return Finding("message", "BVH message without a line", text[:500])
    return None


STOPPED = object()


def _step(
    fn, size: int, name: str, what: str, doing: str, refusing: str
) -> tuple[Any, Finding | None]:
    """`fn()` judged: (its value, None) when it returns within the budget of an input of `size`
    bytes; else (STOPPED, what it found): a ConstraintSetError is a refusal, whose message must
    name `name` (`what` says which step refused), another exception a crash, and past the
    budget a hang (`doing`, or `refusing` when it was refused)."""
    t0 = time.perf_counter()
    try:
        value = fn()
    except ConstraintSetError as exc:
        seconds = time.perf_counter() - t0
        if seconds > budget(size):
            return STOPPED, _hang(seconds, refusing)
        return STOPPED, _bad_message(exc, name, what)
    except Exception as exc:
        return STOPPED, _crash(exc)
    seconds = time.perf_counter() - t0
    if seconds > budget(size):
        return STOPPED, _hang(seconds, doing)
    return value, None


def budget(size: int) -> float:
    """Seconds an input of `size` bytes may take: linear beyond 10 MB."""
    return SLOWDOWN * TIME_BUDGET_S * max(1.0, size / 10e6)


def _hang(seconds: float, what: str) -> Finding:
    return Finding("hang", f"hang ({what})", f"{what} took {seconds:.1f} s")


@cache
def _work_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="defmove-fuzz-"))


# ----------------------------------------------------------------------------- BVH
def check_bvh(data: bytes) -> Finding | None:
    """read_bvh of `data`: a BVHError naming the file and line, or a finite clip within the
    limits that the writer writes and the reader reads back to the same values."""
    from solver.files.bvh import format_bvh, parse_bvh, read_bvh

    path = _work_dir() / "fuzz.bvh"
    path.write_bytes(data)
    t0 = time.perf_counter()
    try:
        clip = read_bvh(path)
    except BVHError as exc:
        seconds = time.perf_counter() - t0
        if seconds > budget(len(data)):
            return _hang(seconds, "refusing a BVH")
        found = _bad_message(exc, str(path), "BVH")
        if found is None and exc.line is not None:
            lines = data.count(b"\n") + data.count(b"\r") + 1
            if not 1 <= exc.line <= lines:
                found = Finding("message", "BVH line out of the file", str(exc)[:500])
        return found
    except Exception as exc:  # anything else is a finding
        return _crash(exc)
    seconds = time.perf_counter() - t0
    if seconds > budget(len(data)):
        return _hang(seconds, "reading a BVH")
    ch = clip.channels
    if not np.isfinite(ch).all() or not math.isfinite(clip.frame_time):
        return Finding("nonfinite", "non-finite clip read", repr(ch[~np.isfinite(ch)][:5]))
    if ch.size and np.abs(ch).max() > limits.MAX_ABS_BVH_NUMBER:
        return Finding("crash", "value beyond the limit accepted", repr(np.abs(ch).max()))
    if clip.n_frames * max(1, clip.skeleton.n_channels) > limits.MAX_VALUES * 1.0001 + 1:
        return Finding("crash", "frames x channels beyond the limit accepted", str(ch.shape))
    if clip.n_frames * clip.skeleton.n_joints > limits.MAX_JOINT_FRAMES:
        return Finding("crash", "frames x joints beyond the limit accepted", str(ch.shape))
    try:
        text = format_bvh(clip)
        again = parse_bvh(text, "again.bvh")
    except Exception as exc:
        return _crash(exc)
    if not np.array_equal(again.channels, clip.channels):
        return Finding("crash", "round trip changed the values", "")
    if again.skeleton.names != clip.skeleton.names:
        return Finding("crash", "round trip changed the names", "")
    if [(j.offset, j.end_sites) for j in again.skeleton.joints] != [
        (j.offset, j.end_sites) for j in clip.skeleton.joints
    ]:
        return Finding("crash", "round trip changed the offsets", "")
    if again.frame_time != clip.frame_time:
        return Finding("crash", "round trip changed the frame time", "")
    return None


# ----------------------------------------------------------------------------- sets
@cache
def demo_clip():
    """The demo dance, cut to 40 frames so that a solve in a fuzz test takes milliseconds."""
    from solver.files.bvh import read_bvh
    from tests.fuzz.mutators import RESOURCES

    clip = read_bvh(RESOURCES / "demo_dance.bvh")
    return clip.with_channels(clip.channels[120:160])


def check_set(text: str, bind: bool = True) -> Finding | None:
    """parse_constraint_set of `text`: a ConstraintSetError naming the file, or a set that dumps
    and reads back to itself and binds to the demo clip (or is refused with a path)."""
    from solver.sets.binding import bind_constraint_set
    from solver.sets.io import dump_constraint_set, parse_constraint_set, round_timings

    name = "fuzz.json"
    read = lambda: parse_constraint_set(text, name)  # noqa: E731
    cset, found = _step(read, len(text), name, "set", "reading a set", "refusing a set")
    if cset is STOPPED:
        return found
    try:
        again = parse_constraint_set(dump_constraint_set(cset), name)
    except Exception as exc:
        return _crash(exc)
    # Saving rounds goal timings to the microsecond (and changes nothing else); once saved, a
    # set round-trips exactly.
    if again != round_timings(cset) or parse_constraint_set(dump_constraint_set(again)) != again:
        return Finding("crash", "set round trip changed the set", "")
    if not bind:
        return None
    bind = lambda: bind_constraint_set(cset, demo_clip(), path=name)  # noqa: E731
    return _step(bind, len(text), name, "binding", "binding a set", "refusing to bind a set")[1]


def _strict_json(text: str) -> Any:
    def refuse(name: str) -> Any:
        raise ValueError(f"{name} in the report")

    return json.loads(text, parse_constant=refuse)


def check_apply(text: str, clip: Any = None) -> Finding | None:
    """The apply pipeline in process (bind, solve, check, format, report) on `clip` (default:
    the cut demo clip): a refusal, or finite outputs and a strict-JSON report."""
    from solver.cli.report import check_finite_result, dump_report, edit_report
    from solver.files.bvh import format_bvh, parse_bvh
    from solver.ik.edit import edit_clip
    from solver.sets.binding import bind_constraint_set
    from solver.sets.io import parse_constraint_set

    clip = demo_clip() if clip is None else clip
    name = "fuzz.json"
    t0 = time.perf_counter()
    try:
        cset = parse_constraint_set(text, name)
        bound = bind_constraint_set(cset, clip, path=name)
    except InputError as exc:
        return _bad_message(exc, name, "set")
    except Exception as exc:
        return _crash(exc)
    try:
        result = edit_clip(clip, bound)
        check_finite_result(result, "clip.bvh", name)
        out = format_bvh(result.clip)
        report = dump_report(
            edit_report(clip, result.clip, bound, result.errors, result.solve_seconds)
        )
    except NonFiniteOutputError as exc:
        return Finding("nonfinite", f"non-finite solve ({exc.where})", str(exc)[:500])
    except Exception as exc:
        return _crash(exc)
    seconds = time.perf_counter() - t0
    if seconds > 6 * TIME_BUDGET_S:
        return _hang(seconds, "applying a set")
    try:
        again = parse_bvh(out, "out.bvh")
        _strict_json(report)
    except Exception as exc:
        return Finding("nonfinite", f"output not readable: {type(exc).__name__}", str(exc)[:500])
    if not np.isfinite(again.channels).all():
        return Finding("nonfinite", "non-finite output clip", "")
    return None


def write_reproducer(folder: Path, target: str, data: bytes, finding: Finding) -> Path:
    """`folder`/<kind>-<hash>.<ext> holding the input, and a .txt beside it saying what failed."""
    import hashlib

    folder.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha1(finding.signature.encode() + data).hexdigest()[:12]
    ext = {"bvh": "bvh", "set": "json", "apply": "json"}[target]
    base = folder / f"{finding.kind}-{target}-{digest}"
    base.with_suffix(f".{ext}").write_bytes(data)
    note = (
        f"target: {target}\nkind: {finding.kind}\nsignature: {finding.signature}\n"
        f"size: {len(data)} bytes\n\n{finding.detail}\n"
    )
    base.with_suffix(".txt").write_text(note, encoding="utf-8")
    return base.with_suffix(f".{ext}")


def as_bytes(text: str) -> bytes:
    return text.encode("utf-8", "surrogatepass")


def from_bytes(data: bytes) -> str:
    return data.decode("utf-8", "surrogatepass")


def env_flag(name: str) -> bool:
    return os.environ.get(name, "") not in ("", "0")
