"""A drag changes goal values only: the prepared problem is retargeted (only the changed goals'
tracks recomputed), and a retargeted problem is the one `build_problem` builds, array for
array, so the editor's drag and `defmove apply` solve the same thing."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from defmove_resources import resource_path
from solver.files.bvh import read_bvh
from solver.ik.edit import edit_clip, prepare_edit
from solver.ik.problem import build_problem
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict

ELBOW, WRIST = 2, 3  # the demo set's constraints: two feet, the left elbow, the left wrist


@pytest.fixture(scope="module")
def demo():
    clip = read_bvh(resource_path("demo_dance.bvh"))
    doc = json.loads(resource_path("demo_constraints.json").read_text())
    return clip, doc


def bound_of(clip, doc):
    return bind_constraint_set(constraint_set_from_dict(doc), clip)


def moved(doc, k: int, delta=(3.0, -2.0, 1.5), key: str = "target") -> dict:
    """`doc` with constraint k's first goal's `key` moved by `delta` (a drag step)."""
    out = copy.deepcopy(doc)
    goal = out["constraints"][k]["goals"][0]
    goal[key] = [v + d for v, d in zip(goal[key], delta, strict=True)]
    return out


def flat_arrays(args) -> list[np.ndarray]:
    if isinstance(args, tuple):
        return [a for x in args for a in flat_arrays(x)]
    return [np.asarray(args)]


def assert_same_problem(got, want) -> None:
    """Every kernel array of the two problems equal: dtype, shape and every bit."""
    a_all, b_all = flat_arrays(got.kernel_args()), flat_arrays(want.kernel_args())
    assert len(a_all) == len(b_all)
    for a, b in zip(a_all, b_all, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert np.array_equal(a, b)


def test_a_retargeted_problem_is_the_one_built_anew_array_for_array(demo):
    clip, doc = demo
    first = prepare_edit(clip, bound_of(clip, doc))
    for k in (ELBOW, WRIST):
        bound = bound_of(clip, moved(doc, k))
        retargeted = first.problem.retarget(bound)
        assert retargeted is not None
        assert_same_problem(retargeted, build_problem(clip, bound))
        assert not np.array_equal(retargeted.task_args[11], first.problem.task_args[11])
    # The problem it came from is left as it was (a preview may still be solving it).
    assert_same_problem(first.problem, build_problem(clip, bound_of(clip, doc)))


def test_the_editor_path_solves_what_apply_solves(demo):
    clip, doc = demo
    first = prepare_edit(clip, bound_of(clip, doc))
    bound = bound_of(clip, moved(doc, ELBOW, (4.0, 3.0, -2.0)))
    reused = prepare_edit(clip, bound, reuse=first)
    assert reused.problem.task_args[0] is first.problem.task_args[0]  # retargeted, not rebuilt
    np.testing.assert_array_equal(
        reused.solve().clip.channels, edit_clip(clip, bound).clip.channels
    )


@pytest.mark.parametrize(
    "change",
    ["timing", "priority", "frame", "kind", "removed", "preservation", "recruit"],
)
def test_anything_but_goal_values_builds_anew(demo, change):
    clip, doc = demo
    first = prepare_edit(clip, bound_of(clip, doc))
    other = copy.deepcopy(doc)
    elbow = other["constraints"][ELBOW]
    if change == "timing":
        elbow["goals"][0]["timing"] = [1.4, 2.0, 2.5, 3.0]
    elif change == "priority":
        elbow["priority"] = 1
    elif change == "frame":
        elbow["goals"][0]["frame"] = "humanoidroot"
    elif change == "kind":
        elbow["goals"][0] = {"kind": "offset", "offset": [0, 5, 0], "timing": [1.5, 2, 2.5, 3]}
    elif change == "removed":
        del other["constraints"][WRIST]
    elif change == "preservation":
        other["preserve_joint_angles"] = False
    elif change == "recruit":
        elbow["recruit"] = 2
    bound = bound_of(clip, other)
    assert first.problem.retarget(bound) is None
    rebuilt = prepare_edit(clip, bound, reuse=first)
    np.testing.assert_array_equal(
        rebuilt.solve().clip.channels, edit_clip(clip, bound).clip.channels
    )


def test_an_offset_goal_is_retargeted_too(demo):
    clip, doc = demo
    base = copy.deepcopy(doc)
    base["constraints"][ELBOW]["goals"][0] = {
        "kind": "offset",
        "offset": [0.0, 8.0, 2.0],
        "timing": [1.5, 2.0, 2.5, 3.0],
    }
    first = prepare_edit(clip, bound_of(clip, base))
    bound = bound_of(clip, moved(base, ELBOW, (1.0, -3.0, 0.5), key="offset"))
    retargeted = first.problem.retarget(bound)
    assert retargeted is not None
    assert_same_problem(retargeted, build_problem(clip, bound))


def test_another_clip_is_never_retargeted(demo):
    clip, doc = demo
    first = prepare_edit(clip, bound_of(clip, doc))
    shorter = clip.with_channels(clip.channels[:400])
    bound = bound_of(shorter, moved(doc, ELBOW))
    prep = prepare_edit(shorter, bound, reuse=first)
    assert prep.clip is shorter
    np.testing.assert_array_equal(
        prep.solve().clip.channels, edit_clip(shorter, bound).clip.channels
    )
