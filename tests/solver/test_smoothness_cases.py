"""The smoothness cases' split: the held-out reach edits are on exactly the shared clips that the
reach edit applies to and no reach case uses (benchmarks/smoothness_cases.py), so the held-out
report means what it says; and the report's shortest goal ramp (benchmarks/smoothness_report.py)."""

from __future__ import annotations

import pytest

from benchmarks.smoothness_cases import (
    ALL_CASES,
    HELD_OUT_CLIPS,
    REACH_CLIPS,
    SmoothnessCase,
    reach_set,
)
from benchmarks.smoothness_report import shortest_ramp_seconds
from solver.errors import DefMoveError
from tests.conftest import shared_bvh_files


def reach_applies(case: SmoothnessCase) -> bool:
    """The reach edit binds to the clip (it has the arms and feet) and there is motion to
    measure (3 frames or more)."""
    try:
        clip, _ = case.load()
    except DefMoveError:
        return False
    return clip.n_frames >= 3


def test_held_out_clips_are_every_other_shared_clip_the_reach_edit_applies_to():
    applies = {
        p.name for p in shared_bvh_files() if reach_applies(SmoothnessCase(p.name, p, reach_set))
    }
    assert not set(HELD_OUT_CLIPS) & set(REACH_CLIPS)
    assert set(HELD_OUT_CLIPS) | set(REACH_CLIPS) == applies


def test_the_reach_sets_shortest_ramp_is_a_fifth_of_its_clip():
    case = next(c for c in ALL_CASES if c.name.startswith("reach "))
    clip, bound = case.load()
    assert shortest_ramp_seconds(bound) == pytest.approx(0.2 * clip.duration, abs=2e-6)


def test_a_set_of_steps_has_no_ramp():
    case = next(c for c in ALL_CASES if c.name.startswith("reference "))  # every goal always on
    _, bound = case.load()
    assert shortest_ramp_seconds(bound) is None
