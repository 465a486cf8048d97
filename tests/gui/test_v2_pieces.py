"""The Qt-free pieces of the editor's v2 support: kinds, the gizmo's geometry, Euler angles."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from defmove_gui import commands as cmd
from defmove_gui.viewport import picking
from defmove_gui.viewport import rotate_gizmo as rg
from defmove_gui.widgets.error_plot import angle_tolerance_deg, is_angle
from defmove_gui.widgets.rotation_field import EULER_ORDERS, euler_degrees, quaternion
from solver.sets.io import constraint_set_to_dict, dump_constraint_set, parse_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.gui.conftest import farthest_from


def test_adding_each_kind_writes_version_2_and_reads_back():
    cset = ConstraintSet()
    for kind in cmd.CONSTRAINT_KINDS:
        cset, k = cmd.add_kind_constraint_edit(cset, kind, "lHand", aim_axis=(0.0, 0.0, -1.0))
        assert cmd.constraint_kind(cset.constraints[k]) == kind
    assert [c.priority for c in cset.constraints] == [1, 2, 3, 4]
    com = cset.constraints[3]
    assert com.effector == "centre_of_mass" and com.constrain == "line"
    assert cset.constraints[2].direction == (0.0, 0.0, -1.0)
    assert constraint_set_to_dict(cset)["version"] == 2
    assert parse_constraint_set(dump_constraint_set(cset)) == cset
    only_point, _ = cmd.add_kind_constraint_edit(ConstraintSet(), "point", "lHand")
    assert constraint_set_to_dict(only_point)["version"] == 1  # v1 stays v1


def test_changing_kind_keeps_the_goals_the_new_kind_takes():
    q = (0.0, 0.0, 0.0, 1.0)
    c = Constraint(
        "c",
        "lHand",
        2,
        goals=(
            Goal("position", (1.0, 2.0, 3.0), (0, 1, 2, 3)),
            Goal("offset", (0, 0, 1), (0, 1, 2, 3)),
        ),
    )
    cset = ConstraintSet(constraints=(c,))
    aim = cmd.change_kind_edit(cset, 0, "aim", joint="lHand", aim_axis=(1.0, 0.0, 0.0))
    assert aim.constraints[0].constrain == "aim" and len(aim.constraints[0].goals) == 1
    rot = cmd.change_kind_edit(cset, 0, "orientation", joint="lHand")
    assert rot.constraints[0].goals == () and rot.constraints[0].direction is None
    com = cmd.change_kind_edit(cset, 0, "centre of mass", joint="lHand")
    assert com.constraints[0].is_centre_of_mass and len(com.constraints[0].goals) == 2
    back = cmd.change_kind_edit(com, 0, "point", joint="rHand")
    assert back.constraints[0].effector == "rHand" and back.constraints[0].constrain == "point"
    with_rot = Constraint(
        "o", "lHand", 1, constrain="orientation", goals=(Goal("turn", q, (0, 1, 2, 3)),)
    )
    assert (
        cmd.change_kind_edit(ConstraintSet(constraints=(with_rot,)), 0, "point", joint="x")
        .constraints[0]
        .goals
        == ()
    )


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_turning_about_an_own_axis_is_a_right_product(axis):
    start = Rotation.from_euler("ZXY", [30, -20, 75], degrees=True)
    q = rg.turned_about_own_axis(start.as_quat(), axis, 0.4)
    rel = Rotation.from_matrix(start.as_matrix().T @ Rotation.from_quat(q).as_matrix())
    expected = np.zeros(3)
    expected[axis] = 0.4
    np.testing.assert_allclose(rel.as_rotvec(), expected, atol=1e-12)
    # a turn goal: its target (rotation . q0) turns about the target's own axis
    q0 = Rotation.from_euler("xyz", [5, 50, -10], degrees=True).as_matrix()
    qt = rg.turned_about_own_axis(start.as_quat(), axis, 0.4, q0)
    target0 = start.as_matrix() @ q0
    target1 = Rotation.from_quat(qt).as_matrix() @ q0
    np.testing.assert_allclose(
        Rotation.from_matrix(target0.T @ target1).as_rotvec(), expected, atol=1e-12
    )


def _camera() -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]:
    """(view, projection, viewport) of a 45° perspective camera looking down -z at the
    origin from z = 20, on a 400 x 400 viewport."""
    view = np.eye(4)
    view[2, 3] = -20.0
    f, n, fa = 1.0 / np.tan(np.radians(22.5)), 0.1, 100.0
    proj = np.array(
        [
            [f, 0, 0, 0],
            [0, f, 0, 0],
            [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)],
            [0, 0, -1, 0],
        ]
    )
    return view, proj, (0.0, 0.0, 400.0, 400.0)


def test_rings_lie_about_their_axes_and_a_press_on_one_picks_it():
    axes = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    centre = np.array([1.0, 2.0, 3.0])
    rings = rg.ring_points(centre, axes, 2.0)
    for i, ring in enumerate(rings):
        np.testing.assert_allclose((ring - centre) @ axes[:, i], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(ring - centre, axis=1), 2.0)
    view, proj, vp = _camera()

    for i in range(3):
        px, _ = picking.project(rings[i], view, proj, vp)
        others = np.concatenate(
            [picking.project(rings[j], view, proj, vp)[0] for j in range(3) if j != i]
        )
        p = px[farthest_from(px, others)]
        assert rg.pick_ring(rings, p, view, proj, vp) == i
    assert rg.pick_ring(rings, (2.0, 2.0), view, proj, vp) == -1


def test_a_ring_drag_measures_the_angle_turned_on_its_plane():
    view, proj, vp = _camera()

    axes = np.eye(3)
    rings = rg.ring_points(np.zeros(3), axes, 3.0)
    start = picking.project(np.array([[3.0, 0.0, 0.0]]), view, proj, vp)[0][0]
    d = rg.start_ring_drag(0, 0, 2, start, rings, np.zeros(3), axes, view, proj, vp)
    end_world = np.array([[3.0 * np.cos(0.5), 3.0 * np.sin(0.5), 0.0]])
    end = picking.project(end_world, view, proj, vp)[0][0]
    origin, direction = picking.unproject_ray(end, view, proj, vp)
    assert d.angle_for(end, origin, direction) == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_angles_round_trip_in_every_order(order):
    angles = (12.0, -34.0, 56.0)
    q = quaternion(angles, order)
    np.testing.assert_allclose(euler_degrees(q, order), angles, atol=1e-9)
    # intrinsic, as a BVH channel list reads: R = R_first R_second R_third
    R = np.eye(3)
    for axis, a in zip(order, angles, strict=True):
        R = R @ Rotation.from_euler(axis.lower(), a, degrees=True).as_matrix()
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)


def test_angle_errors_are_told_apart_and_met_within_a_hundredth_of_a_degree():
    assert is_angle(Constraint("o", "lHand", 1, constrain="orientation"))
    assert is_angle(Constraint("a", "head", 1, constrain="aim", direction=(0, 0, 1)))
    assert not is_angle(Constraint("p", "head", 1))
    assert 0.0 < angle_tolerance_deg() < 0.01
