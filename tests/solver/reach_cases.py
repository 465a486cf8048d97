"""The cases of benchmarks.smoothness_cases as the solver's tests use them: one case's clip and
set, its edit with the defaults and with other settings, and the smoothness of both."""

from __future__ import annotations

from benchmarks.smoothness_cases import ALL_CASES, REACH_CASES
from solver.clip import Clip
from solver.ik.edit import edit_clip
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import Smoothness, edit_smoothness
from solver.sets.model import BoundSet


def reach_case(name: str) -> tuple[Clip, BoundSet]:
    """The clip and the bound set of the first reach case whose name contains `name`."""
    case = next(c for c in REACH_CASES if name in c.name)
    return case.load()


def named_case(name: str) -> tuple[Clip, BoundSet]:
    """The clip and the bound set of the smoothness case called `name` exactly."""
    return next(c for c in ALL_CASES if c.name == name).load()


def edits_with_and_without(clip: Clip, bound: BoundSet, other: SolverSettings) -> tuple:
    """(clip, bound, the edit with the default settings, the edit with `other`)."""
    return clip, bound, edit_clip(clip, bound), edit_clip(clip, bound, settings=other)


def smoothness_off_and_on(
    clip: Clip, bound: BoundSet, base: dict | None = None, **off
) -> tuple[Smoothness, Smoothness]:
    """The smoothness of `bound`'s edit of `clip` with the SolverSettings fields `off`, and
    without them; both on the settings `base` (default: the defaults)."""
    base = base or {}
    without = edit_clip(clip, bound, settings=SolverSettings(**{**base, **off})).clip
    with_ = edit_clip(clip, bound, settings=SolverSettings(**base)).clip
    return edit_smoothness(clip, without), edit_smoothness(clip, with_)
