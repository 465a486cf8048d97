"""Camera and display-frame arithmetic of the 3D view, in plain numpy.

The view's display frame is pyqtgraph's: Z up, the camera orbiting about Z. A clip keeps its own
world frame (Y-up for most BVH files, Z-up for some); `display_rotation` turns it upright for
display only, and every position the view reports goes back through its transpose.
"""

from __future__ import annotations

import math

import numpy as np

_AXES = {"x": 0, "y": 1, "z": 2}


def display_rotation(up_axis: str) -> np.ndarray:
    """Rotation (3, 3) taking clip-world vectors to the Z-up display frame (`d = R @ c`).

    `up_axis` is the clip's up axis, "x", "y" or "z" (case-insensitive, an optional "+").
    Y-up: a +90 deg turn about X (clip Y -> display Z, clip Z -> display -Y), proper, so
    handedness and the character's facing survive. Z-up: identity.
    """
    key = up_axis.strip().lower().lstrip("+")
    if key not in _AXES:
        raise ValueError(f"up axis must be x, y or z, got {up_axis!r}")
    if key == "z":
        return np.eye(3)
    if key == "y":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    # x-up: -90 deg about Y takes clip X to display Z
    return np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def framing(
    points: np.ndarray, fov_deg: float, aspect: float, min_radius: float, margin: float = 1.15
) -> tuple[np.ndarray, float]:
    """Centre (3,) and camera distance that fit `points` (N, 3) in the view.

    `fov_deg` is the *horizontal* field of view (pyqtgraph's convention), `aspect` width / height.
    The bounding sphere of the points' box, at least `min_radius`, must fit the narrower of the
    two view angles, with `margin` to spare.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        raise ValueError("no finite points to frame")
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), min_radius)
    half_h = math.radians(fov_deg) / 2.0
    half_v = math.atan(math.tan(half_h) / max(aspect, 1e-6))
    return centre, margin * radius / math.sin(min(half_h, half_v))


def nice_step(target: float) -> float:
    """The 1-2-5 x 10^k number nearest `target` (> 0) from below or above, e.g. 37 -> 50."""
    if not target > 0.0 or not math.isfinite(target):
        raise ValueError(f"target must be a positive finite number, got {target}")
    k = math.floor(math.log10(target))
    candidates = [m * 10.0**e for e in (k - 1, k, k + 1) for m in (1.0, 2.0, 5.0)]
    return min(candidates, key=lambda c: abs(math.log(c / target)))


def grid_lines(spacing: float, half_cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floor grid on the display plane z = 0, one segment per cell edge.

    Returns segment ends (2S, 3), which segments (S,) lie on the two axes through the origin,
    and the fade (2S,) of each end, 1 at the centre falling smoothly to 0 at the rim, so the
    floor melts into the background instead of ending at a hard square edge.
    """
    ticks = np.arange(-half_cells, half_cells + 1, dtype=np.float64) * spacing
    a, b = ticks[:-1], ticks[1:]  # cell edges along a line
    n, m = len(ticks), len(a)
    along_y = np.zeros((n, m, 2, 3))  # lines x = tick, cut at every crossing
    along_y[:, :, :, 0] = ticks[:, None, None]
    along_y[:, :, 0, 1], along_y[:, :, 1, 1] = a, b
    along_x = np.zeros((n, m, 2, 3))  # lines y = tick
    along_x[:, :, :, 1] = ticks[:, None, None]
    along_x[:, :, 0, 0], along_x[:, :, 1, 0] = a, b
    ends = np.concatenate([along_y.reshape(-1, 3), along_x.reshape(-1, 3)])
    on_axis = np.repeat(ticks == 0.0, m)
    is_axis = np.concatenate([on_axis, on_axis])
    r = np.hypot(ends[:, 0], ends[:, 1]) / (half_cells * spacing)
    fade = np.clip(1.0 - r, 0.0, 1.0) ** 1.5
    return ends, is_axis, fade
