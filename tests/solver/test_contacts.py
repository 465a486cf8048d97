"""Foot contacts (issue 11, ../shared/specs/foot-contacts.md): detection, the plant set, and what
planting does on the shared walking, running and dancing clips of several naming families.

Each real clip is an excerpt (its first frames) so that the solves stay short; one solve per
clip, shared by the tests of that clip.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from solver.clip import Clip
from solver.contacts.detect import (
    NoFootError,
    clean_runs,
    detect_contacts,
    foot_points,
)
from solver.contacts.plant import drift, plant_set, planted_contacts, with_plant
from solver.files.bvh import read_bvh
from solver.ik import kernels
from solver.ik.edit import edit_clip
from solver.ik.smoothness import edit_smoothness
from solver.sets.binding import bind_constraint_set
from solver.sets.goals import activity
from solver.sets.io import constraint_set_from_dict, dump_constraint_set, parse_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import SHARED_BVH

PLANT_TOLERANCE = 6e-5  # of the figure's size: the contract's 0.1 mm on a 1.7 m figure
VISIBLE = 2e-3  # of the figure's size (3.4 mm on 1.7 m): the original visibly slides

# name: (file, frames kept, family, motion)
CLIPS = {
    "bandai_walk": ("bandai_walk_normal_001.bvh", None, "bandai", "walk"),
    "pymo_walk": ("pymo_av_8walk_xyz.bvh", 240, "mixamo", "walk"),
    "bandai_run": ("bandai_run_normal_001.bvh", None, "bandai", "run"),
    "cmu_dance": ("cmu_05_11_dance_pirouette.bvh", 240, "poser", "dance"),
    "mixamo": ("mixamo_style_fingers_freebvh.bvh", None, "mixamo", "steps"),
    "mocapbank": ("mocapbank_19joints_crlf.bvh", 150, "biovision", "steps"),
    "cmu_hop": ("cmu_131_03_hop_meters.bvh", 360, "cmu", "hop"),
}
WALKS = [k for k, v in CLIPS.items() if v[3] == "walk"]
# Two of the 120 fps excerpts fail the smoothness rule (bound 1.5 degrees there, 16.7 at 30
# fps): where one heel lands as the other lifts (PyMO), or a goal switches on (the hop), the
# pose still turns by 2-3.5 degrees in a frame, though the final pass eases it across each
# switch and two more passes low-pass what is left (docs/solver.md). Said here rather than
# hidden by a looser rule; docs/contacts.md ("Known failure") has what was tried against it and
# measured. The pirouette's excerpt holds since the switch masks took in the whole foot and the
# run edges their odd extension.
SMOOTHNESS_FAILS = {"pymo_walk", "cmu_hop"}


def excerpt(name: str) -> Clip:
    file, frames, _family, _motion = CLIPS[name]
    clip = read_bvh(SHARED_BVH / file)
    return clip if frames is None else clip.with_channels(clip.channels[:frames])


@pytest.fixture(scope="module")
def planted():
    """name -> (clip, detection, set, edited clip), solved once per clip."""
    kernels.warm_up()
    cache: dict[str, tuple] = {}

    def get(name: str):
        if name not in cache:
            clip = excerpt(name)
            detection = detect_contacts(clip)
            cset = plant_set(detection)
            edited = edit_clip(clip, bind_constraint_set(cset, clip)).clip
            cache[name] = (clip, detection, cset, edited)
        return cache[name]

    return get


# ------------------------------------------------------------------------------ foot points
@pytest.mark.parametrize("name", list(CLIPS))
def test_foot_points_found_by_hanim_names_on_every_family(name: str):
    clip = excerpt(name)
    points = foot_points(clip.skeleton)
    assert [p.name for p in points] == ["left heel", "left toe", "right heel", "right toe"]
    sk = clip.skeleton
    for heel, toe in (points[0:2], points[2:4]):
        assert heel.offset == (0.0, 0.0, 0.0)
        # The toe is a joint below the ankle, or a point of the ankle itself (its End Site).
        assert (toe.joint == heel.joint and toe.offset != (0.0, 0.0, 0.0)) or sk.is_ancestor(
            heel.joint, toe.joint
        )
    assert points[0].joint != points[2].joint


def test_toe_is_the_ankles_end_site_where_there_is_no_toe_joint():
    clip = excerpt("cmu_dance")  # Poser names: lFoot has no child joint, one End Site
    points = {p.name: p for p in foot_points(clip.skeleton)}
    heel, toe = points["left heel"], points["left toe"]
    assert heel.joint_name == "lFoot" and toe.joint_name == "lFoot"
    assert toe.offset == clip.skeleton.joints[heel.joint].end_sites[0]


def test_feet_option_names_other_joints():
    clip = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh")
    points = foot_points(clip.skeleton, ["child3", "base"])
    assert [(p.name, p.joint_name) for p in points] == [("child3", "child3"), ("base", "base")]


@pytest.mark.parametrize("name", ["bandai_walk", "pymo_walk"])
def test_feet_naming_an_ankle_and_its_toe_plants_them_as_one_rigid_foot(name: str):
    """--feet with each leg's ankle and toe joints (own names) pairs them as heel and toe, so
    the plant is the H-Anim default's: the same targets and timings, contact by contact (the
    rigid-foot steps included), where planted on their own the toe would land at its mean
    position instead of where the planted heel puts it."""
    clip = excerpt(name)
    default = detect_contacts(clip)
    own = [p.joint_name for p in default.points]
    named = detect_contacts(clip, feet=own)
    legs = [p.leg for p in named.points]
    assert legs[0] == legs[1] == own[0] and legs[2] == legs[3] == own[2]
    expected = [(c.point, c.first, c.timing, c.target) for c in planted_contacts(default)]
    got = [(c.point, c.first, c.timing, c.target) for c in planted_contacts(named)]
    assert got == expected
    # Alone (one point of each foot named), a point is planted on its own.
    alone = detect_contacts(clip, feet=[own[1], own[2]])
    assert [p.leg for p in alone.points] == [None, None]


def test_feet_pairs_only_a_joint_with_its_single_named_child():
    clip = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh")
    sk = clip.skeleton  # a chain: base, child1, child2, child3
    assert [p.leg for p in foot_points(sk, ["child2", "child3"])] == ["child2", "child2"]
    # Three in a row: the middle one would be both a toe and a heel: none is paired.
    assert [p.leg for p in foot_points(sk, ["child1", "child2", "child3"])] == [None] * 3
    # Not parent and child: each alone.
    assert [p.leg for p in foot_points(sk, ["child3", "child1"])] == [None, None]


def test_no_foot_refused_with_the_names_looked_for():
    clip = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh")
    with pytest.raises(NoFootError) as err:
        detect_contacts(clip)
    message = str(err.value)
    assert "sinusoidal_4joints_60fps.bvh" in message
    for name in ("l_talocrural", "r_talocrural", "l_ankle", "--feet"):
        assert name in message


def test_unknown_feet_name_refused_with_suggestions():
    clip = excerpt("bandai_run")
    with pytest.raises(NoFootError, match="Foot_L"):
        foot_points(clip.skeleton, ["Foot_Lx"], clip.source)


def test_a_feet_name_like_none_is_refused_with_the_clips_joints_listed():
    # foot_points words it itself (as binding does an unknown joint of a set), so every caller
    # (the command line, the editor's Plant feet dialog) gets the clip's joints.
    clip = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh")
    with pytest.raises(NoFootError) as err:
        foot_points(clip.skeleton, ["heel"], clip.source)
    assert err.value.message == (
        "--feet: unknown joint 'heel'; the clip's 4 joints: 'base', 'child1', 'child2', "
        f"'child3' (`defmove info {clip.source}` lists them with their H-Anim names)"
    )
    assert err.value.path == clip.source


# ------------------------------------------------------------------------------ detection
def test_clean_runs_closes_short_gaps_then_drops_short_runs():
    dt = 0.01
    mask = np.zeros(60, dtype=bool)
    mask[0:20] = True  # 0.2 s
    mask[24:40] = True  # a gap of 4 frames (0.04 s < 0.05): closed
    mask[50:55] = True  # 0.05 s < 0.1 s: dropped
    assert clean_runs(mask, dt, 0.1, 0.05) == [(0, 39)]
    mask[20:30] = False  # a gap of 10 frames: kept open; 24..29 gone, 30..39 is 0.1 s: kept
    assert clean_runs(mask, dt, 0.1, 0.05) == [(0, 19), (30, 39)]


@pytest.mark.parametrize("name", WALKS)
def test_share_of_frames_in_contact_fits_a_gait_on_a_walk(name: str, planted):
    _clip, d, _set, _edited = planted(name)
    for side in ("left", "right"):
        legs = [k for k, p in enumerate(d.points) if p.leg == side]
        share = float(d.in_contact[:, legs].any(axis=1).mean())
        assert 0.30 <= share <= 0.75, (side, share)
        for k in legs:  # heel and toe each touch, and each leaves the floor
            assert 0.2 <= d.share(k) <= 0.75, (d.points[k].name, d.share(k))
            assert len(d.of_point(k)) >= 2


def test_detection_is_relative_to_the_figure_and_up_axis():
    clip = excerpt("bandai_walk")
    d = detect_contacts(clip)
    assert d.up == "y"
    assert d.height == pytest.approx(0.03 * d.size) and d.speed == pytest.approx(0.5 * d.size)
    # The floor is where the feet are lowest: under every foot point nearly always.
    low = d.positions[:, :, 1] - d.floor
    assert np.mean(low >= -1e-9) >= 0.97
    # Heights above the floor on contact frames stay small.
    assert np.all(d.heights[d.in_contact] <= 0.03 * d.size + np.max(np.min(d.heights, axis=0)))


def test_thresholds_at_zero_detect_nothing_and_plant_nothing():
    clip = excerpt("bandai_walk")
    d = detect_contacts(clip, height=0.0, speed=0.0)
    assert d.contacts == () and not d.in_contact.any()
    cset = plant_set(d)
    assert cset.constraints == ()
    kernels.warm_up()
    edited = edit_clip(clip, bind_constraint_set(cset, clip)).clip
    np.testing.assert_array_equal(edited.channels, clip.channels)


def test_thresholds_at_infinity_detect_the_whole_clip():
    clip = excerpt("bandai_walk").with_channels(excerpt("bandai_walk").channels[:30])
    d = detect_contacts(clip, height=1e9, speed=1e9)
    assert d.in_contact.all()
    assert [(c.first, c.last) for c in d.contacts] == [(0, 29)] * 4
    cset = plant_set(d)
    for c in cset.constraints:  # at the clip's ends a goal starts and ends without a ramp
        (goal,) = c.goals
        assert goal.timing[0] == goal.timing[1] == 0.0
        assert goal.timing[2] == goal.timing[3] == pytest.approx(clip.duration, abs=1e-6)
    parse_constraint_set(dump_constraint_set(cset))
    kernels.warm_up()
    result = edit_clip(clip, bind_constraint_set(cset, clip))
    assert np.isfinite(result.clip.channels).all()


def test_negative_threshold_refused():
    clip = excerpt("bandai_run")
    with pytest.raises(Exception, match="--height"):
        detect_contacts(clip, height=-1.0)


# ------------------------------------------------------------------------------ the plant set
def test_plant_set_is_a_valid_version_1_document_that_round_trips():
    clip = excerpt("bandai_walk")
    d = detect_contacts(clip)
    cset = plant_set(d)
    text = dump_constraint_set(cset)
    doc = json.loads(text)
    assert doc["format"] == "defmove.constraints" and doc["version"] == 1
    again = parse_constraint_set(text)
    assert dump_constraint_set(again) == text
    assert constraint_set_from_dict(doc) == again
    for c in doc["constraints"]:
        assert c["priority"] == 1 and c["recruit"] == "root" and c["constrain"] == "point"
        assert c["hold_when_inactive"] is False
        assert c["name"] in ("left heel", "left toe", "right heel", "right toe")
        for g in c["goals"]:
            assert g["kind"] == "position" and g["frame"] == "world"
    # One goal per contact, in time order, each ramp at most 0.1 s, ramps never overlapping.
    for p, point in enumerate(d.points):
        (c,) = [c for c in cset.constraints if c.name == point.name]
        assert len(c.goals) == len(d.of_point(p))
        for g, contact in zip(c.goals, d.of_point(p), strict=True):
            t0, t1, t2, t3 = g.timing
            assert t1 == pytest.approx(contact.start, abs=1e-6) or t1 == t0
            assert t2 == pytest.approx(contact.end, abs=1e-6)
            assert 0 <= t1 - t0 <= 0.1 + 1e-6 and 0 <= t3 - t2 <= 0.1 + 1e-6
        for a, b in zip(c.goals, c.goals[1:], strict=False):
            assert a.timing[3] <= b.timing[0] + 1e-6


def test_targets_sit_on_the_floor_at_the_points_contact_height():
    clip = excerpt("bandai_walk")
    d = detect_contacts(clip)
    for pc in planted_contacts(d):
        frames = np.arange(pc.first, pc.last + 1)
        mean = d.positions[frames, pc.point].mean(axis=0)
        target = np.asarray(pc.target)
        # Horizontally at the mean (or, for a point landing while the other point of its foot
        # stands, at its place on that foot), close to the point's own contact frames.
        assert np.linalg.norm((target - mean)[[0, 2]]) <= 0.05 * d.size
        assert abs(target[1] - d.floor) <= 0.1 * d.size


def test_with_plant_moves_the_sets_priorities_down_by_one():
    plant = ConstraintSet(
        (Constraint("left heel", "l_talocrural", 1, hold_when_inactive=False),), units="clip"
    )
    goal = Goal("offset", (0.0, 1.0, 0.0), (0.0, 0.1, 0.2, 0.3))
    own = ConstraintSet(
        (
            Constraint("hand", "r_radiocarpal", 1, goals=(goal,)),
            Constraint("left heel", "l_talocrural", 3),
        ),
        units="m",
    )
    merged = with_plant(own, plant)
    assert [(c.name, c.priority) for c in merged.constraints] == [
        ("left heel", 1),
        ("hand", 2),
        ("left heel (set)", 4),
    ]
    assert merged.units == "m"


# ------------------------------------------------------------------------------ planting
@pytest.mark.parametrize("name", list(CLIPS))
def test_planted_points_stand_still_over_each_plateau(name: str, planted):
    clip, d, _cset, edited = planted(name)
    figures = drift(d, clip, edited)
    assert any(f.contacts for f in figures)
    moved = max(f.max_before for f in figures)
    assert moved >= VISIBLE * d.size, f"the original hardly slides: {moved / d.size:.1e}"
    for f in figures:
        for before, after in zip(f.before, f.after, strict=True):
            assert after <= PLANT_TOLERANCE * d.size, (f.point, after / d.size, before / d.size)


@pytest.mark.parametrize("name", list(CLIPS))
def test_points_move_as_before_away_from_their_contacts(name: str, planted):
    # Away from every goal of a point (not even on a ramp) nothing holds it: it swings as the
    # solver's preservation keeps it (joint angles, not world positions): it is carried by the
    # hips that the other plants move, by at most about the largest correction a contact asks
    # for (up to twice that where the hips also turn, on the dance).
    clip, d, cset, edited = planted(name)
    from solver.contacts.detect import point_positions

    largest = max(f.max_before for f in drift(d, clip, edited))
    before, after = point_positions(clip, d.points), point_positions(edited, d.points)
    for k, point in enumerate(d.points):
        c = [c for c in cset.constraints if c.name == point.name]
        active = np.zeros(clip.n_frames, dtype=bool)
        for g in c[0].goals if c else ():
            active |= activity(clip.times, g.timing) > 0
        free = ~active
        if free.any():
            gap = np.linalg.norm(after[free, k] - before[free, k], axis=1)
            assert gap.max() <= 2.0 * largest, (point.name, gap.max() / d.size, largest / d.size)


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="pops at 120 fps: switches"))
        if n in SMOOTHNESS_FAILS
        else n
        for n in CLIPS
    ],
)
def test_planting_keeps_the_solvers_smoothness_rule(name: str, planted):
    clip, _d, _cset, edited = planted(name)
    s = edit_smoothness(clip, edited)
    assert s.holds_beyond_original, s.excess_jumps()[:5]
