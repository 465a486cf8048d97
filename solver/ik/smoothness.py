"""How much pop and jitter an edit adds to a clip: the smoothness metric of issue 7.

Rotation. Per joint, ``w_t = log(R_tᵀ R_{t+1})`` is the rotation vector from frame t to t+1 of
the joint's LOCAL rotation R_t (its Euler channels, `solver.rotations` conventions), and
``u_t = w_edited,t − w_original,t`` what the edit adds to it. ``|u_{t+1} − u_t|`` (degrees) is a
second difference of the edit: 0 where the edit adds nothing or a constant rotation in the
parent frame, about 0.15° per frame for a smoothstep ramp of 90° over 0.5 s at 120 fps, and the
size of the jump for a pop. The value at row t involves frames t, t+1, t+2 and is reported at
the middle frame, t + 1.

Translation. For every joint with position channels (the root; on some rigs a hips joint too),
``|Δ²(p_edited − p_original)|`` per frame², the second difference of the added local
translation, as a fraction of the figure's size: `solver.files.units.skeleton_size`, the largest
rest-pose extent. That is the length the solver's own tolerances are relative to, depends on the
skeleton only (no up-axis detection that a user could override) and is the standing height of
a rest pose that stands; on rigs whose rest pose does not stand (Bandai-Namco) it is larger than
the height (184 against about 140 cm), which makes the bound a little looser there.

The rule (issue 7), at 100 fps or more: every rotation value ≤ 1.5° and every translation value
≤ 5e-4. Both are second differences: the same motion in time sampled at rate r changes them as
1/r², so below 100 fps both bounds are multiplied by (100 / r)² (16.7° at 30 fps). Above 100 fps
they are not tightened: the issue states them for its 120 fps clips.

Compensation. Where the ORIGINAL clip itself jerks (a mocap glitch: the demo dance's hips
change their per-frame rotation by 6.2° at frame 243, CMU jump's left arm by 18.9° at frame
1116), an edit that holds a point in the world or in the root's frame must add the opposite
jerk to the joints between it and the glitch: that is the goal met, not a pop the edit adds.
`original_jerk_deg` holds, wherever a value exceeds the bound, the original's own
|w_{t+1} − w_t| summed over the joint and its ancestors, and `original_translation` the
original's own translation second difference (the demo's root: 155e-4 of the size at frame
243, 30 times the bound); `excess_jumps` and `holds_beyond_original` apply the rule to what is
left beyond them. `holds` is the rule as stated, without allowance.

`log_map` is exact up to π. A joint that turns by nearly π in ONE frame has an ambiguous
rotation vector (±π about the same axis) and could count as a jump of up to 360° even where the
edit did not change it (no real motion turns a joint that fast). An Euler angle crossing ±180°
is no jump: the matrices are equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.clip import Clip
from solver.files.units import skeleton_size
from solver.kinematics import local_translations
from solver.rotations import euler_to_matrix

# The bounds at REFERENCE_RATE frames per second or more (issue 7).
ROTATION_BOUND_DEG = 1.5
TRANSLATION_BOUND = 5e-4  # fraction of the figure's size, per frame²
REFERENCE_RATE = 100.0


def rate_scale(frame_rate: float) -> float:
    """Factor on both bounds at `frame_rate` fps: (100 / rate)² below 100 fps, else 1."""
    return max(1.0, REFERENCE_RATE / frame_rate) ** 2


@dataclass(frozen=True)
class Jump:
    """One value of the metric: at `frame` (the middle of its three frames), on `joint` (its
    name), `value` in degrees (rotation) or in figure sizes per frame² (translation)."""

    frame: int
    joint: str
    value: float


@dataclass(frozen=True, eq=False)
class Smoothness:
    """The metric of an edit, every frame and joint.

    `rotation_deg` (F-2, J) |u_{t+1} − u_t| in degrees, row t centred on frame t + 1;
    `translation` (F-2, P) the added translation's second difference over `size`, for the
    joints `translation_joints` (P,) that have position channels; `size` the figure's size in
    clip units; `rotation_bound_deg` and `translation_bound` the bounds at `frame_rate`;
    `original_jerk_deg` (F-2, J) the original's own jerk along each joint's chain, computed
    where `rotation_deg` exceeds the bound (0 elsewhere), `original_translation` (F-2, P) the
    original's own translation second difference over `size` (see the module docstring).
    """

    joint_names: tuple[str, ...]
    rotation_deg: np.ndarray
    translation_joints: tuple[int, ...]
    translation: np.ndarray
    size: float
    frame_rate: float
    rotation_bound_deg: float
    translation_bound: float
    original_jerk_deg: np.ndarray
    original_translation: np.ndarray

    def joint_max_deg(self) -> dict[str, float]:
        """Per joint name the largest |u_{t+1} − u_t|, degrees (0 on a clip of < 3 frames)."""
        peak = self.rotation_deg.max(axis=0, initial=0.0)
        return {name: float(v) for name, v in zip(self.joint_names, peak, strict=True)}

    def worst_rotation(self) -> Jump:
        """The largest rotation value (frame -1 and value 0 on a clip of < 3 frames)."""
        return self._worst(self.rotation_deg, range(len(self.joint_names)))

    def worst_translation(self) -> Jump:
        """The largest translation value (frame -1, value 0 when there is none)."""
        return self._worst(self.translation, self.translation_joints)

    def rotation_jumps(self) -> list[Jump]:
        """Every rotation value above the bound, by frame then joint."""
        return self._over(self.rotation_deg, range(len(self.joint_names)), self.rotation_bound_deg)

    def translation_jumps(self) -> list[Jump]:
        """Every translation value above the bound, by frame then joint."""
        return self._over(self.translation, self.translation_joints, self.translation_bound)

    def excess_jumps(self) -> list[Jump]:
        """Every rotation value above the bound plus the original's own jerk along the joint's
        chain at that frame, by frame then joint; `value` is the raw value."""
        over = self.rotation_deg > self.rotation_bound_deg + self.original_jerk_deg
        rows, cols = np.nonzero(over)
        return [
            Jump(int(t) + 1, self.joint_names[k], float(self.rotation_deg[t, k]))
            for t, k in zip(rows, cols, strict=True)
        ]

    @property
    def holds_beyond_original(self) -> bool:
        """The rule with the allowance for the original's own jerks (module docstring)."""
        over_t = self.translation > self.translation_bound + self.original_translation
        return not self.excess_jumps() and not over_t.any()

    @property
    def holds(self) -> bool:
        """True when no value exceeds its bound (the rule of issue 7)."""
        return not (
            (self.rotation_deg > self.rotation_bound_deg).any()
            or (self.translation > self.translation_bound).any()
        )

    def _worst(self, values: np.ndarray, joints) -> Jump:
        if values.size == 0:
            return Jump(-1, "", 0.0)
        t, k = np.unravel_index(int(np.argmax(values)), values.shape)
        return Jump(int(t) + 1, self.joint_names[joints[k]], float(values[t, k]))

    def _over(self, values: np.ndarray, joints, bound: float) -> list[Jump]:
        rows, cols = np.nonzero(values > bound)  # row-major: by frame, then joint
        names = self.joint_names
        return [
            Jump(int(t) + 1, names[joints[k]], float(values[t, k]))
            for t, k in zip(rows, cols, strict=True)
        ]


