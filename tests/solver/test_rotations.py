"""Rotation conventions against scipy, and Euler unwrapping to a reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from solver.files.bvh import read_bvh
from solver.rotations import (
    elementary_rotation,
    euler_to_matrix,
    matrix_to_euler,
    matrix_to_quat_xyzw,
    unwrap_to_reference,
)
from tests.conftest import SHARED_BVH

ORDERS3 = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
ORDERS12 = ["X", "Y", "Z", "XY", "YX", "XZ", "ZX", "YZ", "ZY"]
rng = np.random.default_rng(20261213)


@pytest.mark.parametrize("axis", "XYZ")
def test_elementary_rotation_is_scipy_right_handed(axis: str):
    angles = rng.uniform(-7, 7, 50)
    expected = Rotation.from_euler(axis, angles[:, None]).as_matrix()
    assert np.allclose(elementary_rotation(axis, angles), expected, atol=1e-15)
    # a quarter turn about Z takes x to y (right-handed, column vectors)
    if axis == "Z":
        assert np.allclose(elementary_rotation("Z", np.pi / 2) @ [1, 0, 0], [0, 1, 0])


@pytest.mark.parametrize("order", ORDERS3 + ORDERS12)
def test_euler_to_matrix_is_intrinsic_in_listed_order(order: str):
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, (40, len(order)))
    expected = Rotation.from_euler(order.upper(), angles).as_matrix()  # upper case: intrinsic
    assert np.allclose(euler_to_matrix(angles, order), expected, atol=1e-14)
    # and it is the product of elementary rotations, first listed outermost
    one = np.eye(3)
    for n, axis in enumerate(order):
        one = one @ elementary_rotation(axis, angles[0, n])
    assert np.allclose(euler_to_matrix(angles[0], order), one, atol=1e-15)


def test_euler_to_matrix_shapes():
    assert euler_to_matrix(np.zeros((4, 5, 0)), "").shape == (4, 5, 3, 3)
    assert np.array_equal(
        euler_to_matrix(np.zeros((2, 0)), ""), np.broadcast_to(np.eye(3), (2, 3, 3))
    )
    with pytest.raises(ValueError):
        euler_to_matrix(np.zeros((3, 2)), "XYZ")


@pytest.mark.parametrize("order", ORDERS3 + ORDERS12)
def test_matrix_to_euler_inverts_euler_to_matrix(order: str):
    angles = rng.uniform(-np.pi, np.pi, (500, len(order)))
    R = euler_to_matrix(angles, order)
    back = matrix_to_euler(R, order)
    assert back.shape == angles.shape
    assert np.allclose(euler_to_matrix(back, order), R, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS3 + ORDERS12)
def test_reference_recovers_unwrapped_angles_exactly(order: str):
    # Angles far outside (-180, 180] and middle angles beyond 90 degrees: with themselves as the
    # reference, the decomposition must give them back, not an equivalent triple.
    angles = rng.uniform(-4 * np.pi, 4 * np.pi, (500, len(order)))
    R = euler_to_matrix(angles, order)
    back = matrix_to_euler(R, order, reference=angles)
    assert np.allclose(back, angles, atol=1e-9)


def test_reference_picks_the_nearer_of_the_two_triples():
    a = np.radians([200.0, 120.0, -190.0])  # middle angle beyond 90: scipy gives the other triple
    R = euler_to_matrix(a, "ZXY")
    plain = matrix_to_euler(R, "ZXY")
    assert abs(plain[1]) <= np.pi / 2 + 1e-12
    assert not np.allclose(plain, a)
    assert np.allclose(matrix_to_euler(R, "ZXY", reference=a), a, atol=1e-12)


def test_unwrap_to_reference():
    ref = np.radians([370.0, -190.0, 0.0])
    got = unwrap_to_reference(np.radians([10.0, 170.0, 359.0]), ref)
    assert np.allclose(np.degrees(got), [370.0, -190.0, -1.0])
    assert np.all(np.abs(got - ref) <= np.pi)


def test_continuous_through_wraps_with_previous_frame_as_reference():
    """A rotation spinning past 180 degrees stays continuous when each frame refers to the last."""
    t = np.linspace(0, 1, 400)
    true = np.stack([np.radians(700 * t), np.radians(60 * np.sin(6 * t)), np.radians(-500 * t)], 1)
    R = euler_to_matrix(true, "ZXY")
    out = np.empty_like(true)
    ref = true[0]
    for i in range(len(t)):
        out[i] = ref = matrix_to_euler(R[i], "ZXY", reference=ref)
    assert np.abs(np.diff(out, axis=0)).max() < np.radians(5)
    assert np.allclose(out, true, atol=1e-9)


def test_real_channels_survive_matrix_round_trip_with_reference():
    """Pirouette: root angles up to 573 degrees and +-180 wraps on rShldr; every joint's own
    order; with the original values as reference, the values come back unchanged."""
    clip = read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")
    sk = clip.skeleton
    assert np.abs(clip.channels[:, list(sk.rotation_columns[0])]).max() > 360
    for j, order in enumerate(sk.rotation_order):
        if not order:
            continue
        deg = clip.channels[:, list(sk.rotation_columns[j])]
        R = euler_to_matrix(np.radians(deg), order)
        back = np.degrees(matrix_to_euler(R, order, reference=np.radians(deg)))
        assert np.allclose(back, deg, atol=1e-7), sk.names[j]


@pytest.mark.parametrize("order", ORDERS3)
def test_gimbal_lock_keeps_the_reference_and_does_not_warn(order: str):
    # At +-90 degrees on the middle axis only a + c or a - c is defined; with a reference the
    # reference's third angle is kept, so a curve through the lock stays continuous. pytest runs
    # with warnings as errors: scipy's gimbal-lock warning must not escape either.
    a = np.radians([[30.0, 90.0, 10.0], [-45.0, -90.0, 80.0], [200.0, 90.0, -370.0]])
    R = euler_to_matrix(a, order)
    back = matrix_to_euler(R, order, reference=a)
    assert np.allclose(back, a, atol=1e-9)
    plain = matrix_to_euler(R, order)  # without a reference: some valid triple
    assert np.allclose(euler_to_matrix(plain, order), R, atol=1e-9)


def test_reference_broadcasts_over_frames_and_joints():
    angles = rng.uniform(-3 * np.pi, 3 * np.pi, (7, 5, 3))
    angles[2, 3, 1] = np.pi / 2  # one locked entry among many
    R = euler_to_matrix(angles, "ZXY")
    back = matrix_to_euler(R, "ZXY", reference=angles)
    assert back.shape == (7, 5, 3)
    assert np.allclose(back, angles, atol=1e-9)


def test_quaternion_layout_is_xyzw():
    R = elementary_rotation("Z", np.array([np.pi / 2]))
    assert np.allclose(matrix_to_quat_xyzw(R), [[0, 0, np.sqrt(0.5), np.sqrt(0.5)]])
