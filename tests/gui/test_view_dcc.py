"""A view that reads like a DCC tool (issue 8, item 5) and the colour-blind palette (item 8):
F and the camera presets frame the character at 70-90 % of the view's height, bones are shaded
shapes in front of the ghost, the floor is at the feet, picking favours the larger joints (the
wrist on a hand with fingers), the joint under the mouse is named, the skeleton tree keeps up."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence, QVector3D
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from defmove_gui import colors
from defmove_gui.viewport import bone_mesh, camera, picking
from solver.files.bvh import read_bvh
from solver.kinematics import end_site_positions, forward_kinematics
from solver.names.hanim import hanim_names
from tests.conftest import SHARED_BVH
from tests.gui.conftest import mouse, show_view
from tests.gui.test_skeleton_view import frame_rgb, is_bone, stick_figure

FINGERS = SHARED_BVH / "mixamo_style_fingers_freebvh.bvh"


def shown(qtbot, w) -> None:
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)
    QApplication.processEvents()


# --------------------------------------------------------------------------- framing


def test_f_frames_the_character_to_about_80_percent_of_the_view(window, qtbot):
    w = window
    shown(qtbot, w)
    w.doc.set_frame(w.doc.n_frames // 2)
    w.view_link.refresh_view()
    w.view.opts["distance"] *= 3.0  # zoomed far out
    w.view.setFocus()
    QTest.keyClick(w.view, Qt.Key.Key_F)
    _wf, hf = w.view.character_screen_extent()
    assert 0.7 <= hf <= 0.9, hf


@pytest.mark.parametrize("preset", ["front", "side", "top", "camera"])
def test_camera_presets_from_the_numpad_frame_the_character(window, qtbot, preset):
    w = window
    shown(qtbot, w)
    w.doc.set_frame(w.doc.n_frames // 2)
    w.view_link.refresh_view()
    action = w.menus.view_extras.preset_actions[preset]
    key = {"front": Qt.Key.Key_1, "side": Qt.Key.Key_3, "top": Qt.Key.Key_7, "camera": Qt.Key.Key_0}
    assert action.shortcut() == QKeySequence(
        key[preset].value | Qt.KeyboardModifier.KeypadModifier.value
    )
    assert action in w.menuBar().actions()[2].menu().actions()  # in the View menu
    w.view.opts["elevation"], w.view.opts["azimuth"], w.view.opts["distance"] = 40.0, 10.0, 5000.0
    w.view.setFocus()
    QTest.keyClick(w.view, key[preset], Qt.KeyboardModifier.KeypadModifier)
    elevation, azimuth = w.view.opts["elevation"], w.view.opts["azimuth"]
    wf, hf = w.view.character_screen_extent()
    if preset == "top":
        assert elevation == 90.0
        # seen from above the figure may be wider than tall: it fills one of the two
        assert 0.7 <= hf <= 0.9 or 0.75 <= wf <= 0.92, (wf, hf)
    else:
        assert 0.7 <= hf <= 0.9, (wf, hf)
    # the front view faces the character: its left hip on the right of the screen
    names = list(w.doc.clip.skeleton.names)
    hanim = hanim_names(names)
    left, right = hanim.index("l_hip"), hanim.index("r_hip")
    pose = w.doc.edited_pose_at(w.doc.frame).p_world[0]
    px = w.view.project_clip_points(pose[[left, right]])
    if preset == "front":
        assert elevation == 0.0 and px[0, 0] > px[1, 0] + 3
    if preset == "side":  # from the right: the hips one behind the other
        assert abs(px[0, 0] - px[1, 0]) < abs(np.ptp(px[:, 1])) + 6
    del azimuth


def test_fit_to_view_fills_the_height_at_any_camera_angle():
    rng = np.random.default_rng(2)
    pts = rng.normal([0.0, 0.0, 90.0], [15.0, 10.0, 45.0], (300, 3))
    for elevation, azimuth in ((0, -90), (12, -60), (60, 30), (90, 0)):
        from pyqtgraph.Qt import QtGui

        m = QtGui.QMatrix4x4()
        m.rotate(elevation - 90, 1, 0, 0)
        m.rotate(azimuth + 90, 0, 0, -1)
        R = np.array(m.copyDataTo()).reshape(4, 4)[:3, :3]
        target, d = camera.fit_to_view(pts, R, 45.0, 1.6, fill=0.8)
        q = (pts - target) @ R.T
        depth = d - q[:, 2]
        tan_h = np.tan(np.radians(22.5))
        ndc_y = q[:, 1] / depth / (tan_h / 1.6)
        ndc_x = q[:, 0] / depth / tan_h
        height = 0.5 * np.ptp(ndc_y)
        assert np.abs(ndc_y).max() <= 0.8 + 1e-6 and np.abs(ndc_x).max() <= 0.9 + 1e-6
        assert height > 0.7 or 0.5 * np.ptp(ndc_x) > 0.8, (elevation, height)


# --------------------------------------------------------------------------- drawing


@pytest.fixture
def view(qtbot):
    v = show_view(qtbot, 640, 480)
    sk, p, ends = stick_figure()
    v.set_skeleton(sk, "y", 180.0)
    v.set_pose(p, ends)
    return v


def test_bones_are_one_shaded_mesh_of_octahedra_and_joint_spheres(view):
    sk, _p, _ends = stick_figure()
    n_bones = len(view._bones)
    assert view._layers.mesh_triangles == 8 * n_bones + 20 * sk.n_joints
    assert view._layers.body.visible()
    # shaded: a bone's pixels are not one flat colour
    rgb = frame_rgb(view).astype(float)
    lit = rgb[is_bone(rgb)]
    assert len(lit) > 500 and np.ptp(lit.mean(axis=1)) > 40


def test_the_edited_skeleton_is_drawn_in_front_of_the_ghost(view):
    """A ghost just behind the edited pose leaves the bones' pixels as they were."""
    _sk, p, _ = stick_figure()
    view.set_ghost_pose(None)
    before = frame_rgb(view).astype(float)
    behind = -5.0 * picking.camera_forward(view.view_matrices()[0])  # farther from the eye
    view.set_ghost_pose(p + (view._R.T @ -behind))
    after = frame_rgb(view).astype(float)
    bone = is_bone(before)
    assert bone.sum() > 500
    changed = np.abs(after - before).max(axis=-1) > 12
    assert (changed & bone).sum() < 0.03 * bone.sum()


