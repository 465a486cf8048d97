"""The 3D view under a real GL context (Xvfb + xcb): what it draws and what the mouse does.

Run with
`xvfb-run -a -s "-screen 0 1280x1024x24" env QT_QPA_PLATFORM=xcb python -m pytest tests/gui`.
Pixels are checked against the view's own projection (`project_clip_points`), so these tests
tie numpy picking to what the GPU really drew. tests/gui/conftest.py picks the Qt platform and
shares GL contexts before the QApplication exists.
"""

from __future__ import annotations

import numpy as np
import pytest
from pyqtgraph.Qt import QtCore, QtGui, QtWidgets

from defmove_gui import colors
from defmove_gui.viewport import picking
from defmove_gui.viewport.skeleton_view import GoalMarker, SkeletonView
from solver.files.bvh import read_bvh
from solver.kinematics import end_site_positions, forward_kinematics
from solver.skeleton import Joint, Skeleton
from tests.gui.conftest import mouse, show_view

Qt = QtCore.Qt
W, H = 640, 480


def stick_figure(up: str = "y") -> tuple[Skeleton, np.ndarray, np.ndarray]:
    """A Y-up (or Z-up) stick figure 170 units tall, arms out; (skeleton, p_world, end sites)."""

    def v(x, y_up, z_fwd):
        return (x, y_up, z_fwd) if up == "y" else (x, -z_fwd, y_up)

    root = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    rot = ("Zrotation", "Xrotation", "Yrotation")
    joints = [
        Joint("hips", -1, v(0, 95, 0), root),
        Joint("chest", 0, v(0, 45, 0), rot),
        Joint("head", 1, v(0, 25, 0), rot, end_sites=(v(0, 12, 0),)),
        Joint("l_arm", 1, v(20, 15, 0), rot),
        Joint("l_hand", 3, v(55, 0, 0), rot, end_sites=(v(15, 0, 0),)),
        Joint("r_arm", 1, v(-20, 15, 0), rot),
        Joint("r_hand", 5, v(-55, 0, 0), rot, end_sites=(v(-15, 0, 0),)),
        Joint("l_leg", 0, v(10, 0, 0), rot),
        Joint("l_foot", 7, v(0, -90, 0), rot, end_sites=(v(0, 0, 15),)),
        Joint("r_leg", 0, v(-10, 0, 0), rot),
        Joint("r_foot", 9, v(0, -90, 0), rot, end_sites=(v(0, 0, 15),)),
    ]
    sk = Skeleton(joints)
    ch = np.zeros((1, sk.n_channels))
    ch[0, :3] = v(0, 95, 0)
    pose = forward_kinematics(sk, ch)
    ends, _ = end_site_positions(sk, pose)
    return sk, pose.p_world[0], ends[0]


@pytest.fixture
def view(qtbot):
    v = show_view(qtbot, W, H)
    sk, p, ends = stick_figure()
    v.set_skeleton(sk, "y", 180.0)
    v.set_pose(p, ends)
    return v


