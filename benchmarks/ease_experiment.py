"""Experiment (not the solver): ease a plant goal's ramps from where the edit has the foot.

    .venv/bin/python benchmarks/ease_experiment.py VARIANT [--whole] [--set FLAG ...] [CLIP ...]
    .venv/bin/python benchmarks/ease_experiment.py levels --set all-ramps --set split --edge 0.1

The contract blends a goal from the effector's ORIGINAL position p0: g = p0 + a (G − p0)
(constraint-set-v1.md). With `hold_when_inactive` false this pulls a foot that other plants
have moved back to p0 within a frame where its goal switches on, and the reverse where it
switches off. This script replaces p0 by p_e, "where the edit has the effector", on the ramps
(0 < Σa < 1) of every hold_when_inactive-false point constraint whose goals are all in the
world (every plant constraint), in the FINAL pass only, and measures the smoothness rule and
the plateau drift on the foot-contact plant set. VARIANT picks p_e:

- `contract`: p0 (the solver as it is);
- `target`: the effector in the final pass's preservation-target pose (the original plus the
  first pass's edit low-passed along time): no extra solve;
- `free`: the effector in one extra solve of each run (final-pass settings and target) where
  the eased constraints are off on their ramp frames;
- `levels`: one extra solve per priority level of eased constraints, highest first: level L's
  p_e from a solve where the eased constraints of levels ≥ L are off on their ramps and those
  above L already eased;
- `sweeps`: `levels`, then each level again with every other level eased (the lower levels
  move a higher level's effector where that one is off);
- `each`: `levels`, then (`--sweeps` times) each eased constraint's p_e from a solve where it
  alone is off on its ramps and every other is eased (dropping a constraint on its ramps
  steps it off at its plateau's end, which moves the others' p_e).

`--set` changes the plant set: `heel-ramp-out` (a heel that lifts while its toe stays planted
ramps out like any contact instead of stepping out), `heel-ramp-in` (the same for a heel that
lands on a planted toe), `toe-ramp-in` (every step-in ramped, toes too), `all-ramps` (every
step-in and step-out ramped), `heels-p2` (heels at priority 2, under the toes), `split` (two
constraints per foot point, priorities 1 and 2: a goal sits under the other point of its leg
while it ramps with that one planted, above it while the other ramps, and moves between the
two at the middle of the time both are planted). `--edge S` eases the final pass's low-passed
edit in from a run's edges inside the clip over S seconds (the Gaussian leaks a run's edit onto
its first frames, next to original frames). `--height` and `--speed` set the detection's
thresholds as fractions of the figure's size (default: the contract's), `--ramp` the plant
set's longest ramp (the contract's 0.1 s), `--arc` blends a ramp while the other point of the
leg is planted above it along the arc about that point. `--where` lists the
jumps against the goals' times. It prints per clip the worst excess jump (degrees, beyond the
bound and the original's own jerk, `Smoothness.excess_jumps`), how many joint-frames are over,
the root translation's frames over its bound, and the largest plateau drift as a fraction of the
figure's size. Results: docs/contacts.md ("Known failure: pops at 120 fps") and
benchmarks/RESULTS.md.

It reaches into the prepared problem (the kernels' term points and constrained flags, the
private `_smoothed_target`), solves each run's passes in one thread, and is a measurement only.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # `benchmarks` run as a script

from benchmarks.bench_solver import SHARED_BVH
from solver.clip import Clip
from solver.contacts import plant
from solver.contacts.detect import Detection, detect_contacts
from solver.files.bvh import read_bvh
from solver.ik import kernels
from solver.ik.edit import PreparedEdit
from solver.ik.problem import build_problem
from solver.ik.smoothness import edit_smoothness
from solver.kinematics import Pose, forward_kinematics, point_in_joint
from solver.sets.binding import bind_constraint_set
from solver.sets.goals import WORLD, activity, effector_trajectory
from solver.sets.model import ConstraintSet, Goal

# name: (file, frames of tests/solver/test_contacts.py's excerpt)
CLIPS = {
    "pymo_walk": ("pymo_av_8walk_xyz.bvh", 240),
    "cmu_dance": ("cmu_05_11_dance_pirouette.bvh", 240),
    "cmu_hop": ("cmu_131_03_hop_meters.bvh", 360),
    "bandai_walk": ("bandai_walk_normal_001.bvh", None),
    "bandai_run": ("bandai_run_normal_001.bvh", None),
    "mixamo": ("mixamo_style_fingers_freebvh.bvh", None),
    "mocapbank": ("mocapbank_19joints_crlf.bvh", 150),
}
SET_FLAGS = ("heel-ramp-out", "heel-ramp-in", "toe-ramp-in", "heels-p2", "all-ramps", "split")
TERM_POINT, CONSTRAINED = 11, 12  # indices into the problem's task_args (solver.ik.kernels)


def load(name: str, whole: bool) -> Clip:
    file, frames = CLIPS[name]
    clip = read_bvh(SHARED_BVH / file)
    return clip if whole or frames is None else clip.with_channels(clip.channels[:frames])


def variant_set(d: Detection, flags: set[str]) -> tuple[ConstraintSet, list]:
    """The plant set with `flags` (module docstring), and its planted contacts."""
    duration = max(d.n_frames - 1, 0) * d.frame_time
    planted = plant.planted_contacts(d)
    out = []
    for p, point in enumerate(d.points):
        heel = "heel" in point.name
        contacts = d.of_point(p)
        mine = [pc for pc in planted if pc.point == p]
        for i, (c, pc) in enumerate(zip(contacts, mine, strict=True)):
            t0, t1, t2, t3 = pc.timing
            before = c.start if i == 0 else 0.5 * (c.start - contacts[i - 1].end)
            last = i == len(contacts) - 1
            after = duration - c.end if last else 0.5 * (contacts[i + 1].start - c.end)
            ramp_out = (heel and "heel-ramp-out" in flags) or "all-ramps" in flags
            if t2 == t3 and ramp_out and t3 < duration:
                t3 = plant._ceil_us(t2 + min(plant.RAMP_S, after))
                if not last:
                    t3 = min(t3, plant._floor_us(0.5 * (c.end + contacts[i + 1].start)))
                t3 = max(t3, t2)
            ramp_in = "toe-ramp-in" in flags or (heel and "heel-ramp-in" in flags)
            ramp_in = ramp_in or "all-ramps" in flags
            if t0 == t1 and t1 > 0 and ramp_in:
                t0 = max(0.0, plant._floor_us(t1 - min(plant.RAMP_S, before)))
            out.append(replace(pc, timing=(t0, t1, t2, t3)))
    if "split" in flags:
        return split_set(d, out), out
    constraints = []
    for p, point in enumerate(d.points):
        goals = plant.point_goals(out, p)
        if goals:
            priority = 2 if "heel" in point.name and "heels-p2" in flags else 1
            constraints.append(plant.plant_constraint(point, goals, priority))
    return ConstraintSet(constraints=tuple(constraints), units="clip"), out


def _levels_of(d: Detection, planted: list, pc) -> list[tuple[int, tuple]]:
    """`pc`'s goal as pieces (priority, timing): the point that ramps is under the point of its
    leg that stays planted (priority 2), and above it (1) while the other ramps; the priority
    switches between two such needs at the middle of the time both points are planted."""
    leg = d.points[pc.point].leg
    others = [o for o in planted if o.point != pc.point and leg and d.points[o.point].leg == leg]
    t0, t1, t2, t3 = pc.timing

    def planted_over(a: float, b: float) -> bool:
        return any(o.timing[1] <= b and o.timing[2] >= a for o in others)

    needs = [(t0, t1, 2 if planted_over(t0, t1) else 1)]
    for o in others:
        for a, b in ((o.timing[0], o.timing[1]), (o.timing[2], o.timing[3])):
            if b > a and a < t2 and b > t1:  # the other point ramps while this one is planted
                needs.append((a, b, 1))
    needs.append((t2, t3, 2 if planted_over(t2, t3) else 1))
    needs.sort()
    ft = d.frame_time
    pieces, start, level = [], t0, needs[0][2]
    for (_a0, b0, _l0), (a1, _b1, l1) in itertools.pairwise(needs):
        if l1 != level:
            ts = round(0.5 * (b0 + a1) / ft) * ft
            ts = min(max(ts, t1), t2)
            pieces.append((level, start, ts))
            start, level = ts, l1
    pieces.append((level, start, t3))
    out = []
    for i, (lv, a, b) in enumerate(pieces):
        first, last = i == 0, i == len(pieces) - 1
        timing = (t0 if first else a, t1 if first else a, t2 if last else b, t3 if last else b)
        out.append((lv, timing))
    return out


def split_set(d: Detection, planted: list) -> ConstraintSet:
    """Two constraints per foot point (priorities 1 and 2), each goal of a contact on the
    priority `_levels_of` gives it over time."""
    constraints = []
    for lv in (1, 2):
        for p, point in enumerate(d.points):
            goals = tuple(
                Goal(kind="position", value=pc.target, timing=timing, frame="world")
                for pc in planted
                if pc.point == p
                for level, timing in _levels_of(d, planted, pc)
                if level == lv
            )
            if goals:
                name = point.name if lv == 1 else f"{point.name} (under)"
                constraints.append(plant.plant_constraint(point, goals, lv, name))
    return ConstraintSet(constraints=tuple(constraints), units="clip")


class Eased:
    """A prepared edit solved with p_e instead of p0 on the eased constraints' ramps."""

    def __init__(self, prepared: PreparedEdit) -> None:
        self.pe = prepared
        pb = prepared.problem
        self.eased = [
            k
            for k, c in enumerate(pb.bound.constraints)
            if c.task == "point"
            and not c.hold_when_inactive
            and c.goals
            and all(g.frame == WORLD for g in c.goals)
        ]
        self.joints = {int(pb.bound.constraints[k].effector) for k in self.eased}
        self.sweeps = 1
        self.arc = False
        self.edge = 0.0  # frames over which the final target's edit eases in at a run's edges

    def span(self, fr, carry, target, first_pass=False, constrained=None, term_point=None):
        pb = self.pe.problem
        k, K = fr.size, len(pb.bound.constraints)
        theta, err, its = np.empty((k, pb.n)), np.empty((k, K)), np.empty(k, dtype=np.int64)
        args = list(pb.kernel_args(first_pass))
        tasks = list(args[4])
        if constrained is not None:
            tasks[CONSTRAINED] = constrained
        if term_point is not None:
            tasks[TERM_POINT] = term_point
        args[4] = tuple(tasks)
        lm = np.zeros(pb.n_levels)
        follow = 0.0 if first_pass else pb.settings.follow_target  # as PreparedEdit.solve
        kernels.solve_span(
            pb.rows(fr),
            carry.copy(),
            lm,
            np.zeros(pb.n),
            np.zeros(1),
            target,
            target,  # no pull at the first pass's pops (kernel_args' settings have it off)
            np.zeros((k, pb.n_levels)),
            follow,
            *args,
            theta,
            err,
            its,
        )
        return theta

    def keep(self, fr) -> dict[int, np.ndarray]:
        """Per eased constraint, 1 − Σa on its ramp frames of `fr` (0 elsewhere)."""
        times = self.pe.problem.clip.times[fr]
        out = {}
        for k in self.eased:
            c = self.pe.problem.bound.constraints[k]
            S = np.stack([activity(times, g.timing) for g in c.goals]).sum(axis=0)
            out[k] = np.where(S > 0, np.maximum(0.0, 1.0 - S), 0.0)
        return out

    def set_displacement(self, tp, fr, theta, keep, which) -> None:
        """Set the world term of each constraint of `which` to the contract's moved by
        keep · (p_e − p0), p_e the effector in the pose `theta` (the blend's p0 part taken from
        there)."""
        pb = self.pe.problem
        pose = forward_kinematics(pb.clip.skeleton, pb.channels(fr, theta), self.joints)
        at = np.searchsorted(np.flatnonzero(pb.active), fr)
        original = Pose(pb.active_pose.R_world[at], pb.active_pose.p_world[at])
        term_start = pb.task_args[8]
        for k in which:
            c = pb.bound.constraints[k]
            assert term_start[k + 1] - term_start[k] == 1, "one world term"
            pe_k, p0 = effector_trajectory(c, pose), effector_trajectory(c, original)
            t = int(term_start[k])
            g = pb.task_args[TERM_POINT][pb.rows(fr), t]
            tp[pb.rows(fr), t] = g + keep[k][:, None] * (pe_k - p0)
            if self.arc:
                self.arc_about_pivot(tp, fr, k, keep, pe_k, p0, g)

    def arc_about_pivot(self, tp, fr, k, keep, pe_k, p0, g) -> None:
        """On the frames where constraint k ramps while a constraint above it on the same foot
        (the other point of its leg, by name) is on its plateau, blend along the arc about that
        planted point's goal q instead of the straight line: the direction from q turns from
        p_e − q to G − q by the share S of the activity, its length interpolated."""
        pb = self.pe.problem
        cs = pb.bound.constraints
        leg, point = cs[k].name.split()[:2]
        term_start = pb.task_args[8]
        t = int(term_start[k])
        for q, cq in enumerate(cs):
            if cq.priority >= cs[k].priority or cq.name.split()[:2] == [leg, point]:
                continue
            if cq.name.split()[0] != leg or q not in keep:
                continue
            on = pb.task_args[CONSTRAINED][pb.rows(fr), q] & (keep[q] == 0)
            rows = np.flatnonzero((keep[k] > 0) & (keep[k] < 1) & on)
            if rows.size == 0:
                continue
            S = 1.0 - keep[k][rows]
            G = (g[rows] - keep[k][rows, None] * p0[rows]) / S[:, None]
            qg = tp[pb.rows(fr[rows]), int(term_start[q])]
            u, v = pe_k[rows] - qg, G - qg
            nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
            axis = np.cross(u, v)
            sin = np.linalg.norm(axis, axis=1) / (nu * nv)
            cos = np.einsum("ij,ij->i", u, v) / (nu * nv)
            angle = np.arctan2(sin, cos) * S
            axis = axis / np.maximum(np.linalg.norm(axis, axis=1), 1e-300)[:, None]
            R = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
            direction = np.einsum("ijk,ik->ij", R, u / nu[:, None])
            length = (1.0 - S) * nu + S * nv
            tp[pb.rows(fr[rows]), t] = qg + direction * length[:, None]

    def solve(self, variant: str) -> Clip:
        pe, pb = self.pe, self.pe.problem
        out = np.array(pb.clip.channels, copy=True)
        levels = sorted({pb.bound.constraints[k].priority for k in self.eased})
        for s, e in pe.runs:
            fr = np.arange(s, e)
            at = pb.rows(fr)  # the run's rows in the problem's per-frame arrays
            first = self.span(fr, np.zeros(pb.n), pb.theta0[at], first_pass=True)
            target = pe._smoothed_target(s, e, s, e, first)
            if self.edge > 0:  # the low-passed edit eased to 0 at a run's edges inside the clip
                w = np.ones(fr.size)
                if s > 0:
                    w = np.minimum(w, (fr - s + 1) / self.edge)
                if e < pb.clip.n_frames:
                    w = np.minimum(w, (e - fr) / self.edge)
                w = np.clip(w, 0.0, 1.0)
                w = w * w * (3.0 - 2.0 * w)
                target = pb.theta0[at] + w[:, None] * (target - pb.theta0[at])
            follow = pb.settings.follow_target  # the final pass's carry is relative to target
            carry = first[0] - pb.theta0[at[0]] - follow * (target[0] - pb.theta0[at[0]])
            keep = self.keep(fr)
            tp = np.array(pb.task_args[TERM_POINT], copy=True)
            if variant == "target":
                self.set_displacement(tp, fr, target, keep, self.eased)
            elif variant in ("free", "levels", "sweeps", "each"):
                steps = levels if variant != "free" else levels[:1]
                if variant == "sweeps":  # again, each level with the others eased
                    steps = [*levels, *levels]
                for i, L in enumerate(steps):
                    again = i >= len(levels)
                    con = np.array(pb.task_args[CONSTRAINED], copy=True)
                    for k in self.eased:
                        lv = pb.bound.constraints[k].priority
                        if lv == L or (lv > L and not again):
                            con[at[keep[k] > 0], k] = False
                    free = self.span(fr, carry, target, constrained=con, term_point=tp)
                    which = [
                        k
                        for k in self.eased
                        if pb.bound.constraints[k].priority == L or variant == "free"
                    ]
                    self.set_displacement(tp, fr, free, keep, which)
                if variant == "each":  # then each constraint alone off, the others eased
                    order = sorted(self.eased, key=lambda k: pb.bound.constraints[k].priority)
                    for _ in range(self.sweeps):
                        for k in order:
                            con = np.array(pb.task_args[CONSTRAINED], copy=True)
                            con[at[keep[k] > 0], k] = False
                            free = self.span(fr, carry, target, constrained=con, term_point=tp)
                            self.set_displacement(tp, fr, free, keep, [k])
            elif variant != "contract":
                raise ValueError(f"unknown variant {variant!r}")
            final = self.span(fr, carry, target, term_point=tp)
            out[fr] = pb.channels(fr, final)
        return pb.clip.with_channels(out)