def test_the_floor_is_at_the_feet_not_at_up_zero(view):
    _sk, p, _ends = stick_figure()
    raised = p + np.array([0.0, 250.0, 0.0])  # the whole clip 250 units up (clip Y is up)
    view.set_ground(np.stack([raised, raised + 1.0]))
    feet = raised[[8, 10], 1].min()
    assert view.floor_level == pytest.approx(feet, abs=1.5)
    grid = view._layers.grid.pos
    assert np.allclose(grid[:, 2], view.floor_level)
    # and drawn, at the feet of the figure in view
    view.set_ground(np.stack([p, p + 1.0]))
    assert view._layers.grid.visible()
    with_grid = frame_rgb(view).astype(float)
    view._layers.grid.setVisible(False)
    without = frame_rgb(view).astype(float)
    assert (np.abs(with_grid - without).max(axis=-1) > 4).sum() > 300


def test_joint_radii_favour_the_wrist_over_its_fingers():
    clip = read_bvh(FINGERS)
    sk = clip.skeleton
    hanim = hanim_names(list(sk.names))
    r = bone_mesh.joint_radii(sk, 170.0)
    wrist = hanim.index("l_radiocarpal")
    fingers = [j for j in range(sk.n_joints) if wrist in sk.chain(j) and j != wrist]
    assert fingers and r[wrist] > 1.5 * max(r[f] for f in fingers)


# --------------------------------------------------------------------------- picking


@pytest.fixture(
    params=["mixamo_style_fingers_freebvh.bvh", "geno_lafan1_resolved_bind_fingers.bvh"]
)
def hand_view(qtbot, request):
    """The Mixamo-style clip with fingers, seen from the front about 250 px tall in a
    690 x 460 view (the size the issue reported picking a thumb for the wrist at)."""
    clip = read_bvh(SHARED_BVH / request.param)
    sk = clip.skeleton
    v = show_view(qtbot, 690, 460)
    from solver.files.units import clip_units

    units = clip_units(clip)
    v.set_skeleton(sk, units.up, units.height)
    pose = forward_kinematics(sk, clip.channels[:1])
    ends, _ = end_site_positions(sk, pose)
    v.set_pose(pose.p_world[0], ends[0])
    v.set_view_preset("front")
    v.frame_character(None, fill=250 / 460)
    return v, clip, pose.p_world[0]


@pytest.mark.parametrize("side", ["l", "r"])
def test_clicking_the_wrist_on_a_hand_with_fingers_picks_the_wrist(hand_view, side):
    v, clip, p = hand_view
    hanim = hanim_names(list(clip.skeleton.names))
    wrist = hanim.index(f"{side}_radiocarpal")
    clicked = []
    v.jointClicked.connect(clicked.append)
    xy = v.project_clip_points(p[wrist : wrist + 1])[0]
    thumb = next(j for j, h in enumerate(hanim) if h and h.startswith(f"{side}_carpometacarpal_1"))
    toward_thumb = v.project_clip_points(p[thumb : thumb + 1])[0] - xy
    assert np.linalg.norm(toward_thumb) < 16  # the thumb's base is a few pixels away
    offsets = [(0, 0), (2, 0), (-2, 0), (0, 2), (0, -2)]
    offsets.append(tuple(0.55 * toward_thumb))  # a click a little off, towards the thumb
    for dx, dy in offsets:
        at = (xy[0] + dx, xy[1] + dy)
        mouse(v, "press", at)
        mouse(v, "release", at)
        assert clicked[-1] == wrist, (
            f"clicked {clip.skeleton.names[clicked[-1]]} at offset {(dx, dy)}"
        )


