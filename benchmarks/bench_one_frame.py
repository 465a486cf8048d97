"""One-frame benchmark: a one-frame `defmove apply`, the editor's one-frame solve, and start-up.

    .venv/bin/python benchmarks/bench_one_frame.py [--runs N] [--frames N] [--frame F]
        [--fresh-runs N] [--cached-runs N] [--parts apply,frame,startup]

(a) apply: `defmove apply` (the installed command beside this Python) on the demo clip with a
    copy of the demo set whose goals are active on exactly one frame (`--frame`, default 240,
    2.0 s, inside the demo edit's plateau): the report's solve_seconds and the process's wall
    time, median of `--runs`; and, in this process once the kernels are loaded, the time of
    `prepare_edit` and of `PreparedEdit.solve()` on that set.
(b) frame: `prepare_edit(clip, bound).solve_frame(f)` on the demo edit
    (resources/demo_constraints.json) for `--frames` frames spread over its active frames, from
    the original pose and with `start=` the frame's solution in the whole-clip solve moved a
    little (every unknown rotation channel by ±DRAG_NUDGE_DEG: what one mouse move of a drag
    leaves the solver to catch up on); median ms per call.
(c) startup: a fresh Python that imports the solver, warms its kernels (`solver.ik.kernels.
    warm_up()`, when it exists) and solves the one-frame set, with NUMBA_CACHE_DIR an empty
    folder (a fresh install: the kernels compile) and then again with the same folder (later
    starts: they load from the cache). Wall time of each phase and of the process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_peer lives beside this file

from bench_peer import recruited_columns

from solver.files.bvh import read_bvh
from solver.ik.edit import prepare_edit
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict, load_constraint_set

REPO = Path(__file__).resolve().parents[1]
DEMO_CLIP = REPO / "resources" / "demo_dance.bvh"
DEMO_SET = REPO / "resources" / "demo_constraints.json"
DEFMOVE = Path(sys.executable).with_name("defmove")
DRAG_NUDGE_DEG = 0.5
DEFAULT_FRAME = 240

# Run in a fresh interpreter: the start-up as a user meets it. Prints one JSON line of seconds.
STARTUP_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from solver.files.bvh import read_bvh
from solver.ik.edit import edit_clip
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set
t1 = time.perf_counter()
try:
    from solver.ik.kernels import warm_up
except ImportError:
    warm_up = None
if warm_up is not None:
    warm_up()
t2 = time.perf_counter()
clip = read_bvh(sys.argv[1])
bound = bind_constraint_set(load_constraint_set(sys.argv[2]), clip)
t3 = time.perf_counter()
result = edit_clip(clip, bound)
t4 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "warm_up": t2 - t1, "read_and_bind": t3 - t2,
                  "solve": t4 - t3, "solved_frames": int(result.solved.sum()),
                  "has_warm_up": warm_up is not None}))
"""


def one_frame_set(frame: int) -> dict:
    """The demo set with every goal's timing [t, t, t, t], t the time of `frame` in the clip
    (the clip's own float, so the step tolerance of solver.sets.goals keeps exactly that one
    frame active)."""
    clip = read_bvh(DEMO_CLIP)
    t = float(clip.times[frame])
    doc = json.loads(DEMO_SET.read_text())
    for c in doc["constraints"]:
        for g in c.get("goals", []):
            g["timing"] = [t, t, t, t]
    return doc


def bench_apply(folder: Path, set_path: Path, frame: int, runs: int) -> None:
    """(a): `defmove apply` on the one-frame set, `runs` times."""
    out, report = folder / "edited.bvh", folder / "report.json"
    command = [str(DEFMOVE), "apply", str(DEMO_CLIP), str(set_path), "-o", str(out)]
    solve_s, wall_s = [], []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run([*command, "--report", str(report)], check=True, capture_output=True)
        wall_s.append(time.perf_counter() - t)
        doc = json.loads(report.read_text())
        solve_s.append(doc["solve_seconds"])
        errors = np.array([c["error"] for c in doc["constraints"]])  # (K, F)
        solved = np.flatnonzero(errors.any(axis=0))
        if solved.tolist() != [frame]:
            print(f"  warning: frames with errors {solved.tolist()}, expected [{frame}]")
    print(f"(a) defmove apply, demo clip, goals active on frame {frame} only, {runs} runs")
    print(
        f"  solve_seconds (report): median {1e3 * np.median(solve_s):.2f} ms "
        f"(runs {[round(1e3 * s, 2) for s in solve_s]} ms)"
    )
    print(
        f"  process wall time: median {np.median(wall_s):.3f} s "
        f"(runs {[round(s, 3) for s in wall_s]} s)"
    )
    in_process_one_frame(set_path, runs)


def in_process_one_frame(set_path: Path, runs: int) -> None:
    """Where (a)'s solve time goes once the kernels are loaded: prepare_edit, then
    PreparedEdit.solve() of the one-frame set, in this process."""
    clip = read_bvh(DEMO_CLIP)
    bound = bind_constraint_set(load_constraint_set(set_path), clip)
    warm_up_kernels()
    prepare_edit(clip, bound).solve()  # first-call costs out of the timing
    prepare_s, solve_s = [], []
    for _ in range(runs):
        t = time.perf_counter()
        prepared = prepare_edit(clip, bound)
        t1 = time.perf_counter()
        prepared.solve()
        prepare_s.append(t1 - t)
        solve_s.append(time.perf_counter() - t1)
    print(
        f"  in this process, warmed: prepare_edit median {1e3 * np.median(prepare_s):.2f} ms, "
        f"then .solve() median {1e3 * np.median(solve_s):.2f} ms"
    )


