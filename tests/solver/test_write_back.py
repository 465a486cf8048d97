"""The compiled write-back (kernels.write_back, Problem.channels) gives what the numpy and scipy
write-back gives (`numpy_channels`, here), to rounding: Euler angles of every order, at and
near gimbal lock, continuous with the reference. Its inverse (`Problem.unknowns`, the drag's
start: compiled kernels.free_row_offsets) gives back the unknowns and scipy's rotation vectors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from benchmarks.bench_solver import reference_set
from solver.files.bvh import read_bvh
from solver.ik import kernels as kn
from solver.ik.edit import prepare_edit
from solver.ik.problem import clamp_limits
from solver.rotations import AXIS_INDEX, euler_to_matrix, matrix_to_euler
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from tests.conftest import REPO, SHARED_BVH


def numpy_channels(pb, frames: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """`Problem.channels` in numpy and scipy: the reference the kernel is held to."""
    sk = pb.clip.skeleton
    plan = pb.plan
    cols = plan.columns
    out = clamp_limits(pb.clip.channels[frames], pb.bound.limits)
    original = out.copy()
    rot = sk.channel_is_rotation[cols]
    values = np.where(rot, np.degrees(theta), theta)
    values = np.where(theta == pb.theta0[pb.rows(frames)], out[:, cols], values)
    out[:, cols] = values
    # Free rows, grouped by rotation order: one conversion per order for every frame.
    free = np.flatnonzero(plan.free_rot)
    orders = {sk.rotation_order[int(plan.joints[r])] for r in free}
    for order in sorted(orders):
        rows = [r for r in free if sk.rotation_order[int(plan.joints[r])] == order]
        jc = np.array([sk.rotation_columns[int(plan.joints[r])] for r in rows])  # (g, 3)
        w = theta[:, plan.free_idx[rows]]  # (k, g, 3)
        moved = np.any(w != 0.0, axis=2)  # (k, g): exactly the original where not turned
        out[:, jc] = original[:, jc]
        if not moved.any():
            continue
        fi, gi = np.nonzero(moved)
        ref = np.radians(original[fi[:, None], jc[gi]])  # (N, 3)
        R = Rotation.from_rotvec(w[fi, gi]).as_matrix() @ euler_to_matrix(ref, order)
        out[fi[:, None], jc[gi]] = np.degrees(matrix_to_euler(R, order, reference=ref))
    return clamp_limits(out, pb.bound.limits)


ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


@pytest.mark.parametrize("order", ORDERS)
def test_euler_from_matrix_matches_matrix_to_euler(order):
    rng = np.random.default_rng(7)
    angles = rng.uniform(-np.pi, np.pi, size=(400, 3))
    angles[:100, 1] = np.pi / 2 * rng.choice([-1.0, 1.0], size=100)  # gimbal lock
    angles[100:150, 1] = np.pi / 2 - 1e-5  # near it
    ref = angles + rng.normal(size=angles.shape) * 0.3
    R = euler_to_matrix(angles, order)
    want = matrix_to_euler(R, order, reference=ref)
    axes = [AXIS_INDEX[a] for a in order]
    got = np.empty(3)
    for f in range(len(R)):
        kn._euler_from_matrix(R[f], *axes, ref[f], got)
        np.testing.assert_allclose(euler_to_matrix(got, order), R[f], atol=1e-12)
        if f >= 100:  # away from the lock the triple is unique given the reference
            np.testing.assert_allclose(got, want[f], atol=1e-8)
        else:  # at the lock: the reference's third angle kept, as matrix_to_euler does
            np.testing.assert_allclose(got[2], want[f, 2], atol=1e-6)


def _cases():
    hop = read_bvh(SHARED_BVH / "cmu_131_03_hop_meters.bvh")
    hop = hop.with_channels(hop.channels[:200])
    yield hop, constraint_set_from_dict(reference_set(hop))
    demo = read_bvh(REPO / "resources" / "demo_dance.bvh")
    for name in ("demo_constraints.json", "demo_v2.json"):
        yield demo, load_constraint_set(REPO / "resources" / name)


@pytest.mark.parametrize("case", list(_cases()), ids=["hop", "demo", "demo_v2"])
def test_write_back_matches_numpy(case):
    clip, cset = case
    pb = prepare_edit(clip, bind_constraint_set(cset, clip)).problem
    fr = np.flatnonzero(pb.active)
    rng = np.random.default_rng(3)
    theta = pb.theta0[pb.rows(fr)] + rng.normal(size=(fr.size, pb.n)) * 0.8
    theta[::3] = pb.theta0[pb.rows(fr[::3])]  # frames left at their start: the original exactly
    theta[1::3, : pb.n // 2] = pb.theta0[pb.rows(fr[1::3]), : pb.n // 2]
    got = pb.channels(fr, theta)
    want = numpy_channels(pb, fr, theta)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got[::3], want[::3])


@pytest.mark.parametrize("case", list(_cases()), ids=["hop", "demo", "demo_v2"])
def test_unknowns_invert_the_write_back(case):
    clip, cset = case
    pb = prepare_edit(clip, bind_constraint_set(cset, clip)).problem
    fr = np.flatnonzero(pb.active)[::5]
    rng = np.random.default_rng(5)
    theta = pb.theta0[pb.rows(fr)] + rng.normal(size=(fr.size, pb.n)) * 0.5
    channels = pb.channels(fr, theta)
    sk, plan = clip.skeleton, pb.plan
    free = plan.dof_slot >= 6
    for i, f in enumerate(fr):
        got = pb.unknowns(int(f), channels[i])
        # theta inside the limits and ω below π come back (up to the Euler round trip).
        want = np.clip(theta[i], pb.lower, pb.upper)
        assert np.all(np.abs(want[free]) < np.pi)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        # The free rows' ω is scipy's rotation vector of R R0ᵀ.
        original = clamp_limits(clip.channels[f : f + 1], pb.bound.limits)[0]
        for r in np.flatnonzero(plan.free_rot):
            j = int(plan.joints[r])
            cols, order = list(sk.rotation_columns[j]), sk.rotation_order[j]
            R = euler_to_matrix(np.radians(channels[i, cols]), order)
            R0 = euler_to_matrix(np.radians(original[cols]), order)
            np.testing.assert_allclose(
                got[plan.free_idx[r]], Rotation.from_matrix(R @ R0.T).as_rotvec(), atol=1e-12
            )
        # The original pose is exactly no offset.
        assert not pb.unknowns(int(f), original)[free].any()