def test_a_fingertip_is_still_pickable(hand_view):
    v, clip, p = hand_view
    sk = clip.skeleton
    hanim = hanim_names(list(sk.names))
    wrist = hanim.index("l_radiocarpal")
    # the last joint of the longest finger chain under the wrist
    tips = [j for j in range(sk.n_joints) if wrist in sk.chain(j) and not sk.children(j)]
    v.set_view_preset("front")
    v.opts["distance"] *= 0.25  # zoomed in on the hands, as one does to pick a finger
    v.opts["center"] = QVector3D(*v._to_display(p[wrist])[0].tolist())
    tip = tips[0]
    xy = v.project_clip_points(p[tip : tip + 1])[0]
    assert v.pick_joint(tuple(xy)) == tip


def test_the_joint_under_the_mouse_is_ringed_and_named(hand_view, qtbot):
    v, clip, p = hand_view
    hanim = hanim_names(list(clip.skeleton.names))
    wrist = hanim.index("l_radiocarpal")
    xy = v.project_clip_points(p[wrist : wrist + 1])[0]
    before = frame_rgb(v).astype(float)
    mouse(v, "move", xy, buttons=Qt.MouseButton.NoButton)
    assert v.hovered_joint == wrist
    after = frame_rgb(v).astype(float)
    dpr = v.devicePixelRatioF()
    x, y = round(xy[0] * dpr), round(xy[1] * dpr)
    # a label box above and right of the joint (dark box, light text) and a white ring
    region = (slice(max(y - 40, 0), y), slice(x, x + 160))
    assert (np.abs(after[region] - before[region]).max(axis=-1) > 40).sum() > 100
    mouse(v, "move", (5, 5), buttons=Qt.MouseButton.NoButton)
    assert v.hovered_joint == -1


# --------------------------------------------------------------------------- tree, palette


def test_the_tree_shows_whole_names_a_legend_and_follows_the_inspector(window, qtbot):
    w = window
    tree = w.tree.tree
    fm = tree.fontMetrics()
    for item in w.tree.items:
        assert tree.columnWidth(0) >= fm.horizontalAdvance(item.text(0))  # not cut off
    w.doc.select(joint=0)
    w.panel.list.setCurrentRow(1)  # the inspector selects the second constraint
    QApplication.processEvents()
    k = w.doc.selection.constraint
    effector = w.doc.bound.constraints[k].effector
    assert tree.currentItem() is w.tree.items[effector]
    assert "may move" in w.tree.legend.text() and w.doc.cset.constraints[k].name in (
        w.tree.legend.text()
    )
    w.doc.select(joint=3)  # a joint picked in the view wins again
    QApplication.processEvents()
    assert tree.currentItem() is w.tree.items[3]


def test_the_colour_blind_palette_recolours_markers_and_rows_and_is_remembered(window, qtbot):
    w = window
    action = w.menus.view_extras.palette_action
    assert action in w.menuBar().actions()[2].menu().actions()
    assert colors.activity_palette() == "default"
    img_default = w.timeline._row_items[0].image.copy()
    action.setChecked(True)
    try:
        assert colors.activity_palette() == "colorblind"
        blue, yellow = colors.activity_rgba(np.array([0.0, 1.0]))[:, :3]
        assert blue[2] > 0.8 and blue[0] < 0.3 and yellow[0] > 0.9 and yellow[2] < 0.3
        img = w.timeline._row_items[0].image
        assert not np.array_equal(img, img_default)
        assert "Blue: off, yellow: fully on" in w.timeline._row_tip(*w.timeline.rows[0])
        assert w.settings.q.value("view/activity_palette") == "colorblind"
    finally:
        action.setChecked(False)
    assert colors.activity_palette() == "default"
    np.testing.assert_array_equal(w.timeline._row_items[0].image, img_default)


def test_pick_sphere_favours_the_larger_sphere_and_keeps_small_ones_pickable():
    from tests.gui.test_picking import PROJ, VIEW, VIEWPORT

    centres = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    radii = np.array([0.035, 0.005])
    px = picking.project(centres, VIEW, PROJ, VIEWPORT)[0]
    between = 0.45 * px[0] + 0.55 * px[1]  # nearer the small one's centre
    assert picking.pick_nearest(centres, between, VIEW, PROJ, VIEWPORT, 9.0) == 1
    assert picking.pick_sphere(centres, radii, between, VIEW, PROJ, VIEWPORT, 9.0) == 0
    assert picking.pick_sphere(centres, radii, px[1], VIEW, PROJ, VIEWPORT, 9.0) == 1
    far = px[0] + (400.0, 0.0)
    assert picking.pick_sphere(centres, radii, far, VIEW, PROJ, VIEWPORT, 9.0) == -1
