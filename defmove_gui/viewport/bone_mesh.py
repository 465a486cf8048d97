"""The skeleton as one shaded triangle mesh: an octahedral bone per segment (as Blender and
MotionBuilder draw them) and a sphere per joint, in plain numpy, rebuilt per frame.

Everything is vectorised over bones and joints, so a 75-joint rig with fingers is some 2,000
triangles built in well under a millisecond and drawn by one GL item in one call.
"""

from __future__ import annotations

import numpy as np

from solver.skeleton import Skeleton

BONE_WIDTH = 0.09  # the octahedron's half-width, as a fraction of the bone's length
BULGE_AT = 0.14  # where along the bone it is widest
JOINT_FRACTION = 0.075  # a joint sphere's radius: this fraction of its longest adjacent bone
JOINT_MIN, JOINT_MAX = 0.0045, 0.03  # ... kept within these fractions of the figure's height
BONE_MAX_WIDTH = 0.028  # the octahedron's half-width at most this fraction of the height


def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    """A unit icosahedron: vertices (12, 3) and faces (20, 3), counter-clockwise outwards."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = np.array(
        [
            [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
            [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
            [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
        ],
        dtype=np.float64,
    )  # fmt: skip
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ],
        dtype=np.int64,
    )  # fmt: skip
    return v, f


SPHERE_VERTS, SPHERE_FACES = _icosphere()


def joint_radii(skeleton: Skeleton, height: float) -> np.ndarray:
    """A radius (J,) per joint for drawing and picking: `JOINT_FRACTION` of the longest bone at
    the joint (the one into it or one out of it; the root's offset is a position, not a bone),
    kept within [JOINT_MIN, JOINT_MAX] of the figure's `height`. A wrist (at the end of the
    forearm) comes out several times larger than the finger joints around it."""
    n = skeleton.n_joints
    longest = np.zeros(n)
    for j, joint in enumerate(skeleton.joints):
        length = float(np.linalg.norm(joint.offset))
        if joint.parent >= 0:
            longest[j] = max(longest[j], length)
            longest[joint.parent] = max(longest[joint.parent], length)
        for end in joint.end_sites:
            longest[j] = max(longest[j], float(np.linalg.norm(end)))
    h = height if height > 0 and np.isfinite(height) else 1.0
    return np.clip(JOINT_FRACTION * longest, JOINT_MIN * h, JOINT_MAX * h)


def _perpendiculars(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (B, 3) perpendicular to unit `u` (B, 3) and to each other."""
    helper = np.where(np.abs(u[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    a = np.cross(u, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return a, np.cross(u, a)


def bone_mesh(
    heads: np.ndarray, tails: np.ndarray, max_width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Octahedral bones from `heads` (B, 3) to `tails` (B, 3): vertices (6B, 3), faces (8B, 3).
    Bones shorter than a millionth of `max_width` are left out."""
    d = np.asarray(tails, dtype=np.float64) - np.asarray(heads, dtype=np.float64)
    length = np.linalg.norm(d, axis=1)
    keep = length > 1e-6 * max(max_width, 1e-12)
    heads, d, length = np.asarray(heads, np.float64)[keep], d[keep], length[keep]
    b = len(heads)
    if b == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    u = d / length[:, None]
    a, c = _perpendiculars(u)
    w = np.minimum(BONE_WIDTH * length, max_width)[:, None]
    mid = heads + BULGE_AT * d
    verts = np.empty((b, 6, 3))
    verts[:, 0] = heads
    verts[:, 1] = heads + d
    verts[:, 2] = mid + w * a
    verts[:, 3] = mid + w * c
    verts[:, 4] = mid - w * a
    verts[:, 5] = mid - w * c
    ring = np.array([2, 3, 4, 5])
    nxt = np.roll(ring, -1)
    local = np.concatenate(
        [np.stack([np.zeros(4, int), nxt, ring], 1), np.stack([np.ones(4, int), ring, nxt], 1)]
    )  # (8, 3): head fan and tail fan, outward
    faces = local[None, :, :] + 6 * np.arange(b)[:, None, None]
    return verts.reshape(-1, 3), faces.reshape(-1, 3)


def sphere_mesh(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Icosahedral spheres at `centres` (J, 3) of `radii` (J,): vertices (12J, 3) and
    faces (20J, 3)."""
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    n = len(c)
    verts = c[:, None, :] + np.asarray(radii, dtype=np.float64).reshape(-1, 1, 1) * SPHERE_VERTS
    faces = SPHERE_FACES[None] + 12 * np.arange(n)[:, None, None]
    return verts.reshape(-1, 3), faces.reshape(-1, 3)


def skeleton_mesh(
    segments: np.ndarray,
    joints: np.ndarray,
    radii: np.ndarray,
    height: float,
    bone_rgba: tuple[float, float, float, float],
    joint_rgba: tuple[float, float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bones from segment ends (2B, 3) and spheres at `joints` (J, 3) of `radii` (J,), as one
    mesh: vertices (V, 3) float32, faces (M, 3) int32 and face colours (M, 4) float32."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 3)
    bv, bf = bone_mesh(seg[:, 0], seg[:, 1], BONE_MAX_WIDTH * height)
    sv, sf = sphere_mesh(joints, radii)
    verts = np.concatenate([bv, sv]).astype(np.float32)
    faces = np.concatenate([bf, sf + len(bv)]).astype(np.int32)
    colours = np.empty((len(faces), 4), dtype=np.float32)
    colours[: len(bf)] = bone_rgba
    colours[len(bf) :] = joint_rgba
    return verts, faces, colours
