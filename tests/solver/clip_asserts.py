"""Assertions on whole clips, shared by the BVH tests."""

from __future__ import annotations

import numpy as np

from solver.clip import Clip


def assert_same_clip(a: Clip, b: Clip) -> None:
    """Same skeleton (names, parents, offsets, channels, end sites) and identical values."""
    sa, sb = a.skeleton, b.skeleton
    assert sa.names == sb.names
    assert np.array_equal(sa.parents, sb.parents)
    assert np.array_equal(sa.offsets, sb.offsets)
    assert [j.channels for j in sa.joints] == [j.channels for j in sb.joints]
    assert [j.end_sites for j in sa.joints] == [j.end_sites for j in sb.joints]
    assert a.channels.shape == b.channels.shape
    assert np.array_equal(a.channels, b.channels)
