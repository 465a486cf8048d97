"""One constraint set, many characters: H-Anim names and set units make a set portable.

`resources/demo_reach.json` (feet held at level 1, the left hand raised by 25 cm at level 2) is
applied to real clips of several naming families and units; on each, the feet keep their
original paths and the hand rises by 25 cm in the clip's own units wherever it can reach.
"""

from __future__ import annotations

import numpy as np
import pytest

from defmove_resources import resource_path
from solver.files.bvh import read_bvh
from solver.files.units import UNIT_METRES, clip_units
from solver.ik.edit import edit_clip
from solver.kinematics import forward_kinematics, point_in_joint
from solver.sets.binding import bind_constraint_set
from solver.sets.goals import activity
from solver.sets.io import load_constraint_set
from tests.conftest import SHARED_BVH

CLIPS = [
    "cmu_05_11_dance_pirouette.bvh",  # Poser names, cm
    "cmu_jumping_jacks_30fps.bvh",  # CMU (3ds Max naming), CMU units
    "cmu_131_03_hop_meters.bvh",  # CMU, metres
    "mocapbank_19joints_crlf.bvh",  # Biovision, cm
    "mixamo_style_fingers_freebvh.bvh",  # Mixamo, cm
    "bandai_walk_normal_001.bvh",  # Bandai-Namco, 6 channels on every joint
    "pymo_av_8walk_xyz.bvh",  # PyMO, inches
]


@pytest.mark.parametrize("name", CLIPS)
def test_reach_set_applies_to_every_family(name: str):
    clip = read_bvh(SHARED_BVH / name)
    cset = load_constraint_set(resource_path("demo_reach.json"))
    bound = bind_constraint_set(cset, clip)
    units = clip_units(clip)
    assert bound.set_to_clip == pytest.approx(0.01 / UNIT_METRES[units.name])
    result = edit_clip(clip, bound)

    feet = [c for c in bound.constraints if c.priority == 1]
    hand = next(c for c in bound.constraints if c.priority == 2)
    goal = cset.constraints[2].goals[0]
    plateau = activity(clip.times, goal.timing) == 1.0
    assert plateau.sum() >= 5
    assert result.solved[plateau].all()

    before = forward_kinematics(clip.skeleton, clip.channels)
    after = forward_kinematics(clip.skeleton, result.clip.channels)
    height = units.height
    for foot in feet:
        p0 = point_in_joint(before, foot.effector, foot.offset)
        p1 = point_in_joint(after, foot.effector, foot.offset)
        assert np.linalg.norm(p1 - p0, axis=1).max() < 6e-5 * height

    up = "xyz".index(units.up)
    rise = (
        point_in_joint(after, hand.effector, hand.offset)[:, up]
        - point_in_joint(before, hand.effector, hand.offset)[:, up]
    )
    wanted = 25.0 * bound.set_to_clip
    # Where the arm can reach, the hand is raised by exactly 25 cm (jumping jacks has the hands
    # overhead, arms straight, on a quarter of the plateau); it never overshoots or drops.
    reached = np.abs(rise[plateau] - wanted) < 1e-3 * wanted
    assert reached.mean() > 0.6, (name, rise[plateau] / wanted)
    assert (rise[plateau] > 0.5 * wanted).all()
    assert (rise[plateau] < (1 + 1e-3) * wanted).all()
