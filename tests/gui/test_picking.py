"""Picking, dragging and camera arithmetic of the 3D view as plain numpy (no Qt, no GL).

Cameras here are built independently with a textbook look-at and perspective (OpenGL
conventions), so `project` is checked against the pinhole formula, not against itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from defmove_gui.viewport import camera, picking

VIEWPORT = (0.0, 0.0, 640.0, 480.0)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


EYE = np.array([3.0, -4.0, 2.0])
TARGET = np.array([0.2, 0.1, 0.9])
VIEW = look_at(EYE, TARGET)
FOVY = 50.0
PROJ = perspective(FOVY, 640.0 / 480.0, 0.01, 100.0)


def pinhole(p: np.ndarray) -> np.ndarray:
    """Widget pixels of world points by the pinhole formula, y down."""
    e = np.c_[p, np.ones(len(p))] @ VIEW.T
    f = (480.0 / 2.0) / math.tan(math.radians(FOVY) / 2.0)  # focal length in pixels
    x = 320.0 + f * e[:, 0] / -e[:, 2]
    y = 240.0 - f * e[:, 1] / -e[:, 2]
    return np.c_[x, y]


def random_points_in_front(rng, n=50) -> np.ndarray:
    fwd = (TARGET - EYE) / np.linalg.norm(TARGET - EYE)
    return EYE + fwd * rng.uniform(1.0, 8.0, (n, 1)) + rng.normal(0.0, 0.6, (n, 3))


def test_project_matches_the_pinhole_formula():
    pts = random_points_in_front(np.random.default_rng(1))
    px, depth = picking.project(pts, VIEW, PROJ, VIEWPORT)
    np.testing.assert_allclose(px, pinhole(pts), atol=1e-6)
    assert np.all((depth > 0.0) & (depth < 1.0))
    # the target is in the centre; farther along the view axis means deeper
    c, d = picking.project(np.array([TARGET, TARGET + (TARGET - EYE)]), VIEW, PROJ, VIEWPORT)
    np.testing.assert_allclose(c[0], (320.0, 240.0), atol=1e-9)
    assert d[1] > d[0]


def test_project_respects_the_viewport_offset():
    pts = random_points_in_front(np.random.default_rng(2), 5)
    shifted, _ = picking.project(pts, VIEW, PROJ, (10.0, 20.0, 640.0, 480.0))
    plain, _ = picking.project(pts, VIEW, PROJ, VIEWPORT)
    np.testing.assert_allclose(shifted - plain, [[10.0, 20.0]] * 5)


def test_points_behind_the_camera_are_never_picked():
    behind = EYE - (TARGET - EYE)
    px, depth = picking.project(behind[None], VIEW, PROJ, VIEWPORT)
    assert np.isnan(px).all() and np.isinf(depth).all()
    for xy in [(320.0, 240.0), (0.0, 0.0), (639.0, 479.0)]:
        assert picking.pick_nearest(behind[None], xy, VIEW, PROJ, VIEWPORT, 1e6) == -1


def test_pick_nearest_takes_the_closest_on_screen_within_the_radius():
    pts = random_points_in_front(np.random.default_rng(3), 30)
    px, _ = picking.project(pts, VIEW, PROJ, VIEWPORT)
    i = 7
    mouse = px[i] + (2.0, -1.5)
    d = np.hypot(*(px - mouse).T)
    expected = int(np.argmin(d))
    assert picking.pick_nearest(pts, mouse, VIEW, PROJ, VIEWPORT, 9.0) == expected
    # far from every point: nothing
    far = (px[:, 0].max() + 50.0, px[:, 1].max() + 50.0)
    assert picking.pick_nearest(pts, far, VIEW, PROJ, VIEWPORT, 9.0) == -1
    assert picking.pick_nearest(np.zeros((0, 3)), (1.0, 1.0), VIEW, PROJ, VIEWPORT, 9.0) == -1


def test_pick_prefers_the_point_in_front_when_two_overlap_on_screen():
    fwd = (TARGET - EYE) / np.linalg.norm(TARGET - EYE)
    near, far = EYE + 2.0 * fwd, EYE + 6.0 * fwd  # same pixel, different depth
    for pts in ([far, near], [near, far]):
        idx = picking.pick_nearest(np.array(pts), (320.0, 240.0), VIEW, PROJ, VIEWPORT, 5.0)
        assert np.allclose(pts[idx], near)


def test_unproject_ray_passes_through_the_point_under_the_mouse():
    pts = random_points_in_front(np.random.default_rng(4), 20)
    px, _ = picking.project(pts, VIEW, PROJ, VIEWPORT)
    for p, xy in zip(pts, px, strict=True):
        o, d = picking.unproject_ray(xy, VIEW, PROJ, VIEWPORT)
        assert np.linalg.norm(d) == pytest.approx(1.0)
        v = p - o
        assert np.linalg.norm(v - np.dot(v, d) * d) < 1e-6  # p lies on the ray
        assert np.dot(v, d) > 0.0  # in front of its origin
        assert np.linalg.norm(o - EYE) < 0.05  # the origin sits on the near plane


def test_camera_forward_and_position_from_the_view_matrix():
    np.testing.assert_allclose(
        picking.camera_forward(VIEW), (TARGET - EYE) / np.linalg.norm(TARGET - EYE), atol=1e-12
    )
    np.testing.assert_allclose(picking.camera_position(VIEW), EYE, atol=1e-12)


def test_drag_on_camera_plane_stays_on_the_plane_and_under_the_mouse():
    start = TARGET + np.array([0.3, -0.2, 0.4])
    fwd = picking.camera_forward(VIEW)
    for xy in [(100.0, 50.0), (320.0, 240.0), (600.0, 400.0)]:
        o, d = picking.unproject_ray(xy, VIEW, PROJ, VIEWPORT)
        p = picking.drag_on_camera_plane(start, o, d, fwd)
        assert abs(np.dot(p - start, fwd)) < 1e-9
        np.testing.assert_allclose(picking.project(p, VIEW, PROJ, VIEWPORT)[0][0], xy, atol=1e-6)
    # a ray parallel to the plane leaves the point where it was
    side = np.cross(fwd, (0.0, 0.0, 1.0))
    np.testing.assert_array_equal(picking.drag_on_camera_plane(start, EYE, side, fwd), start)


def test_constrain_to_axis_keeps_the_component_along_the_axis_only():
    rng = np.random.default_rng(5)
    for _ in range(20):
        start, current, axis = rng.normal(size=(3, 3))
        p = picking.constrain_to_axis(start, current, axis * 3.0)
        assert np.linalg.norm(np.cross(p - start, axis)) < 1e-9  # on the line
        assert abs(np.dot(current - p, axis)) < 1e-9  # the nearest point of it
    np.testing.assert_allclose(
        picking.constrain_to_axis([1.0, 2.0, 3.0], [4.0, -5.0, 6.0], [1.0, 0.0, 0.0]),
        [4.0, 2.0, 3.0],
    )
    with pytest.raises(ValueError):
        picking.constrain_to_axis(np.zeros(3), np.ones(3), np.zeros(3))


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        picking.project(np.zeros((4, 2)), VIEW, PROJ, VIEWPORT)
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        picking.project(np.zeros((4, 3)), VIEW[:3, :3], PROJ, VIEWPORT)


# ------------------------------------------------------------------------ camera helpers


@pytest.mark.parametrize("up", ["x", "y", "z", "Y", "+z"])
def test_display_rotation_is_proper_and_turns_up_to_display_z(up):
    R = camera.display_rotation(up)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)  # no mirroring: left stays left
    clip_up = np.zeros(3)
    clip_up["xyz".index(up[-1].lower())] = 1.0
    np.testing.assert_allclose(R @ clip_up, (0.0, 0.0, 1.0), atol=1e-12)


def test_display_rotation_refuses_unknown_axes():
    with pytest.raises(ValueError, match="up axis"):
        camera.display_rotation("w")


def test_framing_puts_every_point_inside_the_view():
    rng = np.random.default_rng(6)
    pts = rng.normal([10.0, -3.0, 80.0], [20.0, 10.0, 50.0], (200, 3))
    fov_h, aspect = 45.0, 640.0 / 480.0
    centre, dist = camera.framing(pts, fov_h, aspect, min_radius=1.0)
    fovy = 2.0 * math.degrees(math.atan(math.tan(math.radians(fov_h) / 2.0) / aspect))
    direction = np.array([0.3, -0.8, 0.4]) / np.linalg.norm([0.3, -0.8, 0.4])
    view = look_at(centre + dist * direction, centre)
    px, _ = picking.project(pts, view, perspective(fovy, aspect, 0.1, 1e5), VIEWPORT)
    assert np.all((px >= 0.0) & (px <= (640.0, 480.0)))
    # and not absurdly far: the box spans a good part of the narrower side
    assert np.ptp(px[:, 1]) > 0.3 * 480.0 or np.ptp(px[:, 0]) > 0.3 * 640.0


def test_framing_a_single_point_uses_the_minimum_radius():
    _, d_small = camera.framing(np.zeros((1, 3)), 45.0, 1.0, min_radius=1.0)
    _, d_big = camera.framing(np.zeros((1, 3)), 45.0, 1.0, min_radius=10.0)
    assert d_big == pytest.approx(10.0 * d_small)
    with pytest.raises(ValueError):
        camera.framing(np.full((2, 3), np.nan), 45.0, 1.0, 1.0)


@pytest.mark.parametrize("target", [0.013, 0.9, 3.7, 37.0, 170.0, 4400.0])
def test_nice_step_is_a_round_number_near_the_target(target):
    s = camera.nice_step(target)
    mantissa = s / 10.0 ** math.floor(math.log10(s) + 1e-9)
    assert min(abs(mantissa - m) for m in (1.0, 2.0, 5.0)) < 1e-9
    assert 1.0 / 1.6 <= s / target <= 1.6


def test_grid_lines_cover_the_floor_flag_the_axes_and_fade_out():
    ends, is_axis, fade = camera.grid_lines(2.0, 3)
    segs = ends.reshape(-1, 2, 3)
    assert len(segs) == len(is_axis) and len(ends) == len(fade)
    assert len(segs) == 2 * 7 * 6  # 7 lines each way, 6 cell edges per line
    np.testing.assert_array_equal(ends[:, 2], 0.0)
    assert np.abs(ends[:, :2]).max() == pytest.approx(6.0)
    np.testing.assert_allclose(np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1), 2.0)
    # axis segments all lie on x = 0 or y = 0 and together span both axes
    axis = segs[is_axis]
    assert len(axis) == 12
    assert np.all(
        (np.abs(axis[:, :, 0]).max(axis=1) == 0) | (np.abs(axis[:, :, 1]).max(axis=1) == 0)
    )
    # opaque-most at the centre, gone at the rim, never rising outwards
    r = np.hypot(ends[:, 0], ends[:, 1])
    assert fade[np.argmin(r)] == pytest.approx(1.0)
    assert np.all(fade[r >= 6.0 - 1e-9] == 0.0)
    order = np.argsort(r)
    assert np.all(np.diff(fade[order]) <= 1e-12)
