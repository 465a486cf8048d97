"""The reach cases of benchmarks.smoothness_cases as the solver's tests use them: one case's
clip and set, and the smoothness of its edit with a setting turned off and with the defaults."""

from __future__ import annotations

from benchmarks.smoothness_cases import REACH_CASES
from solver.clip import Clip
from solver.ik.edit import edit_clip
from solver.ik.problem import SolverSettings
from solver.ik.smoothness import Smoothness, edit_smoothness
from solver.sets.model import BoundSet


def reach_case(name: str) -> tuple[Clip, BoundSet]:
    """The clip and the bound set of the first reach case whose name contains `name`."""
    case = next(c for c in REACH_CASES if name in c.name)
    return case.load()


def smoothness_off_and_on(
    clip: Clip, bound: BoundSet, base: dict | None = None, **off
) -> tuple[Smoothness, Smoothness]:
    """The smoothness of `bound`'s edit of `clip` with the SolverSettings fields `off`, and
    without them; both on the settings `base` (default: the defaults)."""
    base = base or {}
    without = edit_clip(clip, bound, settings=SolverSettings(**{**base, **off})).clip
    with_ = edit_clip(clip, bound, settings=SolverSettings(**base)).clip
    return edit_smoothness(clip, without), edit_smoothness(clip, with_)