def frame_rgb(view: SkeletonView) -> np.ndarray:
    """What the GPU drew: (h, w, 3) uint8 in device pixels."""
    img = view.grabFramebuffer().convertToFormat(QtGui.QImage.Format.Format_RGBA8888)
    h, w = img.height(), img.width()
    a = np.frombuffer(img.constBits(), np.uint8).reshape(h, img.bytesPerLine() // 4, 4)
    return a[:, :w, :3].copy()


def is_bone(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the shaded bones or joints: clearly brighter than the dark background, in the
    bone's grey or the joints' warm tint (not a marker's saturated colour)."""
    bg = np.array(colors.BACKGROUND[:3]) * 255
    c = rgb.astype(float)
    brighter = (c - bg).max(axis=-1) > 30
    spread = c.max(axis=-1) - c.min(axis=-1)
    return brighter & (spread < 0.45 * c.max(axis=-1) + 10)


def near(mask: np.ndarray, xy: np.ndarray, r: int = 2) -> bool:
    x, y = round(xy[0]), round(xy[1])
    return bool(mask[max(y - r, 0) : y + r + 1, max(x - r, 0) : x + r + 1].any())


# ----------------------------------------------------------------------------- drawing


def test_bones_are_drawn_where_the_projection_says(view):
    rgb = frame_rgb(view)
    dpr = view.devicePixelRatioF()
    assert rgb.shape[:2] == (round(H * dpr), round(W * dpr))
    bg = np.array(colors.BACKGROUND[:3]) * 255
    mask = is_bone(rgb)
    sk, p, _ = stick_figure()
    bones = sk.bones
    for t in (0.35, 0.5, 0.65):  # points along every bone, away from the joint dots
        mids = p[bones[:, 0]] * (1 - t) + p[bones[:, 1]] * t
        for name, xy in zip(bones[:, 1], view.project_clip_points(mids) * dpr, strict=True):
            assert near(mask, xy), f"no bone pixel near {sk.names[name]} at {xy}"
    # and empty space is background: far left of the figure, level with the hips
    empty = view.project_clip_points(np.array([[-150.0, 95.0, 0.0]]))[0] * dpr
    assert not near(mask, empty, r=4)
    x, y = (round(c) for c in empty)
    assert np.abs(rgb[y, x].astype(float) - bg).max() < 8


def test_the_whole_figure_is_framed_in_the_view(view):
    _, p, ends = stick_figure()
    px = view.project_clip_points(np.concatenate([p, ends]))
    assert np.all((px > 0) & (px < (W, H)))
    assert np.ptp(px[:, 1]) > 0.4 * H  # big enough to work on


def test_selected_joint_and_goal_markers_are_drawn_in_their_colours(view):
    _, p, _ = stick_figure()
    view.frame_character(None, fill=0.4)  # room around the figure for the goal
    view.set_selected_joint(4)
    goal = p[4] + (30.0, 60.0, 0.0)
    view.set_goal_markers([GoalMarker(0, 0, goal, 1.0, p[4])])
    rgb = frame_rgb(view).astype(float)
    dpr = view.devicePixelRatioF()
    sel = view.project_clip_points(p[4:5])[0] * dpr
    x, y = (round(c) for c in sel)
    np.testing.assert_allclose(rgb[y, x], np.array(colors.SELECTED[:3]) * 255, atol=25)
    g = view.project_clip_points(goal[None])[0] * dpr
    x, y = (round(c) for c in g)
    np.testing.assert_allclose(rgb[y, x], (255, 0, 0), atol=25)  # activity 1 = red
    # the goal -> effector line is drawn (activity > 0), in the goal's colour
    mid = view.project_clip_points(((goal + p[4]) / 2)[None])[0] * dpr
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
    assert near(red, mid)
    # inactive goals get no line
    view.set_goal_markers([GoalMarker(0, 0, goal, 0.0, p[4])])
    rgb = frame_rgb(view).astype(float)
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
    green = (rgb[..., 1] > 150) & (rgb[..., 0] < 80)
    assert not near(red | green, mid)
    assert near(green, g)


def test_ghost_can_be_hidden(view):
    _, p, _ = stick_figure()
    ghost = p + np.array([80.0, 0.0, 0.0])
    view.set_ghost_pose(ghost)
    dpr = view.devicePixelRatioF()
    mid = view.project_clip_points(((ghost[1] + ghost[2]) / 2)[None])[0] * dpr
    bg = np.array(colors.BACKGROUND[:3]) * 255

    def lit() -> bool:
        rgb = frame_rgb(view).astype(float)
        return bool((np.abs(rgb - bg).max(axis=-1) > 12)[int(mid[1]), int(mid[0])])

    assert lit()
    view.set_ghost_visible(False)
    assert not lit()


# -------------------------------------------------------------------------------- mouse


def test_click_on_a_joint_emits_its_index_and_empty_space_minus_one(view, qtbot):
    _, p, _ = stick_figure()
    px = view.project_clip_points(p)
    for j in (2, 4, 6, 8):  # head, hands, a foot: apart from every other joint on screen
        with qtbot.waitSignal(view.jointClicked) as sig:
            qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=QtCore.QPoint(*map(round, px[j])))
        assert sig.args == [j]
    with qtbot.waitSignal(view.jointClicked) as sig:
        qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=QtCore.QPoint(15, 15))
    assert sig.args == [-1]


def test_click_on_an_effector_ring_emits_effector_clicked(view, qtbot):
    _, p, _ = stick_figure()
    view.set_effectors(p[[4, 6]], np.array([0.2, 0.9]), 0)
    xy = view.project_clip_points(p[6:7])[0]
    with qtbot.waitSignal(view.effectorClicked) as sig:
        qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=QtCore.QPoint(*map(round, xy)))
    assert sig.args == [1]


