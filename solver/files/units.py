"""Length units and up axis of a clip: detected from its motion and skeleton, or given by the user.

BVH files carry neither. The up axis (signed: "y", "-y", "z", ...) is read from the motion when
the clip has frames and H-Anim names for the head and the ankles (`solver.names.hanim`): the
direction from the feet to the head, averaged over (at most 200 evenly sampled) frames in world
coordinates, position channels replacing the offsets they override. That survives rest poses
whose offsets are in bone-local axes (Rokoko / Mixamo presets, Bandai-Namco joint orients) and
root offsets far from the origin. Without those names or frames, the rest pose decides (position
channels replaced by their median over the frames): a human rest pose is mirror-symmetric left
to right about the root, is shallow front to back, and is never symmetric head to feet.

The unit is the one under which the figure's height along up (the posed extent along up, median
over the frames; the rest pose's when it stands along the same up and is taller) is most
plausible for a human: the smallest log-distance to 1.7 m.
"""

from __future__ import annotations

import functools
import logging
import math
import weakref
from dataclasses import dataclass

import numpy as np

from solver.clip import Clip, warn_once
from solver.errors import UnitsError
from solver.kinematics import end_site_positions, forward_kinematics
from solver.skeleton import Skeleton

log = logging.getLogger(__name__)

# CMU's own unit: the CMU mocap database FAQ gives (1.0 / 0.45) * 2.54 / 100 = 0.056444 as the
# factor from its lengths to metres (ASF files declare `:units length 0.45`, i.e. a length of
# 1 unit is 1/0.45 inch). The cgspeed BVH conversions keep that scale (hip height about 17 units,
# i.e. about 0.96 m).
CMU_UNIT_METRES = 0.0254 / 0.45

UNIT_METRES: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    "cmu": CMU_UNIT_METRES,
}
AXES = ("x", "y", "z")
# Signed up axes, as `--up` and the editor's menu offer them.
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
HUMAN_HEIGHT_M = 1.7
# Fewer joints than this is a test chain or a prop, not a body: units and up are not judged.
MIN_HUMAN_JOINTS = 5
DEFAULT_UNIT = "m"  # factor 1: abstract units are left as they are
DEFAULT_UP = "y"  # the customary BVH up axis
# The best unit must put the height within this factor of 1.7 m to count as detected.
PLAUSIBLE_FACTOR = 2.0
_MAX_FRAMES_SAMPLED = 200


@dataclass(frozen=True)
class ClipUnits:
    """A clip's length unit and up axis.

    `name` is a key of UNIT_METRES, `metres_per_unit` its factor, `up` "x"/"y"/"z", `height` the
    standing height in file units, `detected` True when both unit and up came from detection
    (False when either was overridden or fell back to a default), `reason` a short note on how
    they were decided (for `defmove info`).
    """

    name: str
    metres_per_unit: float
    up: str
    height: float
    detected: bool
    reason: str = ""
    # What the user should know about the detection (a non-human size, a guessed up axis):
    # shown by the editor in its warning bar, logged by the CLI.
    warnings: tuple[str, ...] = ()


def check_unit(name: str) -> str:
    """`name` if it is a known unit, else UnitsError naming the valid ones."""
    if name not in UNIT_METRES:
        raise UnitsError(f"unknown unit {name!r} (valid: {', '.join(UNIT_METRES)})")
    return name


def check_axis(name: str) -> str:
    """`name` lower-cased ("+y" as "y") if it is one of x, y, z, -x, -y, -z, else UnitsError."""
    axis = str(name).strip().lower()
    axis = axis[1:] if axis.startswith("+") else axis
    if axis not in UP_AXES:
        raise UnitsError(f"unknown up axis {name!r} (valid: {', '.join(UP_AXES)})")
    return axis


def axis_index(up: str) -> tuple[int, float]:
    """(0, 1 or 2, +1.0 or -1.0) of a signed up axis: "-z" -> (2, -1.0)."""
    axis = check_axis(up)
    return AXES.index(axis[-1]), (-1.0 if axis.startswith("-") else 1.0)


def unit_factor(from_unit: str, to_unit: str) -> float:
    """Multiply lengths in `from_unit` by this to get them in `to_unit`."""
    return UNIT_METRES[check_unit(from_unit)] / UNIT_METRES[check_unit(to_unit)]


