"""Fuzzing constraint sets with mutated demo and test sets (wrong JSON types, extreme values,
deep nesting, huge arrays and numbers, lone surrogates, repeated keys, cut text): a
ConstraintSetError naming the file and JSON path, or a set that round-trips and binds.
Bounded and derandomized in CI (conftest)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzz.ci import FUZZ
from tests.fuzz.mutators import HypothesisChooser, mutate_set
from tests.fuzz.oracle import check_set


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


def _whole_document_check(doc) -> tuple[str, str] | None:
    """The schema check as it was before it ran in pieces: jsonschema over the whole document,
    the first error in document order, in our words (slow on big documents, exact)."""
    from solver.sets import schema
    from solver.sets.strict_json import json_path

    schema._check_header(doc, None)
    errors = list(schema._validator().iter_errors(doc))
    if not errors:
        return None
    parts, message = schema._translate(doc, schema._first(doc, errors))
    return json_path(parts), message


@settings(FUZZ, max_examples=200)
@given(st.data())
def test_the_schema_check_in_pieces_reports_what_the_whole_document_check_does(data):
    from solver.errors import ConstraintSetError
    from solver.sets.schema import schema_check
    from solver.sets.strict_json import check_tree, loads

    text = mutate_set(HypothesisChooser(data))
    try:
        doc = loads(text)
        check_tree(doc)
        expected = _whole_document_check(doc)
    except ConstraintSetError:
        return  # refused before the schema (JSON, limits, header): nothing to compare
    try:
        schema_check(doc, None)
        got = None
    except ConstraintSetError as exc:
        got = (exc.json_path, exc.message)
    if got is not None and "recruit list of" in got[1]:
        return  # a limit of the pieces' own (MAX_RECRUIT_NAMES), not the schema's
    assert got == expected