def record(view) -> dict[str, list]:
    got: dict[str, list] = {"clicked": [], "started": [], "moved": [], "finished": []}
    view.goalClicked.connect(lambda c, g: got["clicked"].append((c, g)))
    view.goalDragStarted.connect(lambda c, g: got["started"].append((c, g)))
    view.goalDragMoved.connect(lambda c, g, pos: got["moved"].append((c, g, np.array(pos))))
    view.goalDragFinished.connect(lambda c, g, pos: got["finished"].append((c, g, np.array(pos))))
    return got


def hand_goal(view, constraint: int = 0) -> tuple[np.ndarray, dict[str, list], np.ndarray]:
    """One goal marker of `constraint` up and forward of the figure's left hand, its signals
    recorded: (the goal, what `record` collects, the goal's pixel)."""
    _, p, _ = stick_figure()
    goal = p[4] + (10.0, 40.0, 5.0)
    view.set_goal_markers([GoalMarker(constraint, 0, goal, 0.6, p[4])])
    return goal, record(view), view.project_clip_points(goal[None])[0]


def drag(view, start_xy, steps, mods=None):
    mouse(view, "press", start_xy, mods=mods)
    for dx, dy in steps:
        mouse(view, "move", (start_xy[0] + dx, start_xy[1] + dy), mods=mods)
    last = (start_xy[0] + steps[-1][0], start_xy[1] + steps[-1][1])
    mouse(view, "release", last, mods=mods)


STEPS = [(3, 2), (10, -6), (25, -15), (40, -30), (60, -35)]


def clip_forward(view) -> np.ndarray:
    """Camera forward in clip coordinates (Y-up clip: undo the display turn)."""
    view_m, _, _ = view.view_matrices()
    from defmove_gui.viewport.camera import display_rotation

    return display_rotation("y").T @ picking.camera_forward(view_m)


def test_drag_moves_the_goal_on_the_camera_facing_plane(view):
    _, p, _ = stick_figure()
    goal = p[4] + (10.0, 40.0, 5.0)
    view.set_goal_markers(
        [GoalMarker(0, 0, p[2] + 50.0, 0.3, p[2]), GoalMarker(2, 1, goal, 0.6, p[4])]
    )
    got = record(view)
    start = view.project_clip_points(goal[None])[0]
    drag(view, start, STEPS)
    assert got["clicked"] == [(2, 1)]
    assert got["started"] == [(2, 1)]
    assert len(got["moved"]) >= 4 and all(m[:2] == (2, 1) for m in got["moved"])
    assert [f[:2] for f in got["finished"]] == [(2, 1)]
    fwd = clip_forward(view)
    positions = [m[2] for m in got["moved"]] + [got["finished"][0][2]]
    # the first step is under the drag threshold; every later one moved the goal
    for pos, step in zip(positions, [*STEPS[1:], STEPS[-1]], strict=True):
        assert pos.shape == (3,)
        assert abs(np.dot(pos - goal, fwd)) < 1e-6 * 180  # on the plane through the goal
        # and the goal follows the mouse: it projects under the pointer
        np.testing.assert_allclose(view.project_clip_points(pos[None])[0], start + step, atol=1.0)
    end = got["finished"][0][2]
    assert np.linalg.norm(end - goal) > 10.0


