"""The one place that owns rotation conventions.

BVH rotation channels are *intrinsic* rotations applied in the order they are listed:
``Zrotation Xrotation Yrotation`` means ``R = Rz(z) @ Rx(x) @ Ry(y)``, which is scipy's
``Rotation.from_euler("ZXY", [z, x, y], degrees=True)`` (upper case = intrinsic). Matrices act
on column vectors: ``v_parent = R_parent_child @ v_child``. Angles are radians unless a name says
``_deg``. Orders are strings of axis letters such as ``"ZXY"`` (one to three letters).
Quaternions, where used, name their layout (``quat_xyzw``).
"""

from __future__ import annotations

import warnings

import numpy as np

AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
TWO_PI = 2.0 * np.pi


def elementary_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about one coordinate axis: `angle` (...,) radians -> (..., 3, 3)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((*angle.shape, 3, 3))
    i = AXIS_INDEX[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., j, k] = -s
    R[..., k, j] = s
    return R


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles (..., len(order)) radians in `order` -> rotation matrices (..., 3, 3).

    An empty order gives identities of shape ``angles.shape[:-1] + (3, 3)``.
    """
    angles = np.asarray(angles, dtype=float)
    if angles.shape[-1] != len(order):
        raise ValueError(f"{angles.shape[-1]} angles for rotation order {order!r}")
    R = np.broadcast_to(np.eye(3), (*angles.shape[:-1], 3, 3)).copy()
    for n, axis in enumerate(order):
        R = R @ elementary_rotation(axis, angles[..., n])
    return R


def unwrap_to_reference(angles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Add whole turns to `angles` (radians) so each lies within pi of `reference` (same shape)."""
    angles = np.asarray(angles, dtype=float)
    return angles - TWO_PI * np.round((angles - reference) / TWO_PI)


def matrix_to_euler(R: np.ndarray, order: str, reference: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> intrinsic Euler angles (..., len(order)) radians.

    With `reference` (..., len(order)) radians, of the two Euler triples that give the same
    rotation the one nearer the reference is chosen and every angle is unwrapped to within pi of
    it, so angles written back stay continuous with the original channel values (no 360° jumps).
    Orders of fewer than three axes assume the rotation lies in their span (the missing axes'
    angles are dropped).
    """
    R = np.asarray(R, dtype=float)
    k = len(order)
    if k == 0:
        return np.zeros((*R.shape[:-2], 0))
    full = order + "".join(a for a in "XYZ" if a not in order)[: 3 - k]
    if len(set(full)) != 3:
        raise ValueError(f"rotation order {order!r} repeats an axis: not supported here")
    from scipy.spatial.transform import Rotation  # imported here: it costs ~0.8 s at start-up

    flat = R.reshape(-1, 3, 3)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # At gimbal lock scipy sets the third angle to 0 (a valid triple) and warns; not an error.
        warnings.filterwarnings("ignore", message="Gimbal lock detected", category=UserWarning)
        first = Rotation.from_matrix(flat).as_euler(full)
    if k == 3 and reference is not None:
        ref3 = np.broadcast_to(np.asarray(reference, dtype=float), (*R.shape[:-2], 3))
        _keep_reference_at_gimbal_lock(flat, full, first, ref3.reshape(-1, 3))
    # The other triple of a Tait-Bryan decomposition: (a + pi, pi - b, c + pi).
    second = first + np.array([np.pi, 0.0, np.pi])
    second[:, 1] = np.pi - first[:, 1]
    if k < 3:
        # A partial order has one valid triple: the one whose dropped angle is zero, not pi.
        flip = np.abs(unwrap_to_reference(first[:, 2], 0.0)) > np.pi / 2
        first = np.where(flip[:, None], second, first)
    first, second = first[:, :k], second[:, :k]
    if reference is None:
        result = first
    else:
        ref = np.broadcast_to(np.asarray(reference, dtype=float), (*R.shape[:-2], k)).reshape(-1, k)
        a = unwrap_to_reference(first, ref)
        b = unwrap_to_reference(second, ref)
        b_nearer = np.abs(b - ref).sum(axis=-1) < np.abs(a - ref).sum(axis=-1)
        if k < 3:
            b_nearer[:] = False  # a partial order has one valid triple only
        result = np.where(b_nearer[:, None], b, a)
    return result.reshape(*R.shape[:-2], k)


def _keep_reference_at_gimbal_lock(
    flat: np.ndarray, order: str, angles: np.ndarray, reference: np.ndarray
) -> None:
    """At gimbal lock only a combination of the first and third angles is defined (scipy sets
    the third to 0): keep the reference's third angle and solve the first for it, in place.

    `flat` (N, 3, 3), `angles` (N, 3) radians, `reference` (N, 3) radians.
    """
    lock = np.abs(np.cos(angles[:, 1])) < 1e-7
    if not lock.any():
        return
    c = reference[lock, 2]
    # R = Ra(a) Rb(b) Rc(c)  =>  Ra(a) = R Rc(c)^T Rb(b)^T
    Ra = (
        flat[lock]
        @ np.swapaxes(elementary_rotation(order[2], c), -1, -2)
        @ np.swapaxes(elementary_rotation(order[1], angles[lock, 1]), -1, -2)
    )
    i = AXIS_INDEX[order[0]]
    j, k = (i + 1) % 3, (i + 2) % 3
    angles[lock, 0] = np.arctan2(Ra[:, k, j], Ra[:, j, j])
    angles[lock, 2] = c


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) laid out x, y, z, w."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    return q.reshape(*R.shape[:-2], 4)