def rest_points(skeleton: Skeleton, channels: np.ndarray | None = None) -> np.ndarray:
    """(J + E, 3) rest-pose positions (offsets only, no rotations) of joints, then End Sites.

    With the clip's `channels` (F, C), a joint's position channels replace the offset components
    they override (their median over the frames), as they do in every posed frame: an OFFSET
    that its position channels override (a far-away Bandai-Namco hips offset) is not the pose.
    """
    offsets = np.array(skeleton.offsets, dtype=float)
    if channels is not None and len(channels):
        joints, axes = np.nonzero(skeleton.position_columns >= 0)
        if joints.size:
            cols = skeleton.position_columns[joints, axes]
            offsets[joints, axes] = np.median(channels[:, cols], axis=0)
    p = np.zeros((skeleton.n_joints, 3))
    for j, parent in enumerate(skeleton.parents):
        p[j] = offsets[j] + (p[parent] if parent >= 0 else 0.0)
    sites = [p[j] + np.asarray(s) for j, jt in enumerate(skeleton.joints) for s in jt.end_sites]
    return np.vstack([p, *sites]) if sites else p


# Skeletons are immutable: each one's size is computed once (binding, the solver's problem,
# the smoothness metric and the editor all ask for it).
_SIZES: weakref.WeakKeyDictionary[Skeleton, float] = weakref.WeakKeyDictionary()


def skeleton_size(skeleton: Skeleton) -> float:
    """Largest extent of the rest pose (offsets only, End Sites included), clip units: the
    length that tolerances and clamps are relative to (a standing figure's height)."""
    size = _SIZES.get(skeleton)
    if size is None:
        pts = rest_points(skeleton)
        extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
        size = _SIZES[skeleton] = extent if extent > 0 else 1.0
    return size


def figure_reach(clip: Clip) -> float:
    """How far the clip's figure reaches, clip units: `skeleton_size` plus the largest |root
    offset| and the largest |position channel value| over the clip. A constraint set's lengths
    are bounded relative to it (docs/limits.md)."""
    skel = clip.skeleton
    reach = skeleton_size(skel)
    roots = list(skel.roots)
    reach += float(np.abs(skel.offsets[roots]).max(initial=0.0))
    columns = skel.position_columns[skel.position_columns >= 0]
    if columns.size and clip.n_frames:
        reach += float(np.abs(clip.channels[:, np.sort(columns)]).max())
    return reach


def detect_up_axis(skeleton: Skeleton, channels: np.ndarray | None = None) -> str:
    """ "x", "y" or "z": the up axis of the rest pose (offsets only; with `channels`, position
    channels replacing the offsets they override, see `rest_points`).

    Of the axes spanning at least half the largest extent (front to back is shallow), the up axis
    is the one least mirror-symmetric about the root: left and right mirror each other, head and
    feet do not. Chains of fewer than MIN_HUMAN_JOINTS joints get the BVH custom, "y". The rest
    pose gives no sign: see `clip_units` for the motion's signed up axis.
    """
    if skeleton.n_joints < MIN_HUMAN_JOINTS:
        log.info("%d joints: too few to judge the up axis; using %r", skeleton.n_joints, DEFAULT_UP)
        return DEFAULT_UP
    pts = rest_points(skeleton, channels)
    extent = pts.max(axis=0) - pts.min(axis=0)
    if extent.max() <= 0:
        return DEFAULT_UP
    root = pts[skeleton.roots[0]]
    asymmetry = np.zeros(3)
    for a in range(3):
        x = np.sort(pts[:, a] - root[a])
        # Sorted coordinates of a mirror-symmetric set satisfy x[i] == -x[-1-i].
        asymmetry[a] = np.abs(x + x[::-1]).mean() / extent.max()
    candidates = np.flatnonzero(extent >= 0.5 * extent.max())
    return AXES[int(candidates[np.argmax(asymmetry[candidates])])]


def standing_height(skeleton: Skeleton, up: str, channels: np.ndarray | None = None) -> float:
    """Rest-pose extent along `up` (offsets only, End Sites included), in file units."""
    a, _ = axis_index(up)
    pts = rest_points(skeleton, channels)[:, a]
    return float(pts.max() - pts.min())


