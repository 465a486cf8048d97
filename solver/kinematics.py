"""Batched forward kinematics: all frames at once.

Channel arrays are (F, C) in BVH terms (degrees, file units). A joint's local transform is its
translation (OFFSET, with each position channel *replacing* that component, as real files such as
Bandai-Namco's require) followed by its rotation channels as intrinsic rotations in listed order.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from solver.rotations import euler_to_matrix
from solver.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class Pose:
    """World transforms of every joint on every frame.

    `R_world` (F, J, 3, 3) joint frame -> world rotation; `p_world` (F, J, 3) joint origins.
    """

    R_world: np.ndarray
    p_world: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.p_world.shape[0])


def local_translations(skeleton: Skeleton, channels: np.ndarray) -> np.ndarray:
    """(F, C) channels -> (F, J, 3) local translations (offset, position channels replacing it)."""
    channels = np.asarray(channels, dtype=float)
    F = channels.shape[0]
    t = np.broadcast_to(skeleton.offsets, (F, skeleton.n_joints, 3)).copy()
    joints, axes = np.nonzero(skeleton.position_columns >= 0)
    if joints.size:
        t[:, joints, axes] = channels[:, skeleton.position_columns[joints, axes]]
    return t


def local_rotations(
    skeleton: Skeleton, channels: np.ndarray, joints: np.ndarray | None = None
) -> np.ndarray:
    """(F, C) channels (degrees) -> (F, J, 3, 3) local rotations, each joint in its own order
    (only of `joints` (J,) bool where given; the others are left unset)."""
    channels = np.asarray(channels, dtype=float)
    F = channels.shape[0]
    R = np.empty((F, skeleton.n_joints, 3, 3))
    # Joints that share a rotation order are converted together.
    by_order: dict[str, list[int]] = {}
    for j, order in enumerate(skeleton.rotation_order):
        if joints is None or joints[j]:
            by_order.setdefault(order, []).append(j)
    for order, joints in by_order.items():
        if not order:
            R[:, joints] = np.eye(3)
            continue
        cols = np.array([skeleton.rotation_columns[j] for j in joints])  # (n, k)
        R[:, joints] = euler_to_matrix(np.radians(channels[:, cols]), order)
    return R


def chains_mask(skeleton: Skeleton, joints: Iterable[int]) -> np.ndarray:
    """(J,) bool: `joints` and every ancestor of them (the joints FK must compute for them)."""
    wanted = np.zeros(skeleton.n_joints, dtype=bool)
    parents = skeleton.parents
    for j in joints:
        j = int(j)
        while j >= 0 and not wanted[j]:  # up the chain until a joint already marked
            wanted[j] = True
            j = int(parents[j])
    return wanted


def forward_kinematics(
    skeleton: Skeleton, channels: np.ndarray, joints: Iterable[int] | None = None
) -> Pose:
    """World rotations (F, J, 3, 3) and positions (F, J, 3) for channels (F, C). With `joints`,
    only those joints and their ancestors are computed (the others are NaN): what a caller
    needs of a few chains costs those chains."""
    wanted = None if joints is None else chains_mask(skeleton, joints)
    R_local = local_rotations(skeleton, channels, wanted)
    t_local = local_translations(skeleton, channels)
    R_world = np.full_like(R_local, np.nan) if wanted is not None else np.empty_like(R_local)
    p_world = np.full_like(t_local, np.nan) if wanted is not None else np.empty_like(t_local)
    for j, p in enumerate(skeleton.parents):
        if wanted is not None and not wanted[j]:
            continue
        if p < 0:
            R_world[:, j] = R_local[:, j]
            p_world[:, j] = t_local[:, j]
        else:
            R_world[:, j] = R_world[:, p] @ R_local[:, j]
            p_world[:, j] = p_world[:, p] + np.einsum("fab,fb->fa", R_world[:, p], t_local[:, j])
    return Pose(R_world, p_world)


def point_in_joint(pose: Pose, joint: int, offset: np.ndarray) -> np.ndarray:
    """World trajectory (F, 3) of a point fixed in `joint`'s frame at `offset` ((3,) or (F, 3))."""
    offset = np.asarray(offset, dtype=float)
    R = pose.R_world[:, joint]
    turned = R @ offset if offset.ndim == 1 else (R @ offset[:, :, None])[:, :, 0]
    return pose.p_world[:, joint] + turned


def to_joint_frame(pose: Pose, joint: int, points: np.ndarray) -> np.ndarray:
    """World points (F, 3) expressed in `joint`'s frame on each frame -> (F, 3)."""
    d = np.asarray(points, dtype=float) - pose.p_world[:, joint]
    return (d[:, None, :] @ pose.R_world[:, joint])[:, 0, :]  # Rᵀ d, row by row


def end_site_positions(skeleton: Skeleton, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """World positions of End Sites: (F, E, 3), and (E,) the joint each hangs from."""
    owners = [j for j, joint in enumerate(skeleton.joints) for _ in joint.end_sites]
    offsets = [o for joint in skeleton.joints for o in joint.end_sites]
    if not owners:
        return np.zeros((pose.n_frames, 0, 3)), np.zeros(0, dtype=np.int64)
    owners_a = np.array(owners)
    off = np.array(offsets, dtype=float)  # (E, 3)
    pts = pose.p_world[:, owners_a] + np.einsum("feab,eb->fea", pose.R_world[:, owners_a], off)
    return pts, owners_a
