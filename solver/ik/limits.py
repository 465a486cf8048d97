"""Joint limits by the clamping loop (the limits act as the highest priority).

Solve the step; columns that would leave their range are clamped to the limit they cross, taken
out of every level (their fixed motion stays in Δθ, so every level's compensation term
``e_k - J_k Δθ`` sees it) and the step is solved again for the frames concerned; repeat until no
free column leaves its range (at most `max_loops` times). A last clip guarantees the result is
inside every range whatever happened in the loop, so limits win over every constraint.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# step(rows, start, free) -> Δθ for the frames `rows` (index into B), with fixed part `start`
# (len(rows), n) and free-column mask `free` (len(rows), n).
StepFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def clamped_step(
    step: StepFunction,
    theta: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    max_loops: int,
) -> np.ndarray:
    """Δθ (B, n) from `step` such that θ + Δθ stays within [lower, upper] (n,) per column.

    `theta` (B, n) must already be within the limits (±inf where a column has none).
    """
    B, n = theta.shape
    limited = np.isfinite(lower) | np.isfinite(upper)
    all_rows = np.arange(B)
    free = np.ones((B, n), dtype=bool)
    start = np.zeros((B, n))
    dtheta = step(all_rows, start, free)
    if not limited.any():
        return dtheta
    for _ in range(max_loops):
        new = theta + dtheta
        out = limited & free & ((new < lower) | (new > upper))
        rows = np.flatnonzero(out.any(axis=1))
        if rows.size == 0:
            break
        clamped = np.clip(new, lower, upper)
        start = np.where(out, clamped - theta, start)
        free &= ~out
        dtheta[rows] = step(rows, start[rows], free[rows])
    return np.clip(theta + dtheta, lower, upper) - theta
