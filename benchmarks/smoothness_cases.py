"""The edits on which issue 7's smoothness rule must hold, as named cases.

- the three demo edits (`resources/demo_arm_*.json` on `resources/demo_dance.bvh`);
- the solver benchmark's reference set (`bench_solver.reference_set`: feet P1, elbow P2,
  conflicting wrist P3, all active on every frame) on both reference clips;
- a reach edit with conflicting levels (`reach_set`) on shared clips of other naming families,
  up axes and frame rates;
- the foot-contacts plant set (`plant_feet_set`: `defmove contacts` with its defaults, issue 11)
  on the walking, dancing and hopping clips of tests/solver/test_contacts.py (not its 24-frame
  run: the plant solves 12 of its frames, fewer than a case needs).

`benchmarks/smoothness_report.py` runs them on whole clips; `tests/solver/test_smoothness.py`
runs them through the same builders.

`HELD_OUT_CASES` are the reach edit on the shared clips that no reach case uses (not the
2-frame LaFAN1 pose): nothing in the solver was tuned on them and no test runs them (a test
would make them tuned-to); `smoothness_report.py --held-out` reports them, to see whether what
holds on the cases holds elsewhere. `VARIANT_CASES` are other reach edits (the other arm, a
stronger conflict, short ramps, a horizontal reach) on both sets of clips, for the same purpose;
`smoothness_report.py --variants` reports them (benchmarks/RESULTS.md says which settings were
chosen with them in view). `SWITCH_CASES` are arm goals that switch on and off within a run with
no ramp (`switch_set`), as foot plants do, on the same clips (`--switches`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from benchmarks.bench_solver import SHARED_BVH, feet_held_set, reference_set
from defmove_resources import resource_path
from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.units import axis_index, clip_units, skeleton_size
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict, load_constraint_set
from solver.sets.model import BoundSet


def reach_set(
    clip: Clip,
    *,
    arm: str = "l",
    hand: float = 0.15,
    elbow: float = 0.10,
    along: str = "up",
    timing: tuple[float, float, float, float] = (0.2, 0.4, 0.6, 0.8),
) -> dict:
    """A reach edit with conflicting levels, as a v1 document (H-Anim names, clip units).

    Both feet hold their paths (P1); the hand (`arm` "l" or "r") moves by `hand` × the figure's
    size (P2) while its elbow is pushed the other way by `elbow` × the size (P3): the hand cannot
    go that far with the elbow held back, so P3 gives way. Both goals are offsets from the
    original path (always within reach) along `along`: "up" the clip's up axis, "level" the
    world axis after it (horizontal); they ease in and out with smoothstep ramps, `timing` the
    fractions of the clip's duration. The defaults: the left hand up by 15 %, its elbow down by
    10 %, on from 20 % to 40 % of the clip and off from 60 % to 80 %.
    """
    axis, sign = axis_index(clip_units(clip).up)  # a signed axis: "-z" points down z
    direction = np.zeros(3)
    if along == "up":
        direction[axis] = sign
    else:
        direction[(axis + 1) % 3] = 1.0
    size = skeleton_size(clip.skeleton)
    T = clip.duration
    at = [f * T for f in timing]

    def offset_goal(fraction: float) -> list[dict]:
        return world_offset_goal(fraction * size * direction, at)

    side = "left" if arm == "l" else "right"
    hand_way, elbow_way = ("up", "down") if along == "up" else ("forward", "back")
    moved = {"name": f"{side} hand {hand_way}", "effector": f"{arm}_radiocarpal", "priority": 2}
    held = {"name": f"{side} elbow {elbow_way}", "effector": f"{arm}_elbow", "priority": 3}
    return feet_held_set(
        ("l_talocrural", "r_talocrural"),
        {**moved, "goals": offset_goal(hand)},
        {**held, "goals": offset_goal(-elbow)},
    )


def world_offset_goal(offset: np.ndarray, timing) -> list[dict]:
    """One world-frame offset goal (3,) with `timing` (4,) seconds, as a set's goals list (the
    times to the microsecond, as sets are saved)."""
    at = [round(t, 6) for t in timing]
    value = [float(v) for v in offset]
    return [{"kind": "offset", "offset": value, "frame": "world", "timing": at}]


def switch_set(
    clip: Clip,
    *,
    arm: str = "l",
    elbow_priority: int = 3,
    hand_after: float | None = None,
) -> dict:
    """An edit where goals switch on and off within a run (no ramp, nothing held outside
    them), as foot plants do, but on an arm: both feet hold their paths (P1); the hand (`arm`)
    moves up by 15 % of the figure's size (P2) from 20 % to 80 % of the clip with smoothstep
    ramps; the elbow, at `elbow_priority`, steps in at 45 % pushed down by 6 % of the size and
    steps out at 55 %. With `hand_after` seconds, a second goal on the hand at the elbow's level
    steps in that long after the elbow's (forward by 10 %) and out with it."""
    axis, sign = axis_index(clip_units(clip).up)
    up = np.zeros(3)
    up[axis] = sign
    forward = np.zeros(3)
    forward[(axis + 1) % 3] = 1.0  # the world axis after the up axis, as reach_set's "level"
    size, T = skeleton_size(clip.skeleton), clip.duration
    goal = world_offset_goal

    side = "left" if arm == "l" else "right"
    on, off = 0.45 * T, 0.55 * T
    constraints = [
        {
            "name": f"{side} hand up",
            "effector": f"{arm}_radiocarpal",
            "priority": 2,
            "goals": goal(0.15 * size * up, (0.2 * T, 0.3 * T, 0.7 * T, 0.8 * T)),
        },
        {
            "name": f"{side} elbow steps down",
            "effector": f"{arm}_elbow",
            "priority": elbow_priority,
            "hold_when_inactive": False,
            "goals": goal(-0.06 * size * up, (on, on, off, off)),
        },
    ]
    if hand_after is not None:
        later = min(on + hand_after, off)  # a short clip's elbow step is shorter
        constraints.append(
            {
                "name": f"{side} hand steps forward",
                "effector": f"{arm}_radiocarpal",
                "priority": elbow_priority,
                "hold_when_inactive": False,
                "goals": goal(0.10 * size * forward, (later, later, off, off)),
            }
        )
    return feet_held_set(("l_talocrural", "r_talocrural"), *constraints)