def _best_unit(height: float) -> tuple[str, float]:
    """The unit whose implied height is nearest 1.7 m (log distance) and that distance."""
    scores = {
        u: abs(math.log(height * f / HUMAN_HEIGHT_M)) for u, f in UNIT_METRES.items() if height > 0
    }
    if not scores:
        return DEFAULT_UNIT, math.inf
    best = min(scores, key=scores.__getitem__)
    return best, scores[best]


def _judge_units(skeleton: Skeleton, height: float) -> tuple[str, str, bool]:
    """(unit, reason, detected): detected is False when the unit is a default."""
    if skeleton.n_joints < MIN_HUMAN_JOINTS:
        n = skeleton.n_joints
        return DEFAULT_UNIT, f"{n} joints: too few to judge units, assumed metres", False
    unit, distance = _best_unit(height)
    if distance > math.log(PLAUSIBLE_FACTOR):
        reason = f"standing height {height:g} is not human-sized in any unit; assumed metres"
        return DEFAULT_UNIT, reason, False
    metres = height * UNIT_METRES[unit]
    return unit, f"standing height {height:g} {unit} = {metres:.2f} m", True


def detect_units(skeleton: Skeleton, up: str | None = None, *, height: float | None = None) -> str:
    """The unit name under which the skeleton's standing height is most plausible for a human.

    `height` (file units) replaces the rest-pose standing height when given (`clip_units` passes
    a motion-aware one). Tiny chains and non-human sizes fall back to DEFAULT_UNIT and log why.
    """
    up = detect_up_axis(skeleton) if up is None else check_axis(up)
    if height is None:
        height = standing_height(skeleton, up)
    unit, reason, _ = _judge_units(skeleton, height)
    log.info("units: %s (%s)", unit, reason)
    return unit


def motion_height(clip: Clip, up: str) -> float:
    """Median over (at most 200 evenly sampled) frames of the posed extent along `up`."""
    if clip.n_frames == 0:
        return 0.0
    a, _ = axis_index(up)
    pts = _sampled_points(clip)[:, :, a]  # (F', J + E)
    return float(np.median(pts.max(axis=1) - pts.min(axis=1)))


def _sampled_frames(clip: Clip) -> np.ndarray:
    n = clip.n_frames
    return np.unique(np.linspace(0, n - 1, min(n, _MAX_FRAMES_SAMPLED)).round().astype(int))


def _sampled_points(clip: Clip) -> np.ndarray:
    """(F', J + E, 3) world positions of joints then End Sites on the sampled frames (the last
    few clips' kept: the editor detects on every bind)."""
    return _sampled_points_cached(clip)


def motion_points(clip: Clip) -> np.ndarray:
    """(P, 3) world positions, clip units, of every joint and End Site on (at most 200) evenly
    sampled frames: the space the figure moves in (the same frames as units detection)."""
    return _sampled_points(clip).reshape(-1, 3)


@functools.lru_cache(maxsize=4)  # Clip hashes by identity (eq=False); its arrays are frozen
def _sampled_points_cached(clip: Clip) -> np.ndarray:
    pose = forward_kinematics(clip.skeleton, clip.channels[_sampled_frames(clip)])
    sites, _ = end_site_positions(clip.skeleton, pose)
    points = np.concatenate([pose.p_world, sites], axis=1)
    points.setflags(write=False)
    return points


# H-Anim names of the head (the first one the skeleton has) and of the two ankles.
_HEAD_NAMES = ("skullbase", "vc1", "vc2", "vc3", "vc4", "vc5", "vc6", "vc7")
_FEET_NAMES = (("l_talocrural", "r_talocrural"), ("l_knee", "r_knee"))


def feet_to_head(skeleton: Skeleton, points: np.ndarray) -> np.ndarray | None:
    """(3,) mean direction vector from the ankles (or knees) to the head over `points`
    (F, J [+ E], 3), found through H-Anim names; None when the names are not there."""
    from solver.names.hanim import hanim_names

    index = {h: j for j, h in enumerate(hanim_names(skeleton.names)) if h}
    head = next((index[h] for h in _HEAD_NAMES if h in index), None)
    feet = next(([index[a], index[b]] for a, b in _FEET_NAMES if a in index and b in index), None)
    if head is None or feet is None:
        return None
    d = (points[:, head] - points[:, feet].mean(axis=1)).mean(axis=0)
    return d if np.isfinite(d).all() and np.linalg.norm(d) > 0 else None


