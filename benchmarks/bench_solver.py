"""Solver benchmark: the reference set of issue 3 on a long CMU clip.

Both feet hold their original trajectories (level 1), a left-elbow position goal (level 2) and a
conflicting left-wrist position goal (level 3), joint-angle preservation, every goal active on
every frame. The goals are in the root's frame (mobile), so they stay within reach while the
figure moves about the room; the wrist target is farther from the elbow target than the forearm
is long, so level 3 can only be met partly.

    .venv/bin/python benchmarks/bench_solver.py [CLIP.bvh ...] [--runs N] [--frames N]
        [--chunk N] [--threads N] [--json]

By default both reference clips: cmu_01_01_jump.bvh (2752 frames, CMU units) and
cmu_131_03_hop_meters.bvh (1248 frames, metres). Prints per clip ms per frame (wall clock,
median of the runs; and CPU time of this process over all its threads, which a shared machine
disturbs less), iterations per frame (median, max) and the errors per level (median, max) in
clip units.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.units import clip_units
from solver.ik.edit import default_threads, edit_clip
from solver.kinematics import forward_kinematics, to_joint_frame
from solver.names.hanim import resolve_joint
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict

SHARED_BVH = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bvh"
DEFAULT_CLIPS = (SHARED_BVH / "cmu_01_01_jump.bvh", SHARED_BVH / "cmu_131_03_hop_meters.bvh")


def reference_set(clip: Clip) -> dict:
    """The reference constraint set as a v1 document (H-Anim names, clip units).

    The targets are in the root's frame, placed from the clip's own geometry so the set suits
    any clip: the elbow raised sideways at upper-arm length from the shoulder's median position,
    the wrist beyond it at 1.4 forearm lengths (the wrist can come no closer than 0.4 forearm
    lengths while the elbow is held).
    """
    sk = clip.skeleton
    names = sk.names
    root, shoulder, elbow, wrist = (
        resolve_joint(names, n) for n in ("humanoidroot", "l_shoulder", "l_elbow", "l_wrist")
    )
    pose = forward_kinematics(sk, clip.channels)
    shoulder_local = np.median(to_joint_frame(pose, root, pose.p_world[:, shoulder]), axis=0)
    upper = float(np.linalg.norm(sk.offsets[elbow]))
    fore = float(np.linalg.norm(sk.offsets[wrist]))
    side = shoulder_local / np.linalg.norm(shoulder_local)  # outwards and up from the root
    up = np.array([0.0, 1.0, 0.0])
    d_elbow = (side + 0.6 * up) / np.linalg.norm(side + 0.6 * up)
    d_wrist = (side + 1.5 * up) / np.linalg.norm(side + 1.5 * up)
    elbow_target = shoulder_local + upper * d_elbow
    wrist_target = elbow_target + 1.4 * fore * d_wrist
    always = [0.0, 0.0, clip.duration, clip.duration]

    def goal(target: np.ndarray) -> list[dict]:
        return [
            {
                "kind": "position",
                "target": [round(float(v), 4) for v in target],
                "frame": "humanoidroot",
                "timing": always,
            }
        ]

    return feet_held_set(
        ("l_ankle", "r_ankle"),
        {"name": "left elbow", "effector": "l_elbow", "priority": 2, "goals": goal(elbow_target)},
        {"name": "left wrist", "effector": "l_wrist", "priority": 3, "goals": goal(wrist_target)},
    )


def feet_held_set(feet: tuple[str, str], *constraints: dict) -> dict:
    """A v1 document (clip units, preservation): both `feet` (H-Anim names) hold their paths at
    priority 1, then `constraints`."""
    held = [
        {"name": f"{side} foot", "effector": name, "priority": 1}
        for side, name in zip(("left", "right"), feet, strict=True)
    ]
    return {
        "format": "defmove.constraints",
        "version": 1,
        "units": "clip",
        "preserve_joint_angles": True,
        "constraints": [*held, *constraints],
    }


def measure(path: str, runs: int, frames: int, chunk: int, threads: int | None) -> dict:
    """Solve the reference set on the clip at `path` `runs` times; the figures as a dict."""
    clip = read_bvh(path)
    if frames:
        clip = clip.with_channels(clip.channels[:frames])
    bound = bind_constraint_set(constraint_set_from_dict(reference_set(clip)), clip)
    times, cpu, result = [], [], None
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        result = edit_clip(clip, bound, chunk=chunk, threads=threads)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    it = result.iterations[result.solved]
    per_level = {}
    for p in sorted({c.priority for c in bound.constraints}):
        ks = [k for k, c in enumerate(bound.constraints) if c.priority == p]
        e = np.linalg.norm(result.errors[:, ks], axis=1)
        per_level[str(p)] = {"median": float(np.median(e)), "max": float(e.max())}
    return {
        "clip": Path(path).name,
        "frames": clip.n_frames,
        "units": clip_units(clip).name,
        "runs": runs,
        "chunk": chunk,
        "threads": default_threads() if threads is None else threads,
        "ms_per_frame": 1e3 * float(np.median(times)) / clip.n_frames,
        "cpu_ms_per_frame": 1e3 * float(np.median(cpu)) / clip.n_frames,
        "run_seconds": [round(t, 3) for t in times],
        "iterations_median": float(np.median(it)),
        "iterations_max": int(it.max()),
        "errors_per_level": per_level,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clips", nargs="*", default=[str(c) for c in DEFAULT_CLIPS])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=0, help="use only the first N frames (0: all)")
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--threads", type=int, default=None, help="worker threads (default: auto)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON lines")
    args = ap.parse_args()
    for path in args.clips:
        f = measure(path, args.runs, args.frames, args.chunk, args.threads)
        if args.json:
            print(json.dumps(f))
            continue
        print(
            f"{f['clip']} ({f['units']}): {f['frames']} frames, {f['runs']} runs, "
            f"chunk {f['chunk']}, {f['threads']} thread(s)"
        )
        wall, runs_s = f["ms_per_frame"], f["run_seconds"]
        print(f"  {wall:.3f} ms per frame, wall (median of runs: {runs_s} s)")
        print(f"  {f['cpu_ms_per_frame']:.3f} ms CPU per frame (all threads of this process)")
        it_med, it_max = f["iterations_median"], f["iterations_max"]
        print(f"  iterations per frame: median {it_med:.0f}, max {it_max}")
        for p, e in f["errors_per_level"].items():
            print(f"  level {p} error (clip units): median {e['median']:.3g}, max {e['max']:.3g}")


if __name__ == "__main__":
    main()
