"""Picking and dragging in numpy, from a view's own 4x4 view and projection matrices.

No OpenGL selection buffers: points are projected exactly as the GPU does (OpenGL conventions,
column vectors, `clip = proj @ view @ [p, 1]`), then compared with the mouse in widget pixels.

Pixel convention: `viewport = (x, y, w, h)` and every pixel position are in *widget* pixels with
the origin at the top-left corner and y growing downwards, as Qt mouse events report them.
Depth is the window depth in [0, 1] (0 at the near plane); a point behind the camera projects to
NaN pixels and infinite depth so that it can never be picked.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Viewport = Sequence[float]  # (x, y, w, h), widget pixels, top-left origin


def _as_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {np.shape(points)}")
    return p


def _as_matrix(m: np.ndarray, name: str) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"{name} must be (4, 4), got shape {m.shape}")
    return m


def project(
    points_world: np.ndarray, view: np.ndarray, proj: np.ndarray, viewport: Viewport
) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> widget pixels (N, 2) (top-left origin) and window depth (N,)."""
    p = _as_points(points_world)
    mvp = _as_matrix(proj, "proj") @ _as_matrix(view, "view")
    clip = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ mvp.T  # (N, 4)
    w = clip[:, 3]
    in_front = w > 1e-12
    safe_w = np.where(in_front, w, 1.0)
    ndc = clip[:, :3] / safe_w[:, None]
    x0, y0, vw, vh = (float(v) for v in viewport)
    px = np.empty((len(p), 2))
    px[:, 0] = x0 + (ndc[:, 0] + 1.0) * 0.5 * vw
    px[:, 1] = y0 + (1.0 - ndc[:, 1]) * 0.5 * vh  # NDC y is up, widget y is down
    depth = (ndc[:, 2] + 1.0) * 0.5
    px[~in_front] = np.nan
    depth[~in_front] = np.inf
    return px, depth


def pick_nearest(
    points: np.ndarray,
    mouse_xy: Sequence[float],
    view: np.ndarray,
    proj: np.ndarray,
    viewport: Viewport,
    radius_px: float,
) -> int:
    """Index of the point (N, 3) drawn nearest the mouse within `radius_px` pixels, or -1.

    Among points within the radius the one nearest on screen wins; points closer on screen than
    one pixel to that distance count as a tie, broken in favour of the one nearer the camera
    (a joint in front of another it hides).
    """
    p = _as_points(points)
    if len(p) == 0:
        return -1
    px, depth = project(p, view, proj, viewport)
    d = np.hypot(px[:, 0] - mouse_xy[0], px[:, 1] - mouse_xy[1])
    return _best_within(d, depth, radius_px, tie=1.0)


def pick_sphere(
    centres: np.ndarray,
    radii: np.ndarray,
    mouse_xy: Sequence[float],
    view: np.ndarray,
    proj: np.ndarray,
    viewport: Viewport,
    slack_px: float,
) -> int:
    """Index of the sphere (centres (N, 3), radii (N,)) whose drawn disc is nearest the mouse,
    or -1 when none is within `slack_px` pixels of its rim.

    The score is the on-screen distance from the sphere's centre minus its projected radius, so
    a click inside a big joint's sphere (a wrist) picks it even where a small joint (a thumb's
    base) has its centre a few pixels nearer: larger joints are favoured in proportion to their
    size, as they are drawn. Scores within a quarter of a pixel tie (spheres drawn one over the
    other), broken by nearness to the camera.
    """
    c = _as_points(centres)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if len(c) == 0:
        return -1
    if len(r) != len(c):
        raise ValueError(f"{len(c)} centres but {len(r)} radii")
    px, depth = project(c, view, proj, viewport)
    d = np.hypot(px[:, 0] - mouse_xy[0], px[:, 1] - mouse_xy[1])
    # projected radius: the sphere's edge point offset along the camera's right axis
    right = _as_matrix(view, "view")[0, :3]
    edge, _ = project(c + r[:, None] * right[None, :], view, proj, viewport)
    r_px = np.hypot(edge[:, 0] - px[:, 0], edge[:, 1] - px[:, 1])
    return _best_within(d - r_px, depth, slack_px, tie=0.25)  # NaN (behind the camera): never


