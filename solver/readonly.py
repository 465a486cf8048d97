"""Arrays handed out read-only, so that what a skeleton, a bound set or a result holds cannot be
changed through them."""

from __future__ import annotations

import numpy as np


def readonly(a: np.ndarray) -> np.ndarray:
    """`a` itself, made read-only."""
    a.setflags(write=False)
    return a
