"""Fuzzing the BVH reader with mutated shared clips: a BVHError naming file and line, or a
finite clip within the limits that round-trips. Bounded and derandomized in CI (conftest)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzz.ci import FUZZ
from tests.fuzz.mutators import BVH_MUTATORS, HypothesisChooser, clip_seeds, mutate_bvh
from tests.fuzz.oracle import check_bvh


@FUZZ
@given(st.data())
def test_mutated_clips_are_refused_or_read(data):
    case = mutate_bvh(HypothesisChooser(data))
    finding = check_bvh(case)
    assert finding is None, finding


@settings(FUZZ, max_examples=60)
@given(st.data(), st.sampled_from(BVH_MUTATORS))
def test_each_mutator_alone(data, mutator):
    ch = HypothesisChooser(data)
    case = mutator(ch, data.draw(st.sampled_from(clip_seeds())), False)
    finding = check_bvh(case)
    assert finding is None, finding


@settings(FUZZ, max_examples=8)
@given(st.data())
def test_large_mutations_stay_bounded(data):
    # The campaign's sizes (deep chains, long lines, huge numbers, many rows), a few in CI.
    case = mutate_bvh(HypothesisChooser(data), big=True)
    finding = check_bvh(case)
    assert finding is None, finding