def plateau_drift(d: Detection, planted, clip: Clip, edited: Clip) -> float:
    """The largest distance of a planted point from its target over its plateaus, × size."""
    pose = forward_kinematics(edited.skeleton, edited.channels)
    worst = 0.0
    for pc in planted:
        pt = d.points[pc.point]
        track = point_in_joint(pose, pt.joint, np.asarray(pt.offset))
        fr = plant.plateau_frames(clip, pc.timing)
        if fr.size:
            gap = np.linalg.norm(track[fr] - np.asarray(pc.target), axis=1)
            worst = max(worst, float(gap.max()))
    return worst / d.size


def measure(
    name: str,
    variant: str,
    flags: set[str],
    whole: bool,
    edge: float = 0.0,
    sweeps: int = 1,
    thresholds: tuple[float | None, float | None] = (None, None),
    arc: bool = False,
) -> dict:
    clip = load(name, whole)
    d = detect_contacts(clip)
    if thresholds != (None, None):  # fractions of the figure's size (per second for speed)
        h, v = thresholds
        d = detect_contacts(
            clip,
            height=None if h is None else h * d.size,
            speed=None if v is None else v * d.size,
        )
    cset, planted = variant_set(d, flags)
    eased = Eased(PreparedEdit(build_problem(clip, bind_constraint_set(cset, clip))))
    eased.edge = edge / clip.frame_time
    eased.sweeps = sweeps
    eased.arc = arc
    start = time.perf_counter()
    edited = eased.solve(variant)
    seconds = time.perf_counter() - start
    sm = edit_smoothness(clip, edited)
    jumps = sm.excess_jumps()
    over_t = sm.translation > sm.translation_bound + sm.original_translation
    worst = max(jumps, key=lambda j: j.value, default=None)
    return {
        "clip": name,
        "worst_deg": worst.value if worst else 0.0,
        "where": f"{worst.joint} {worst.frame}" if worst else "",
        "over": len(jumps),
        "translation_over": int(over_t.sum()),
        "holds": sm.holds_beyond_original,
        "drift": plateau_drift(d, planted, clip, edited),
        "seconds": seconds,
        "jumps": jumps,
        "events": [
            (c.name, c.priority, [round(t / clip.frame_time, 1) for t in g.timing])
            for c in cset.constraints
            for g in c.goals
        ],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variant", choices=("contract", "target", "free", "levels", "sweeps", "each"))
    ap.add_argument("--sweeps", type=int, default=1, help="`each`'s sweeps")
    ap.add_argument("clips", nargs="*", help=f"of {', '.join(CLIPS)} (default the 120 fps ones)")
    ap.add_argument("--whole", action="store_true", help="whole clips, not the test excerpts")
    ap.add_argument(
        "--edge",
        type=float,
        default=0.0,
        help="seconds over which the final pass's low-passed "
        "edit eases in from a run's edges inside the clip (0: as the solver does)",
    )
    ap.add_argument("--height", type=float, help="detection height, × the figure's size")
    ap.add_argument("--speed", type=float, help="detection speed, × the size per second")
    ap.add_argument("--arc", action="store_true", help="ramps about a planted point on an arc")
    ap.add_argument("--ramp", type=float, default=plant.RAMP_S, help="longest ramp, seconds")
    ap.add_argument("--where", action="store_true", help="each jump with the goal times near it")
    ap.add_argument("--set", action="append", default=[], choices=SET_FLAGS, dest="flags")
    args = ap.parse_intermixed_args()
    plant.RAMP_S = args.ramp  # the plant set's longest ramp (the contract's 0.1 s)
    unknown = [c for c in args.clips if c not in CLIPS]
    if unknown:
        ap.error(f"unknown clips {unknown}: choose from {', '.join(CLIPS)}")
    kernels.warm_up()
    for name in args.clips or ["pymo_walk", "cmu_dance", "cmu_hop"]:
        f = measure(
            name,
            args.variant,
            set(args.flags),
            args.whole,
            args.edge,
            args.sweeps,
            (args.height, args.speed),
            args.arc,
        )
        print(
            f"{f['clip']:12s} worst {f['worst_deg']:6.2f}° ({f['over']} over) {f['where']:16s} "
            f"root translation {f['translation_over']} over, drift {f['drift']:.1e} × size, "
            f"{'holds' if f['holds'] else 'fails'}, {f['seconds']:.1f} s",
            flush=True,
        )
        if args.where:
            by_frame: dict[int, list[str]] = {}
            for j in f["jumps"]:
                by_frame.setdefault(j.frame, []).append(f"{j.joint} {j.value:.1f}")
            for frame, jumps in sorted(by_frame.items()):
                near = [
                    f"{name} P{lv} t{i}"
                    for name, lv, times in f["events"]
                    for i, t in enumerate(times)
                    if abs(t - frame) <= 3
                ]
                print(f"  {frame}: {', '.join(jumps)}  [{'; '.join(near)}]")


if __name__ == "__main__":
    main()