@dataclass(frozen=True)
class SmoothnessCase:
    """One edit: `clip` a BVH path, from its frame `first_frame` on; `make_set` builds the v1
    document from that clip, or `set_path` names a constraint-set file."""

    name: str
    clip: Path
    make_set: Callable[[Clip], dict] | None = None
    set_path: Path | None = None
    first_frame: int = 0

    def load(self) -> tuple[Clip, BoundSet]:
        """The clip and the set bound to it."""
        clip = read_bvh(self.clip)
        if self.first_frame:
            clip = clip.with_channels(clip.channels[self.first_frame :])
        if self.set_path is not None:
            cset = load_constraint_set(self.set_path)
        else:
            cset = constraint_set_from_dict(self.make_set(clip))
        return clip, bind_constraint_set(cset, clip)


DEMO_CASES = tuple(
    SmoothnessCase(
        f"demo {variant}",
        resource_path("demo_dance.bvh"),
        set_path=resource_path(f"demo_arm_{variant}.json"),
    )
    for variant in ("elbow_first", "wrist_first", "same_level")
)
# Frame 0 of cmu_01_01 is the BVH conversion's rest pose: the original itself turns the left
# forearm by 136° into frame 1. An edit that meets the same root-frame goals on both frames must
# add about as much there whatever the solver, so the rule is measured from frame 1 on.
REFERENCE_CASES = (
    SmoothnessCase(
        "reference cmu_01_01_jump.bvh",
        SHARED_BVH / "cmu_01_01_jump.bvh",
        make_set=reference_set,
        first_frame=1,
    ),
    SmoothnessCase(
        "reference cmu_131_03_hop_meters.bvh",
        SHARED_BVH / "cmu_131_03_hop_meters.bvh",
        make_set=reference_set,
    ),
)
REACH_CLIPS = (
    "cmu_05_11_dance_pirouette.bvh",  # Poser names, 120 fps, cm
    "pymo_av_8walk_xyz.bvh",  # PyMO, XYZ order, 120 fps, inches
    "fair1_jumping_zup.bvh",  # Z up, 119.88 fps
    "mocapbank_19joints_crlf.bvh",  # Biovision, 30 fps
    "bandai_walk_normal_001.bvh",  # Bandai-Namco, 6 channels on every joint, 30 fps
    "mixamo_style_fingers_freebvh.bvh",  # Mixamo, 30 fps, 69 frames
    "cmu_jumping_jacks_30fps.bvh",  # CMU (3ds Max naming), 30 fps
)
REACH_CASES = tuple(
    SmoothnessCase(f"reach {name}", SHARED_BVH / name, make_set=reach_set) for name in REACH_CLIPS
)


