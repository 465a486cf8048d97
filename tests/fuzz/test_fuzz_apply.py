"""Fuzzing the apply pipeline in process: mutated sets that bind are solved on a short piece of
the demo clip, and every output is finite (the clip, its text, a strict-JSON report)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzz.ci import FUZZ
from tests.fuzz.mutators import HypothesisChooser, mutate_set, set_seeds
from tests.fuzz.oracle import check_apply


@pytest.fixture(scope="module", autouse=True)
def _kernels():
    from solver.ik import kernels

    kernels.warm_up()


@pytest.mark.parametrize("index", range(len(set_seeds())))
def test_every_seed_set_applies_finitely(index):
    assert check_apply(set_seeds()[index]) is None


@settings(FUZZ, max_examples=25)
@given(st.data())
def test_mutated_sets_apply_finitely_or_are_refused(data):
    finding = check_apply(mutate_set(HypothesisChooser(data)))
    assert finding is None, finding