def edit_smoothness(original: Clip, edited: Clip) -> Smoothness:
    """The smoothness metric of `edited` against `original` (same skeleton and frame count)."""
    sk = original.skeleton
    if edited.skeleton.names != sk.names or edited.skeleton.n_channels != sk.n_channels:
        raise ValueError("the edited clip must have the original's skeleton")
    if edited.channels.shape != original.channels.shape:
        raise ValueError(f"{edited.n_frames} edited frames for {original.n_frames} original frames")
    F = original.n_frames
    rows = max(F - 2, 0)
    rotation_deg = np.zeros((rows, sk.n_joints))
    for j, order in enumerate(sk.rotation_order):
        cols = list(sk.rotation_columns[j])
        a, b = original.channels[:, cols], edited.channels[:, cols]
        changed = (a != b).any(axis=1)  # (F,)
        if rows and order and changed.any():
            # u_t is exactly 0 where neither frame t nor t + 1 changed: only the others count.
            steps = np.flatnonzero(changed[:-1] | changed[1:])
            u = np.zeros((F - 1, 3))  # radians
            u[steps] = _step_rotvecs(b, order, steps) - _step_rotvecs(a, order, steps)
            rotation_deg[:, j] = np.degrees(np.linalg.norm(np.diff(u, axis=0), axis=1))

    size = skeleton_size(sk)
    moved = tuple(int(j) for j in np.flatnonzero((sk.position_columns >= 0).any(axis=1)))
    translation = np.zeros((rows, len(moved)))
    own = np.zeros((rows, len(moved)))
    if rows and moved:
        base = local_translations(sk, original.channels)[:, list(moved)]
        added = local_translations(sk, edited.channels)[:, list(moved)] - base
        translation = np.linalg.norm(np.diff(added, n=2, axis=0), axis=2) / size  # (F-2, P)
        own = np.linalg.norm(np.diff(base, n=2, axis=0), axis=2) / size

    rate = 1.0 / original.frame_time
    scale = rate_scale(rate)
    bound = ROTATION_BOUND_DEG * scale
    return Smoothness(
        joint_names=sk.names,
        rotation_deg=rotation_deg,
        translation_joints=moved,
        translation=translation,
        size=size,
        frame_rate=rate,
        rotation_bound_deg=bound,
        translation_bound=TRANSLATION_BOUND * scale,
        original_jerk_deg=_original_chain_jerk(original, rotation_deg > bound),
        original_translation=own,
    )


