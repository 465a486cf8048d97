"""The prepared problem computes the original pose of only the chains its goal tracks read
(`problem.track_joints`): the same arrays as from the whole skeleton's FK. That FK is compiled
(`problem.compiled_pose`): numpy's `forward_kinematics` to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_solver import reference_set
from solver.files.bvh import read_bvh
from solver.ik import problem as pb
from solver.kinematics import forward_kinematics
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from tests.conftest import REPO, SHARED_BVH


def _cases():
    demo = read_bvh(REPO / "resources" / "demo_dance.bvh")
    for name in ("demo_constraints.json", "demo_v2.json"):
        yield name, demo, load_constraint_set(REPO / "resources" / name)
    hop = read_bvh(SHARED_BVH / "cmu_131_03_hop_meters.bvh")
    hop = hop.with_channels(hop.channels[:300])
    yield "reference hop", hop, constraint_set_from_dict(reference_set(hop))


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_problem_from_the_tracks_chains_equals_the_whole_skeletons(case, monkeypatch):
    name, clip, cset = case
    bound = bind_constraint_set(cset, clip)
    needed = {j for t in pb.track_joints(bound) for j in clip.skeleton.chain(t)}
    if name == "reference hop":  # feet, elbow and wrist: a subset is computed
        assert len(needed) < clip.skeleton.n_joints
    fast = pb.build_problem(clip, bound)
    whole = pb.compiled_pose  # every joint, as before the subset

    def full_pose(clip_, frames=None, joints=None):
        pose = whole(clip_.skeleton, clip_.channels)
        return pb.Pose(pose.R_world[frames], pose.p_world[frames])

    monkeypatch.setattr(pb, "original_pose", full_pose)
    slow = pb.build_problem(clip, bound)
    for a, b in zip(fast.task_args, slow.task_args, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast.theta0, slow.theta0)
    np.testing.assert_array_equal(fast.base_values, slow.base_values)


def test_the_chains_pose_is_nan_outside_them_and_exact_inside():
    clip = read_bvh(REPO / "resources" / "demo_dance.bvh")
    sk = clip.skeleton
    hand = sk.index("lHand")
    part = forward_kinematics(sk, clip.channels[:50], [hand])
    full = forward_kinematics(sk, clip.channels[:50])
    chain = list(sk.chain(hand))
    np.testing.assert_array_equal(part.p_world[:, chain], full.p_world[:, chain])
    np.testing.assert_array_equal(part.R_world[:, chain], full.R_world[:, chain])
    others = [j for j in range(sk.n_joints) if j not in chain]
    assert np.isnan(part.p_world[:, others]).all()


@pytest.mark.parametrize("case", list(_cases())[::2], ids=lambda c: c[0])
def test_the_compiled_pose_is_numpys_to_rounding(case):
    _, clip, _ = case
    sk = clip.skeleton
    got = pb.compiled_pose(sk, clip.channels)
    want = forward_kinematics(sk, clip.channels)
    size = np.abs(want.p_world).max()
    np.testing.assert_allclose(got.R_world, want.R_world, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got.p_world, want.p_world, rtol=0, atol=1e-14 * size)
    hand = sk.n_joints - 1
    part = pb.compiled_pose(sk, clip.channels[::3], {hand})
    chain = list(sk.chain(hand))
    np.testing.assert_array_equal(part.R_world[:, chain], got.R_world[::3, chain])
    assert np.isnan(np.delete(part.p_world, chain, axis=1)).all()
