"""A motion clip: a skeleton, a frame time and an (F, C) array of BVH channel values."""

from __future__ import annotations

import contextlib
import contextvars
import logging
import weakref
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from solver.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Clip:
    """An immutable clip.

    `channels` (F, C): BVH channel values exactly as the file means them (positions in the
    file's units, rotations in degrees), columns in `skeleton` channel order. Frame i is at time
    ``i * frame_time``. `frame_time_text` is the frame time as written in the source file (kept
    verbatim on export); `decimals` the printed precision of the source's channel values (None:
    write the shortest exact representation); `source` the file it came from, if any.
    """

    skeleton: Skeleton
    channels: np.ndarray
    frame_time: float
    frame_time_text: str | None = None
    decimals: int | None = None
    source: str | None = None
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self):
        ch = self.channels
        if not _owned_readonly(ch):  # a caller's array is copied: the clip must not change
            ch = np.array(ch, dtype=float, copy=True)
        if ch.ndim != 2 or ch.shape[1] != self.skeleton.n_channels:
            raise ValueError(f"channels must be (F, {self.skeleton.n_channels}), got {ch.shape}")
        ch.setflags(write=False)
        object.__setattr__(self, "channels", ch)
        if not self.frame_time > 0:
            raise ValueError(f"frame time must be positive, got {self.frame_time}")

    @property
    def n_frames(self) -> int:
        return int(self.channels.shape[0])

    @property
    def times(self) -> np.ndarray:
        """(F,) seconds from the first frame."""
        return np.arange(self.n_frames) * self.frame_time

    @property
    def duration(self) -> float:
        """Time of the last frame, seconds (0 for a one- or zero-frame clip)."""
        return max(self.n_frames - 1, 0) * self.frame_time

    def with_channels(self, channels: np.ndarray) -> Clip:
        """The same clip (skeleton, timing, formatting hints) with new channel values (F', C)."""
        return replace(self, channels=channels, warnings=())  # new channels: no warnings


def _owned_readonly(a) -> bool:
    """True for a float64 array that owns its data and is read-only: whoever made it so has
    handed it over (the solver's results; another clip's channels), and a clip may hold it
    uncopied."""
    return (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.base is None
        and not a.flags.writeable
    )


_WARNED: weakref.WeakKeyDictionary[Clip, set[str]] = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class HeldWarning:
    """A warning `warn_once` was asked for inside `held_warnings`, not logged (yet)."""

    clip: Clip
    text: str
    log: logging.Logger
    about_set: bool = False  # about the constraint set whatever the clip (`warn_once`)


# The list `warn_once` puts its warnings in instead of logging them (None: log them): per thread
# and per task, as a context variable.
_HELD: contextvars.ContextVar[list[HeldWarning] | None] = contextvars.ContextVar(
    "solver.clip._HELD", default=None
)


def warn_once(clip: Clip, text: str, log: logging.Logger, *, about_set: bool = False) -> None:
    """Log the warning `text` about `clip` once per clip (the editor detects and binds again on
    every edit, and would repeat it); inside `held_warnings`, hold it instead. `about_set`: the
    warning is about the constraint set whatever the clip, which `batch` says once, not once
    per clip."""
    said = _WARNED.setdefault(clip, set())
    if text in said:
        return
    held = _HELD.get()
    if held is not None:
        if not any(w.clip is clip and w.text == text for w in held):
            held.append(HeldWarning(clip, text, log, about_set))
        return
    said.add(text)
    log.warning("%s: %s", clip.source or "clip", text)


@contextlib.contextmanager
def held_warnings() -> Iterator[list[HeldWarning]]:
    """Inside the block, `warn_once` logs nothing: its warnings go, in order, to the list this
    yields, for the caller to log (`release_warnings`) or to pass on (a batch worker's, to the
    batch)."""
    with collecting(_HELD) as held:
        yield held


@contextlib.contextmanager
def collecting(var: contextvars.ContextVar[list | None]) -> Iterator[list]:
    """A new list as `var`'s value inside the block (in this thread and task only), yielded:
    what a warning goes to instead of being logged (`held_warnings`; a batch task's logged
    warnings, `solver.cli.commands.logged_warnings`)."""
    held: list = []
    token = var.set(held)
    try:
        yield held
    finally:
        var.reset(token)


def release_warnings(held: Iterable[HeldWarning]) -> None:
    """`warn_once` each warning held, in order (into the enclosing `held_warnings`, if any)."""
    for w in held:
        warn_once(w.clip, w.text, w.log, about_set=w.about_set)


@contextlib.contextmanager
def warnings_if_done() -> Iterator[None]:
    """`warn_once`'s warnings inside the block are logged (in order) only once it has ended
    without an exception: an input refused half-way (a constraint set that does not bind to the
    clip) gets its refusal alone, not the warnings about the work it would have done."""
    with held_warnings() as held:
        yield
    release_warnings(held)
