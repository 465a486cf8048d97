"""How smooth the solver's edits are: issue 7's rule on every case of `smoothness_cases`.

    .venv/bin/python benchmarks/smoothness_report.py [NAME_PART ...]
        [--held-out | --variants | --switches] [--json]

Solves each case on its whole clip (or only the cases whose name contains one of the given
parts) and prints the largest |u_{t+1} − u_t| (degrees) with its joint and frame, how many
joint-frames and frames exceed the bound, the largest added root-translation second difference
(fraction of the figure's size per frame²) and the bounds in force at the clip's frame rate
(`solver.ik.smoothness`). The rule holds where both "over" counts are 0. `--held-out` runs the
held-out cases instead (`smoothness_cases.HELD_OUT_CASES`: clips nothing was tuned on),
`--variants` the variant reach edits (`smoothness_cases.VARIANT_CASES`: other arms, conflicts,
directions and ramps on all those clips), `--switches` arm goals that switch on and off within a
run (`smoothness_cases.SWITCH_CASES`). The last line counts the cases that hold.

Each case also says its shortest goal ramp (t1 - t0 or t3 - t2, steps left out): the rule
presumes smooth goals, and a smoothstep ramp's own second difference grows as 1 / its length²
(the reach set's ramps are a fifth of the clip, 0.1 s on a 0.5 s clip).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # `benchmarks` run as a script

from benchmarks.smoothness_cases import (
    ALL_CASES,
    HELD_OUT_CASES,
    SWITCH_CASES,
    VARIANT_CASES,
    SmoothnessCase,
)
from solver.ik.edit import edit_clip
from solver.ik.smoothness import edit_smoothness
from solver.sets.model import BoundSet


def shortest_ramp_seconds(bound: BoundSet) -> float | None:
    """The shortest ease-in or ease-out of `bound`'s goals, seconds (None: every goal steps)."""
    ramps = [
        d
        for c in bound.constraints
        for g in c.goals
        for d in (g.timing[1] - g.timing[0], g.timing[3] - g.timing[2])
        if d > 0
    ]
    return min(ramps) if ramps else None


def measure(case: SmoothnessCase) -> dict:
    """Solve `case` once and return its smoothness figures."""
    clip, bound = case.load()
    start = time.perf_counter()
    result = edit_clip(clip, bound)
    seconds = time.perf_counter() - start
    s = edit_smoothness(clip, result.clip)
    worst, jumps = s.worst_rotation(), s.rotation_jumps()
    worst_t, jumps_t = s.worst_translation(), s.translation_jumps()
    return {
        "case": case.name,
        "frames": clip.n_frames,
        "solved": int(result.solved.sum()),
        "shortest_ramp_seconds": shortest_ramp_seconds(bound),
        "frame_rate": round(s.frame_rate, 3),
        "solve_seconds": round(seconds, 3),
        "rotation_bound_deg": s.rotation_bound_deg,
        "rotation_max_deg": worst.value,
        "rotation_max_joint": worst.joint,
        "rotation_max_frame": worst.frame,
        "rotation_over": len(jumps),
        "rotation_frames_over": len({j.frame for j in jumps}),
        "translation_bound": s.translation_bound,
        "translation_max": worst_t.value,
        "translation_max_frame": worst_t.frame,
        "translation_over": len(jumps_t),
        "holds": s.holds,
        "over_beyond_original_jerk": len(s.excess_jumps()),
        "holds_beyond_original": s.holds_beyond_original,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="run only cases whose name contains one of these")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON lines")
    family = ap.add_mutually_exclusive_group()
    family.add_argument("--held-out", action="store_true", help="the held-out cases instead")
    family.add_argument("--variants", action="store_true", help="the variant reach edits instead")
    family.add_argument("--switches", action="store_true", help="the arm switch edits instead")
    args = ap.parse_args()
    pool = ALL_CASES
    if args.held_out:
        pool = HELD_OUT_CASES
    elif args.variants:
        pool = VARIANT_CASES
    elif args.switches:
        pool = SWITCH_CASES
    cases = [c for c in pool if not args.names or any(n in c.name for n in args.names)]
    holding, beyond = 0, 0
    for case in cases:
        f = measure(case)
        holding += f["holds_beyond_original"]
        beyond += f["over_beyond_original_jerk"]
        if args.json:
            print(json.dumps(f), flush=True)
            continue
        verdict = "holds" if f["holds"] else "FAILS"
        if not f["holds"]:
            verdict += (
                "; holds beyond the original's own jerk"
                if f["holds_beyond_original"]
                else f"; {f['over_beyond_original_jerk']} beyond the original's own jerk"
            )
        ramp = f["shortest_ramp_seconds"]
        ramp_text = "no ramp" if ramp is None else f"shortest ramp {ramp:.2f} s"
        print(
            f"{f['case']}: {f['frames']} frames at {f['frame_rate']:g} fps ({ramp_text}), "
            f"{f['solved']} solved in {f['solve_seconds']:.2f} s: {verdict}"
        )
        print(
            f"  rotation: max {f['rotation_max_deg']:.2f}° on {f['rotation_max_joint']} "
            f"at frame {f['rotation_max_frame']}; {f['rotation_over']} joint-frames on "
            f"{f['rotation_frames_over']} frames over {f['rotation_bound_deg']:.2f}°"
        )
        print(
            f"  root translation: max {f['translation_max']:.2e} of the size per frame² "
            f"at frame {f['translation_max_frame']}; {f['translation_over']} over "
            f"{f['translation_bound']:.2e}",
            flush=True,
        )
    if not args.json:
        print(
            f"{holding} of {len(cases)} cases hold beyond the original's own jerk; "
            f"{beyond} joint-frames beyond it in all"
        )


if __name__ == "__main__":
    main()
