"""The editor's colours in one place: activity green -> red, priority levels, the view palette.

Activity a in [0, 1] maps to hue 120 deg (green, inactive) -> 0 deg (red, fully active) at full
saturation and value, so a = 0.5 is pure yellow. A straight RGB blend of green and red would be a
muddy olive in the middle; walking the hue keeps every step as bright as the ends. The 3D markers,
the timeline rows and any legend all call `activity_rgb` / `activity_rgba`.

Green -> red is the default (the paper's look), but about one man in twelve cannot tell the two
apart. `set_activity_palette("colorblind")` (View menu) switches every caller to a blue -> yellow
ramp (cividis-like: blue and yellow are told apart under every common colour-vision deficiency,
and its lightness rises with activity, so it reads even in grey); `activity_words` names the
ends for tooltips.
"""

from __future__ import annotations

import numpy as np

RGB = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

# Okabe-Ito, the colour-blind-safe qualitative palette, minus black and minus its green and
# vermillion (too close to the activity ramp's ends), ordered so that neighbouring levels --
# the ones a set most often has together -- differ most on the editor's dark background: the
# darker Okabe-Ito blue is brightened to a violet-blue and moved to the fifth level, away from
# the sky blue of P1 (the two were hard to tell apart as P1 and P3).
_PRIORITY_PALETTE: tuple[RGB, ...] = (
    (0.337, 0.706, 0.914),  # sky blue
    (0.902, 0.624, 0.000),  # orange
    (0.800, 0.475, 0.655),  # reddish purple
    (0.941, 0.894, 0.259),  # yellow
    (0.550, 0.450, 1.000),  # violet-blue
    (0.600, 0.600, 0.600),  # grey
)

# The 3D view on a dark background (RGBA floats in [0, 1]).
BACKGROUND: RGBA = (0.165, 0.170, 0.180, 1.0)
GRID: RGBA = (1.0, 1.0, 1.0, 0.10)
GRID_AXIS: RGBA = (1.0, 1.0, 1.0, 0.22)
BONE: RGBA = (0.80, 0.82, 0.86, 1.0)
JOINT: RGBA = (0.93, 0.80, 0.55, 1.0)  # warm, so the joints read against the bones
SELECTED: RGBA = (0.15, 0.95, 1.0, 1.0)  # bright cyan
HOVER: RGBA = (1.0, 1.0, 1.0, 0.9)  # the joint under the mouse
SHADOW: RGBA = (0.0, 0.0, 0.0, 0.35)
GHOST: RGBA = (0.55, 0.68, 0.95, 0.30)
TRAJECTORY_ORIGINAL: RGBA = (0.60, 0.65, 0.75, 0.45)
TRAJECTORY_EDITED: RGBA = (1.0, 0.72, 0.25, 0.95)
INSTANTANEOUS_GOAL: RGBA = (1.0, 1.0, 1.0, 0.85)
AXIS_X: RGBA = (0.93, 0.30, 0.33, 1.0)
AXIS_Y: RGBA = (0.45, 0.82, 0.30, 1.0)
AXIS_Z: RGBA = (0.30, 0.55, 0.98, 1.0)


ACTIVITY_PALETTES = ("default", "colorblind")
_CB_LOW = np.array([0.16, 0.42, 0.96])  # blue, inactive
_CB_HIGH = np.array([1.00, 0.86, 0.16])  # yellow, fully active
_palette = "default"


def set_activity_palette(name: str) -> None:
    """Use palette `name`, "default" (green -> red) or "colorblind" (blue -> yellow)."""
    global _palette
    if name not in ACTIVITY_PALETTES:
        raise ValueError(f"unknown palette {name!r} (valid: {', '.join(ACTIVITY_PALETTES)})")
    _palette = name


def activity_palette() -> str:
    return _palette


def activity_words() -> tuple[str, str]:
    """The colours of activity 0 and 1 in words, for tooltips: ("green", "red")."""
    return ("green", "red") if _palette == "default" else ("blue", "yellow")


def activity_rgba(a: np.ndarray | float, alpha: float = 1.0) -> np.ndarray:
    """Activity (N,) in [0, 1] -> (N, 4) float32 RGBA, hue 120 deg -> 0 deg, alpha `alpha`
    (or blue -> yellow under the colour-blind palette).

    Values outside [0, 1] are clipped (a solver's activity never leaves it; a stray 1 + 1e-16
    must not wrap round the hue circle); NaN is refused.
    """
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if a.ndim != 1:
        raise ValueError(f"activity must be a scalar or (N,), got shape {a.shape}")
    if np.isnan(a).any():
        raise ValueError("activity contains NaN")
    a = np.clip(a, 0.0, 1.0)
    if _palette == "colorblind":
        out = np.empty((a.size, 4), dtype=np.float32)
        out[:, :3] = _CB_LOW[None, :] + a[:, None] * (_CB_HIGH - _CB_LOW)[None, :]
        out[:, 3] = alpha
        return out
    # HSV with s = v = 1 and hue h = 120 deg * (1 - a) in [0, 120]: on that arc blue is 0 and
    # the other two channels are r = min(1, (120 - h) / 60) = min(1, 2a), g = min(1, h / 60).
    out = np.empty((a.size, 4), dtype=np.float32)
    out[:, 0] = np.minimum(1.0, 2.0 * a)
    out[:, 1] = np.minimum(1.0, 2.0 * (1.0 - a))
    out[:, 2] = 0.0
    out[:, 3] = alpha
    return out


def activity_rgb(a: float) -> RGB:
    """One activity in [0, 1] -> (r, g, b) floats in [0, 1]; green at 0, yellow at 0.5, red at 1."""
    r, g, b, _ = activity_rgba(float(a))[0]
    return (float(r), float(g), float(b))


def priority_color(level_index: int) -> RGB:
    """Colour of the `level_index`-th priority level (0 = most important), cycling past six."""
    if level_index < 0:
        raise ValueError(f"priority level index must be >= 0, got {level_index}")
    return _PRIORITY_PALETTE[level_index % len(_PRIORITY_PALETTE)]
