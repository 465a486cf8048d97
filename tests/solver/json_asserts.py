"""Assertions on JSON documents, shared by the constraint-set tests."""

from __future__ import annotations

from typing import Any


def assert_contains(inp: Any, out: Any, where: str = "") -> None:
    """Every field and value of the JSON document `inp` is in `out`, at the same place (`where`
    names it in failures): objects may gain fields, lists keep their length, and a number equals
    a number of either type (2 and 2.0) but never a bool."""
    if isinstance(inp, dict):
        assert isinstance(out, dict), where
        for k, v in inp.items():
            assert k in out, f"{where}.{k} lost"
            assert_contains(v, out[k], f"{where}.{k}")
    elif isinstance(inp, list):
        assert isinstance(out, list) and len(out) == len(inp), where
        for i, (a, b) in enumerate(zip(inp, out, strict=True)):
            assert_contains(a, b, f"{where}[{i}]")
    else:
        assert type(inp) is type(out) or (
            isinstance(inp, int | float) and isinstance(out, int | float)
        ), where
        assert inp == out, f"{where}: {inp!r} != {out!r}"
        assert isinstance(inp, bool) == isinstance(out, bool), where