def signed_axis(direction: np.ndarray) -> tuple[str, float]:
    """The signed axis nearest `direction` (3,) and the cosine of the angle between them."""
    a = int(np.argmax(np.abs(direction)))
    sign = "-" if direction[a] < 0 else ""
    return f"{sign}{AXES[a]}", float(abs(direction[a]) / np.linalg.norm(direction))


def detect_up(clip: Clip) -> tuple[str, str, list[str]]:
    """(signed up axis, how it was found, warnings) of `clip`; see the module docstring."""
    skel = clip.skeleton
    if skel.n_joints < MIN_HUMAN_JOINTS:
        log.info("%d joints: too few to judge the up axis; using %r", skel.n_joints, DEFAULT_UP)
        return DEFAULT_UP, f"{skel.n_joints} joints: too few to judge the up axis", []
    if clip.n_frames:
        d = feet_to_head(skel, _sampled_points(clip))
        if d is not None:
            up, cosine = signed_axis(d)
            warnings = []
            if cosine < 0.9:  # over 26 degrees off the axis
                angle = math.degrees(math.acos(min(cosine, 1.0)))
                warnings.append(
                    f"the body is {angle:.0f} degrees away from the {up} axis on average (lying "
                    f"down?): assumed {up} up; choose another one if it is wrong"
                )
            return up, f"up {up}: from the feet to the head over the motion", warnings
    up = detect_up_axis(skel, clip.channels if clip.n_frames else None)
    return (
        up,
        f"up {up}: from the rest pose (no H-Anim head and ankles, or no frames)",
        [f"no head and ankles found by name: up axis {up} guessed from the rest pose"],
    )


def clip_height(clip: Clip, up: str) -> float:
    """The figure's height along `up` in file units: the posed extent along up (median over the
    frames), or the rest pose's (position channels replacing the offsets they override) when
    that is taller and the rest pose stands along the same axis.

    Rigs with joint orients or bone-local axes baked into the offsets (Bandai-Namco, Rokoko and
    Mixamo presets) have a rest pose that is not a standing pose; their motion still is.
    """
    if clip.n_frames == 0:
        return standing_height(clip.skeleton, up)
    moving = motion_height(clip, up)
    rest = rest_points(clip.skeleton, clip.channels)
    d = feet_to_head(clip.skeleton, rest[None])
    a, _ = axis_index(up)
    if d is not None and not (signed_axis(d)[0] == up and signed_axis(d)[1] > 0.8):
        return moving  # the rest pose does not stand along up: its extent says nothing
    return max(float(rest[:, a].max() - rest[:, a].min()), moving)


def _warn_once(clip: Clip, text: str) -> None:
    warn_once(clip, text, log)


def clip_units(
    clip: Clip, override_units: str | None = None, override_up: str | None = None
) -> ClipUnits:
    """Units and up axis of `clip`, each detected unless overridden ("auto" means detect)."""
    if override_units == "auto":
        override_units = None
    if override_up == "auto":
        override_up = None
    notes: list[str] = []
    warnings: list[str] = []
    if override_up is not None:
        up = check_axis(override_up)
        notes.append(f"up {up} given")
    else:
        up, how, up_warnings = detect_up(clip)
        notes.append(how)
        warnings += up_warnings
    height = clip_height(clip, up)
    if override_units is not None:
        name = check_unit(override_units)
        notes.append(f"units {name} given")
        detected = False
    else:
        name, reason, detected = _judge_units(clip.skeleton, height)
        notes.append(reason)
        if not detected:
            warnings.append(reason)
    for w in warnings:
        _warn_once(clip, w)
    detected = detected and override_up is None and clip.skeleton.n_joints >= MIN_HUMAN_JOINTS
    return ClipUnits(
        name, UNIT_METRES[name], up, height, detected, "; ".join(notes), tuple(warnings)
    )