def test_drag_with_x_held_stays_on_the_world_x_axis(view, qtbot):
    goal, got, start = hand_goal(view)
    qtbot.keyPress(view, Qt.Key.Key_X)
    drag(view, start, STEPS)
    qtbot.keyRelease(view, Qt.Key.Key_X)
    positions = [m[2] for m in got["moved"]] + [got["finished"][0][2]]
    for pos in positions:
        np.testing.assert_allclose(pos[1:], goal[1:], atol=1e-9)  # y and z untouched
    assert abs(positions[-1][0] - goal[0]) > 10.0  # and x really moved
    # after the key is released the next drag is free again
    _, got2, _ = hand_goal(view)
    drag(view, start, STEPS)
    assert np.abs(got2["finished"][0][2][1:] - goal[1:]).max() > 1.0


def test_a_click_without_motion_selects_but_does_not_drag(view):
    _, got, xy = hand_goal(view, constraint=3)
    mouse(view, "press", xy)
    mouse(view, "move", xy + 1.0)
    mouse(view, "release", xy + 1.0)
    assert got["clicked"] == [(3, 0)]
    assert got["started"] == got["moved"] == got["finished"] == []


def test_right_drag_orbits_and_the_picture_follows(view):
    _, p, _ = stick_figure()
    before = view.project_clip_points(p)
    mouse(
        view,
        "press",
        (300, 200),
        button=Qt.MouseButton.RightButton,
        buttons=Qt.MouseButton.RightButton,
    )
    mouse(view, "move", (360, 200), buttons=Qt.MouseButton.RightButton)
    mouse(view, "release", (360, 200), button=Qt.MouseButton.RightButton)
    after = view.project_clip_points(p)
    assert np.abs(after - before).max() > 5.0
    # picking still agrees with the new camera
    got = []
    view.jointClicked.connect(got.append)
    mouse(view, "press", after[2])
    mouse(view, "release", after[2])
    assert got == [2]


# ------------------------------------------------------------------------------ up axis


def test_z_up_and_y_up_twins_look_the_same(qtbot, view):
    _, p_y, _ = stick_figure("y")
    px_y = view.project_clip_points(p_y)
    sk_z, p_z, ends_z = stick_figure("z")
    view.set_skeleton(sk_z, "z", 180.0)
    view.set_pose(p_z, ends_z)
    np.testing.assert_allclose(view.project_clip_points(p_z), px_y, atol=1e-6)


def test_a_z_up_clip_is_shown_upright(view, shared_bvh_dir):
    clip = read_bvh(shared_bvh_dir / "fair1_jumping_zup.bvh")
    pose = forward_kinematics(clip.skeleton, clip.channels[:1])
    ends, _ = end_site_positions(clip.skeleton, pose)
    names = clip.skeleton.names
    head, feet = names.index("Head"), [names.index("LeftFoot"), names.index("RightFoot")]
    view.set_skeleton(clip.skeleton, "z", 45.0)
    view.set_pose(pose.p_world[0], ends[0])
    px = view.project_clip_points(pose.p_world[0])
    assert px[feet, 1].min() - px[head, 1] > 0.3 * H  # head well above the feet on screen
    # the same clip taken for Y-up lies on its back: the test can tell the difference
    view.set_skeleton(clip.skeleton, "y", 45.0)
    view.set_pose(pose.p_world[0], ends[0])
    px = view.project_clip_points(pose.p_world[0])
    assert not px[feet, 1].min() - px[head, 1] > 0.3 * H