def plant_feet_set(clip: Clip) -> dict:
    """The clip's plant set as `defmove contacts` writes it (default thresholds)."""
    from solver.contacts.detect import detect_contacts
    from solver.contacts.plant import plant_set
    from solver.sets.io import constraint_set_to_dict

    return constraint_set_to_dict(plant_set(detect_contacts(clip)))


PLANT_CLIPS = (
    "bandai_walk_normal_001.bvh",  # Bandai-Namco, 30 fps
    "pymo_av_8walk_xyz.bvh",  # PyMO, 120 fps, inches
    "cmu_05_11_dance_pirouette.bvh",  # Poser names, 120 fps
    "mixamo_style_fingers_freebvh.bvh",  # Mixamo, 30 fps
    "mocapbank_19joints_crlf.bvh",  # Biovision, End Site toes, 30 fps
    "cmu_131_03_hop_meters.bvh",  # CMU, 120 fps, metres
)
PLANT_CASES = tuple(
    SmoothnessCase(f"plant feet {name}", SHARED_BVH / name, make_set=plant_feet_set)
    for name in PLANT_CLIPS
)
ALL_CASES = DEMO_CASES + REFERENCE_CASES + REACH_CASES + PLANT_CASES

HELD_OUT_CLIPS = (
    "bandai_dance-short_normal_001.bvh",  # Bandai-Namco, 30 fps, 63 s: fast arm moves
    "bandai2_raise-up-right-hand_normal_001.bvh",  # Bandai-Namco (second set), 30 fps, 2 s
    "bandai_run_normal_001.bvh",  # Bandai-Namco, 30 fps, 0.8 s
    "pfnn_hierarchy_meters_crlf.bvh",  # PFNN rig, metres, 30 fps, 2 s
    "pybvh_test2_yxz_crlf.bvh",  # YXZ order, 120 fps, 0.5 s
    "cmu_01_01_jump.bvh",  # the reference clips, under the reach edit instead
    "cmu_131_03_hop_meters.bvh",
)
HELD_OUT_CASES = tuple(
    SmoothnessCase(f"held-out reach {name}", SHARED_BVH / name, make_set=reach_set)
    for name in HELD_OUT_CLIPS
)

# Other reach edits on every clip of REACH_CLIPS and HELD_OUT_CLIPS, from frame 1 on: the arm,
# the conflict's strength, the direction and the ramps changed.
VARIANT_EDITS = {
    "right arm, 20 % / 12 %": dict(arm="r", hand=0.20, elbow=0.12, timing=(0.1, 0.3, 0.7, 0.9)),
    "left arm, 20 % / 12 %": dict(hand=0.20, elbow=0.12, timing=(0.1, 0.3, 0.7, 0.9)),
    "short ramps": dict(arm="r", timing=(0.3, 0.4, 0.5, 0.6)),
    "left hand level": dict(along="level", elbow=0.12, timing=(0.25, 0.35, 0.65, 0.75)),
    "right hand level": dict(arm="r", along="level", elbow=0.12, timing=(0.2, 0.45, 0.55, 0.8)),
}


def edits_on_every_clip(kind: str, make_set: Callable, edits: dict) -> tuple[SmoothnessCase, ...]:
    """`make_set` with each of `edits`' keyword sets on every clip of REACH_CLIPS and
    HELD_OUT_CLIPS, from frame 1 on: cases named "KIND EDIT: CLIP"."""
    return tuple(
        SmoothnessCase(
            f"{kind} {edit}: {name}",
            SHARED_BVH / name,
            make_set=partial(make_set, **kwargs),
            first_frame=1,
        )
        for edit, kwargs in edits.items()
        for name in REACH_CLIPS + HELD_OUT_CLIPS
    )


VARIANT_CASES = edits_on_every_clip("variant", reach_set, VARIANT_EDITS)

# Goals switching on and off within a run on an arm (`switch_set`), on every clip of REACH_CLIPS
# and HELD_OUT_CLIPS: the easing where a constraint starts or stops acting
# (SolverSettings.switch_seconds) measured away from the foot plants it was built on.
SWITCH_EDITS = {
    "elbow steps in under the hand": dict(),
    "elbow steps in at the hand's level": dict(elbow_priority=2),
    "elbow, then a hand goal 0.07 s later": dict(hand_after=0.07),
}
SWITCH_CASES = edits_on_every_clip("switch", switch_set, SWITCH_EDITS)