def _original_chain_jerk(original: Clip, where: np.ndarray) -> np.ndarray:
    """(F-2, J) degrees: at the rows and joints of `where` (F-2, J) bool, the original's
    |w_{t+1} − w_t| summed over the joint and its ancestors; 0 elsewhere."""
    sk = original.skeleton
    out = np.zeros(where.shape)
    rows_needed = np.flatnonzero(where.any(axis=1))
    if rows_needed.size == 0:
        return out
    # The original's own second difference at those rows, per joint of any needed chain.
    chains = {int(j): sk.chain(int(j)) for j in np.flatnonzero(where.any(axis=0))}
    jerk = {}
    for a in sorted({a for chain in chains.values() for a in chain}):
        order, cols = sk.rotation_order[a], list(sk.rotation_columns[a])
        if not order:
            jerk[a] = np.zeros(rows_needed.size)
            continue
        steps = np.union1d(rows_needed, rows_needed + 1)
        w = _step_rotvecs(original.channels[:, cols], order, steps)
        at = np.searchsorted(steps, rows_needed)
        jerk[a] = np.degrees(np.linalg.norm(w[at + 1] - w[at], axis=1))
    for j, chain in chains.items():
        total = sum(jerk[a] for a in chain)
        out[rows_needed, j] = np.where(where[rows_needed, j], total, 0.0)
    return out


def _step_rotvecs(angles_deg: np.ndarray, order: str, steps: np.ndarray) -> np.ndarray:
    """Euler angles (F, k) degrees in `order`, step indices t (S,) ascending -> (S, 3) rotation
    vectors of R_tᵀ R_{t+1}."""
    frames = np.union1d(steps, steps + 1)
    R = euler_to_matrix(np.radians(angles_deg[frames]), order)
    at = np.searchsorted(frames, steps)  # frame t + 1 is the next one in `frames`
    return log_map(np.swapaxes(R[at], -1, -2) @ R[at + 1])


def log_map(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) -> rotation vectors (N, 3) radians, angles in [0, π].

    From the skew part (sin θ times the axis) and the trace (cos θ): exact near 0, where the
    arccos of the trace alone loses half the digits. Past 150° the skew part vanishes as θ → π,
    so those (rare: a joint turning that far in one frame) go through scipy's quaternions.
    """
    skew = 0.5 * np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1
    )
    sin = np.linalg.norm(skew, axis=1)
    cos = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    theta = np.arctan2(sin, cos)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(sin > 1e-12, theta / sin, 1.0)  # θ / sin θ → 1 at 0
    out = factor[:, None] * skew
    far = cos < np.cos(np.radians(150.0))
    if far.any():
        from scipy.spatial.transform import Rotation  # imported here: ~0.8 s at start-up

        out[far] = Rotation.from_matrix(R[far]).as_rotvec()
    return out
