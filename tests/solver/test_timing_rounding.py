"""Saved timings carry no float noise: rounded to the microsecond (issue 8, item 7)."""

from __future__ import annotations

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from solver.sets.io import dump_constraint_set, load_constraint_set, save_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal


def _set(timing) -> ConstraintSet:
    goal = Goal(kind="offset", value=(0.1 + 0.2, 0.0, 0.0), timing=timing, frame="world")
    return ConstraintSet(
        constraints=(Constraint(name="c", effector="Hips", priority=1, goals=(goal,)),)
    )


def test_timings_saved_to_the_microsecond(tmp_path):
    noisy = (0.1 + 0.2, 2.8534840000000004, 2.85348449, 3.0000000000000004)
    path = tmp_path / "s.json"
    save_constraint_set(_set(noisy), path)
    text = path.read_text()
    assert "2.8534840000000004" not in text and "0.30000000000000004" in text  # values keep
    timing = json.loads(text)["constraints"][0]["goals"][0]["timing"]
    assert timing == [0.3, 2.853484, 2.853484, 3.0]
    assert "[0.3, 2.853484, 2.853484, 3.0]" in text
    assert load_constraint_set(path).constraints[0].goals[0].timing == (
        0.3,
        2.853484,
        2.853484,
        3.0,
    )


def test_rounding_keeps_the_order_and_the_zero_positive():
    doc = json.loads(dump_constraint_set(_set((-1e-9, 1e-7, 0.4999996, 0.4999996))))
    timing = doc["constraints"][0]["goals"][0]["timing"]
    assert timing == [0.0, 0.0, 0.5, 0.5]
    assert "-0.0" not in json.dumps(timing)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(0, 1e5, allow_nan=False), min_size=4, max_size=4))
def test_any_timing_is_saved_as_its_microsecond_value(values):
    timing = tuple(sorted(values))
    saved = json.loads(dump_constraint_set(_set(timing)))["constraints"][0]["goals"][0]["timing"]
    assert saved == [round(t, 6) for t in timing]
    assert saved == sorted(saved)