def bench_solve_frame(n_frames: int, runs: int) -> None:
    """(b): `PreparedEdit.solve_frame` on the demo edit, cold and nudged starts."""
    clip = read_bvh(DEMO_CLIP)
    bound = bind_constraint_set(constraint_set_from_dict(json.loads(DEMO_SET.read_text())), clip)
    prepared = prepare_edit(clip, bound)
    warm_up_kernels()
    whole = prepared.solve()  # the current solution a drag starts from
    active = np.flatnonzero(whole.solved)
    frames = active[np.linspace(0, active.size - 1, min(n_frames, active.size)).astype(int)]
    prepared.solve_frame(int(frames[0]))  # first-call costs out of the timing

    # The nudge: every unknown rotation channel by +-DRAG_NUDGE_DEG (fixed signs, same per run).
    is_rotation = clip.skeleton.channel_is_rotation
    rotations = [c for c in sorted(recruited_columns(clip.skeleton, bound)) if is_rotation[c]]
    signs = np.random.default_rng(7).choice([-1.0, 1.0], size=(clip.n_frames, len(rotations)))
    starts = np.array(whole.clip.channels, copy=True)
    starts[:, rotations] += DRAG_NUDGE_DEG * signs

    times: dict[str, list[float]] = {"original pose": [], "nudged solution": []}
    errors: dict[str, list[np.ndarray]] = {k: [] for k in times}
    for _ in range(runs):
        for f in frames:
            for name, start in (("original pose", None), ("nudged solution", starts[f])):
                t = time.perf_counter()
                _, e = prepared.solve_frame(int(f), start=start)
                times[name].append(time.perf_counter() - t)
                errors[name].append(e)
    print(
        f"(b) PreparedEdit.solve_frame, demo edit, {frames.size} of its {active.size} active "
        f"frames ({frames[0]}..{frames[-1]}), {runs} runs"
    )
    for name in times:
        ms = 1e3 * np.array(times[name])
        print(
            f"  start {name:16s}: median {np.median(ms):.2f} ms, p90 {np.percentile(ms, 90):.2f}, "
            f"max {ms.max():.2f}; largest error per level (set units) "
            + worst_per_level(np.array(errors[name]), bound)
        )
    print(
        f"  (the whole-clip solve on those frames: {worst_per_level(whole.errors[frames], bound)})"
    )


def worst_per_level(errors: np.ndarray, bound) -> str:
    """The largest of `errors` (N, K) per priority level, as text."""
    priorities = np.array([c.priority for c in bound.constraints])
    return ", ".join(
        f"L{p} {errors[:, priorities == p].max():.2g}" for p in sorted(set(priorities.tolist()))
    )


def warm_up_kernels() -> None:
    """Compile or load the solver's kernels (a no-op before the compiled core lands)."""
    try:
        from solver.ik.kernels import warm_up
    except ImportError:
        return
    warm_up()


def bench_startup(folder: Path, set_path: Path, fresh_runs: int, cached_runs: int) -> None:
    """(c): a fresh interpreter that solves the one-frame set, with an empty Numba cache and
    then with the cache it filled."""
    rows = []
    for i in range(fresh_runs):
        cache = folder / f"numba_cache_{i}"
        cache.mkdir()
        rows.append(("fresh cache", _startup_run(cache, set_path)))
        for _ in range(cached_runs if i == 0 else 0):
            rows.append(("cached", _startup_run(cache, set_path)))
    print(
        f"(c) start-up: a new Python imports the solver, warms it, solves the one-frame set "
        f"(NUMBA_CACHE_DIR empty, then reused); {fresh_runs} fresh, {cached_runs} cached runs"
    )
    if any(r["solved_frames"] != 1 for _, r in rows):
        print("  warning: a start-up run did not solve exactly one frame")
    if rows and not rows[0][1]["has_warm_up"]:
        print("  (solver.ik.kernels.warm_up does not exist yet: no compiled kernels measured)")
    for kind in ("fresh cache", "cached"):
        runs = [r for k, r in rows if k == kind]
        if not runs:
            continue
        phases = ("imports", "warm_up", "read_and_bind", "solve", "process")
        medians = {p: float(np.median([r[p] for r in runs])) for p in phases}
        print(
            f"  {kind:11s} (median of {len(runs)}): "
            + ", ".join(f"{p} {medians[p]:.3f} s" for p in phases)
            + f"; warm_up + solve {medians['warm_up'] + medians['solve']:.3f} s"
        )


def _startup_run(cache: Path, set_path: Path) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    t = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", STARTUP_CHILD, str(DEMO_CLIP), str(set_path)],
        env=env,
        cwd=cache,  # not the checkout: its solver/ would shadow PYTHONPATH
        check=True,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t
    return {**json.loads(done.stdout.strip().splitlines()[-1]), "process": wall}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs of (a) and (b)")
    ap.add_argument("--frames", type=int, default=40, help="frames solved one by one in (b)")
    ap.add_argument("--frame", type=int, default=DEFAULT_FRAME, help="the one active frame of (a)")
    ap.add_argument("--fresh-runs", type=int, default=1, help="fresh-cache start-ups in (c)")
    ap.add_argument("--cached-runs", type=int, default=3, help="cached start-ups in (c)")
    ap.add_argument("--parts", default="apply,frame,startup")
    args = ap.parse_args()
    parts = set(args.parts.split(","))
    with tempfile.TemporaryDirectory(prefix="bench_one_frame_") as tmp:
        folder = Path(tmp)
        set_path = folder / "one_frame.json"
        set_path.write_text(json.dumps(one_frame_set(args.frame), indent=1))
        if "apply" in parts:
            bench_apply(folder, set_path, args.frame, args.runs)
        if "frame" in parts:
            bench_solve_frame(args.frames, args.runs)
        if "startup" in parts:
            bench_startup(folder, set_path, args.fresh_runs, args.cached_runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
