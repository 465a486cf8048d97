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

    `up_axis` is the clip's up axis, "x", "y" or "z" (case-insensitive, an optional "+" or
    "-": "-y" for a clip standing on its head). Y-up: a +90 deg turn about X (clip Y -> display
    Z, clip Z -> display -Y), proper, so handedness and the character's facing survive. Z-up:
    identity. A negative axis adds a half turn about display X.
    """
    text = up_axis.strip().lower()
    sign = -1.0 if text.startswith("-") else 1.0
    key = text.lstrip("+-")
    if key not in _AXES or text.count("-") + text.count("+") > 1:
        raise ValueError(f"up axis must be x, y or z (optionally signed), got {up_axis!r}")
    if key == "z":
        R = np.eye(3)
    elif key == "y":
        R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    else:  # x-up: -90 deg about Y takes clip X to display Z
        R = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    if sign < 0:
        R = np.diag([1.0, -1.0, -1.0]) @ R
    return R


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


def fit_to_view(
    points: np.ndarray,
    eye_rotation: np.ndarray,
    fov_deg: float,
    aspect: float,
    fill: float = 0.8,
    fill_width: float = 0.9,
    min_extent: float = 1e-6,
) -> tuple[np.ndarray, float]:
    """Target (3,) and camera distance that show `points` (N, 3) `fill` of the view's height
    (at most `fill_width` of its width), centred, seen with the camera turned `eye_rotation`
    (3, 3: world -> eye, the eye looking down its -Z), `fov_deg` the horizontal field of view.

    Exact for the perspective: each point's distance need is solved in eye space, then the
    target moved so the projected box is centred, twice.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        raise ValueError("no finite points to frame")
    R = np.asarray(eye_rotation, dtype=np.float64)
    tan_h = math.tan(math.radians(fov_deg) / 2.0)
    tan_v = tan_h / max(aspect, 1e-6)
    target = 0.5 * (p.min(axis=0) + p.max(axis=0))
    distance = 1.0
    for _ in range(3):
        q = (p - target) @ R.T  # eye-space offsets from the target
        need_v = q[:, 2] + np.abs(q[:, 1]) / (fill * tan_v)
        need_h = q[:, 2] + np.abs(q[:, 0]) / (fill_width * tan_h)
        distance = max(float(np.max(np.maximum(need_v, need_h))), min_extent / tan_v)
        depth = distance - q[:, 2]
        ndc_x, ndc_y = q[:, 0] / (depth * tan_h), q[:, 1] / (depth * tan_v)
        # shift the target (in the eye's x and y) to centre the projected box
        mid_x = 0.5 * (ndc_x.min() + ndc_x.max()) * distance * tan_h
        mid_y = 0.5 * (ndc_y.min() + ndc_y.max()) * distance * tan_v
        target = target + R.T @ np.array([mid_x, mid_y, 0.0])
    return target, distance


def facing(points: np.ndarray, left: int, right: int) -> np.ndarray:
    """The character's forward direction (3,) in the Z-up display frame, level: the line from
    its right joint to its left one (`points[left] - points[right]`) crossed with up. A
    character facing +Z in a Y-up clip (BVH's custom: its left side on +X) faces display -Y,
    which is also the answer when `left` or `right` is -1."""
    if left < 0 or right < 0:
        return np.array([0.0, -1.0, 0.0])
    side = np.asarray(points[left], dtype=np.float64) - np.asarray(points[right], dtype=np.float64)
    fwd = np.cross(side, np.array([0.0, 0.0, 1.0]))
    fwd[2] = 0.0
    n = float(np.linalg.norm(fwd))
    return fwd / n if n > 1e-9 else np.array([0.0, -1.0, 0.0])


# Blender's numpad views, seen from the character: front (1), right side (3), top (7); and a
# three-quarter "camera" view (0), a little above, from the character's front left.
PRESETS = ("front", "side", "top", "camera")


def preset_angles(name: str, forward: np.ndarray) -> tuple[float, float]:
    """(elevation, azimuth) in degrees, pyqtgraph's orbit angles, of preset view `name` for a
    character facing `forward` (3,) in the display frame."""
    front = math.degrees(math.atan2(float(forward[1]), float(forward[0])))
    if name == "front":
        return 0.0, front
    if name == "side":  # the character's right side: forward turned -90 deg about up
        return 0.0, front - 90.0
    if name == "top":  # from above, the character's front towards the bottom of the screen
        return 90.0, front
    if name == "camera":
        return 15.0, front + 35.0
    raise ValueError(f"unknown view preset {name!r} (valid: {', '.join(PRESETS)})")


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