def _best_within(score: np.ndarray, depth: np.ndarray, limit: float, tie: float) -> int:
    """Index of the lowest `score` (N,) if it is at most `limit`, else -1; a NaN score never wins.

    Scores within `tie` of the lowest count as equal, and of those the one with the least window
    `depth` (N,) wins: what is drawn in front is what the user clicked.
    """
    score = np.where(np.isnan(score), np.inf, score)
    inside = score <= limit
    if not inside.any():
        return -1
    tied = inside & (score <= score[inside].min() + tie)
    candidates = np.flatnonzero(tied)
    return int(candidates[np.argmin(depth[candidates])])


def unproject_ray(
    mouse_xy: Sequence[float], view: np.ndarray, proj: np.ndarray, viewport: Viewport
) -> tuple[np.ndarray, np.ndarray]:
    """The world ray under a widget pixel: origin (3,) on the near plane, unit direction (3,)."""
    inv = np.linalg.inv(_as_matrix(proj, "proj") @ _as_matrix(view, "view"))
    x0, y0, vw, vh = (float(v) for v in viewport)
    nx = 2.0 * (mouse_xy[0] - x0) / vw - 1.0
    ny = 1.0 - 2.0 * (mouse_xy[1] - y0) / vh
    ends = np.array([[nx, ny, -1.0, 1.0], [nx, ny, 1.0, 1.0]]) @ inv.T
    ends = ends[:, :3] / ends[:, 3:4]
    direction = ends[1] - ends[0]
    return ends[0], direction / np.linalg.norm(direction)


def camera_forward(view: np.ndarray) -> np.ndarray:
    """Unit world direction (3,) the camera looks along (eye-space -Z) for a rigid view matrix."""
    forward = -_as_matrix(view, "view")[2, :3]
    return forward / np.linalg.norm(forward)


def camera_position(view: np.ndarray) -> np.ndarray:
    """World position (3,) of the eye for a rigid view matrix."""
    v = _as_matrix(view, "view")
    return -v[:3, :3].T @ v[:3, 3]


def intersect_ray_plane(
    origin: np.ndarray, direction: np.ndarray, plane_point: np.ndarray, normal: np.ndarray
) -> np.ndarray | None:
    """Where the ray meets the plane (3,), or None when it runs parallel to the plane."""
    normal = np.asarray(normal, dtype=np.float64)
    denom = float(np.dot(direction, normal))
    if abs(denom) < 1e-9:
        return None
    t = float(np.dot(np.asarray(plane_point) - origin, normal)) / denom
    return np.asarray(origin, dtype=np.float64) + t * np.asarray(direction, dtype=np.float64)


def drag_on_camera_plane(
    start_world: np.ndarray,
    ray_origin: np.ndarray,
    ray_direction: np.ndarray,
    camera_forward: np.ndarray,
) -> np.ndarray:
    """The point (3,) under the mouse ray on the plane through `start_world` facing the camera.

    A ray parallel to that plane (which a perspective camera cannot produce for a point in front
    of it) leaves the point where it was.
    """
    start = np.asarray(start_world, dtype=np.float64)
    hit = intersect_ray_plane(ray_origin, ray_direction, start, camera_forward)
    return start.copy() if hit is None else hit


def constrain_to_axis(start: np.ndarray, current: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """`current` (3,) projected onto the line through `start` (3,) along `axis` (3,)."""
    start = np.asarray(start, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(axis)
    if n == 0.0:
        raise ValueError("axis must be a non-zero vector")
    axis = axis / n
    return start + float(np.dot(np.asarray(current, dtype=np.float64) - start, axis)) * axis