def nav_drag(view, button, dxy, mods=None):
    a = np.array([300.0, 200.0])
    mouse(view, "press", a, button=button, buttons=button, mods=mods)
    for t in (0.25, 0.5, 1.0):
        mouse(view, "move", a + t * np.asarray(dxy), buttons=button, mods=mods)
    mouse(view, "release", a + dxy, button=button, mods=mods)


def test_middle_drag_pans_with_the_mouse(view):
    _, p, _ = stick_figure()
    before = view.project_clip_points(p[:1])[0]
    nav_drag(view, Qt.MouseButton.MiddleButton, (40.0, 25.0))
    after = view.project_clip_points(p[:1])[0]
    # the picture moves with the hand, as in every DCC tool
    np.testing.assert_allclose(after - before, (40.0, 25.0), atol=6.0)


def test_alt_left_orbits_instead_of_grabbing_and_alt_right_zooms(view):
    _, p, _ = stick_figure()
    goal, got, xy = hand_goal(view)
    alt = Qt.KeyboardModifier.AltModifier
    mouse(view, "press", xy, mods=alt)
    mouse(view, "move", xy + np.array([40.0, 0.0]), mods=alt)
    mouse(view, "release", xy + np.array([40.0, 0.0]), mods=alt)
    assert got["clicked"] == got["started"] == []
    assert np.abs(view.project_clip_points(goal[None])[0] - xy).max() > 5.0
    # Alt+right: drag right zooms in (the figure grows on screen)
    span = np.ptp(view.project_clip_points(p)[:, 1])
    nav_drag(view, Qt.MouseButton.RightButton, (60.0, 0.0), mods=alt)
    assert np.ptp(view.project_clip_points(p)[:, 1]) > 1.1 * span


def test_wheel_zooms_and_f_frames_the_character_again(view, qtbot):
    _, p, _ = stick_figure()
    framed = view.project_clip_points(p)
    ev = QtGui.QWheelEvent(
        QtCore.QPointF(300, 200),
        view.mapToGlobal(QtCore.QPointF(300, 200)),
        QtCore.QPoint(0, 0),
        QtCore.QPoint(0, -600),  # away from the scene: zoom out
        Qt.MouseButton.NoButton,
        Qt.KeyboardModifier.NoModifier,
        Qt.ScrollPhase.NoScrollPhase,
        False,
    )
    QtWidgets.QApplication.sendEvent(view, ev)
    assert np.ptp(view.project_clip_points(p)[:, 1]) < 0.8 * np.ptp(framed[:, 1])
    qtbot.keyClick(view, Qt.Key.Key_F)
    np.testing.assert_allclose(view.project_clip_points(p), framed, atol=1.0)


def test_follow_root_keeps_the_character_in_place_on_screen(view):
    _, p, ends = stick_figure()
    shift = np.array([120.0, 0.0, -80.0])
    root_before = view.project_clip_points(p[:1])[0]
    view.set_pose(p + shift, ends + shift)
    assert np.abs(view.project_clip_points(p[:1] + shift)[0] - root_before).max() > 20.0
    view.set_pose(p, ends)
    view.set_follow_root(True)
    view.set_pose(p + shift, ends + shift)
    np.testing.assert_allclose(view.project_clip_points(p[:1] + shift)[0], root_before, atol=1e-6)


def test_trajectories_are_drawn_original_dim_and_edited_bright(view):
    _, p, _ = stick_figure()
    view.frame_character(None, fill=0.4)  # room around the figure for the paths
    t = np.linspace(0.0, 2.0 * np.pi, 60)[:, None]
    original = p[4] + 30.0 * np.c_[np.zeros_like(t), np.sin(t), np.cos(t)] + (60.0, 0.0, 0.0)
    edited = original + np.array([0.0, 70.0, 0.0])
    view.set_trajectories(original, edited)
    rgb = frame_rgb(view).astype(float)
    dpr = view.devicePixelRatioF()
    bg = np.array(colors.BACKGROUND[:3]) * 255

    def brightness_at(path):
        px = view.project_clip_points(path[::7]) * dpr
        return [np.abs(rgb[round(y), round(x)] - bg).max() for x, y in px]

    dim, bright = brightness_at(original), brightness_at(edited)
    assert min(dim) > 10  # drawn...
    assert np.median(bright) > np.median(dim) + 40  # ...and the edit stands out
    view.set_trajectories(None, None)
    rgb = frame_rgb(view).astype(float)
    assert max(brightness_at(edited)) < 8


