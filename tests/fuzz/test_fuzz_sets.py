"""Fuzzing constraint sets with mutated demo and test sets (wrong JSON types, extreme values,
deep nesting, huge arrays and numbers, lone surrogates, repeated keys, cut text): a
ConstraintSetError naming the file and JSON path, or a set that round-trips and binds.
Bounded and derandomized in CI (conftest)."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzz.mutators import HypothesisChooser, mutate_set
from tests.fuzz.oracle import check_set

FUZZ = settings(
    max_examples=250,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@FUZZ
@given(st.data())
def test_mutated_sets_are_refused_or_bound(data):
    finding = check_set(mutate_set(HypothesisChooser(data)))
    assert finding is None, finding


@settings(FUZZ, max_examples=6)
@given(st.data())
def test_large_mutations_stay_bounded(data):
    finding = check_set(mutate_set(HypothesisChooser(data), big=True))
    assert finding is None, finding