def test_framing_survives_a_resize_until_the_user_moves_the_camera(view, qtbot):
    _, p, _ = stick_figure()
    view.widget.resize(300, 480)  # narrower: the arms would be cut off without re-framing
    qtbot.waitUntil(lambda: view.width() == 300)
    px = view.project_clip_points(p)
    assert np.all((px > 0) & (px < (300, 480)))
    nav_drag(view, Qt.MouseButton.RightButton, (30.0, 0.0))
    before = view.project_clip_points(p)
    view.widget.resize(320, 480)
    qtbot.waitUntil(lambda: view.width() == 320)
    # the user's camera is left alone (only the aspect changed, so the centre stays put)
    assert abs(view.project_clip_points(p)[0, 1] - before[0, 1]) < 1.0


def test_shift_reuses_the_last_axis_and_y_keeps_to_the_clip_up_axis(view, qtbot):
    _, p, _ = stick_figure()
    goal = p[4] + (10.0, 40.0, 5.0)
    start = view.project_clip_points(goal[None])[0]
    steps = [(3, 2), (10, -20), (20, -45)]  # mostly upwards on screen
    qtbot.keyPress(view, Qt.Key.Key_Y)
    view.set_goal_markers([GoalMarker(0, 0, goal, 0.6, p[4])])
    got = record(view)
    drag(view, start, steps)
    qtbot.keyRelease(view, Qt.Key.Key_Y)
    end = got["finished"][0][2]
    np.testing.assert_allclose(end[[0, 2]], goal[[0, 2]], atol=1e-9)  # clip Y is up here
    assert end[1] - goal[1] > 10.0  # dragged up on screen = up in the clip
    # Shift alone: the last axis again
    view.set_goal_markers([GoalMarker(0, 0, goal, 0.6, p[4])])
    got = record(view)
    drag(view, start, [(3, 2), (30, -10), (60, -15)], mods=Qt.KeyboardModifier.ShiftModifier)
    end = got["finished"][0][2]
    np.testing.assert_allclose(end[[0, 2]], goal[[0, 2]], atol=1e-9)


def test_a_drag_move_is_drawn_with_the_pose_solved_for_it_in_one_frame(view, qtbot):
    """A goal drag's move does not repaint the view by itself: the repaint waits for the next
    pose (the preview solved for the move) or POSE_WAIT_MS, so the moved marker and its pose
    reach the screen in one frame instead of two."""
    from defmove_gui.viewport.skeleton_view import POSE_WAIT_MS

    _, p, ends = stick_figure()
    _goal, _got, start = hand_goal(view)
    swapped = []
    view.frameSwapped.connect(lambda: swapped.append(1))
    qtbot.wait(50)  # the figure and the marker drawn
    mouse(view, "press", start)
    for dx, dy in STEPS[:3]:
        mouse(view, "move", (start[0] + dx, start[1] + dy))
    swapped.clear()
    QtWidgets.QApplication.processEvents()
    assert not swapped, "the move repainted before its pose arrived"
    view.set_pose(p + np.array([5.0, 0.0, 0.0]), ends)  # the preview's pose
    qtbot.waitUntil(lambda: bool(swapped), timeout=2000)
    # With no pose coming, the move is drawn anyway once the wait is over.
    mouse(view, "move", (start[0] + 50, start[1] - 30))
    swapped.clear()
    QtWidgets.QApplication.processEvents()
    assert not swapped
    qtbot.wait(POSE_WAIT_MS + 30)
    assert swapped
    mouse(view, "release", (start[0] + 50, start[1] - 30))
