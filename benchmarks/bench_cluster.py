"""Clips per second of `defmove batch` on local processes and on a local Dask cluster.

    .venv/bin/python benchmarks/bench_cluster.py [--set SET.json] [--runs 1] [--only local:2 ...]

Runs, each as a real process, `defmove batch SET CLIP… -o TMP` over the shared clips that the set
binds to (../shared/data/bvh; the demo set: the 15 humanoid ones), with `--jobs 1`, `--jobs 2`,
`--cluster local:1` and `--cluster local:2`. Prints per configuration: the wall time of the whole
command, clips per second over it (start-up included: the cluster's scheduler and workers, each
worker's imports and kernel load), the time to the first clip written and the clips per second
from the first clip written to the last (steady state), the load average before and after, and
checks that every configuration wrote the same bytes. The best of `--runs` is kept.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "bvh"
DEMO_SET = REPO / "resources" / "demo_constraints.json"
DEFMOVE = [sys.executable, "-m", "solver.cli"]
CONFIGS = {
    "processes -j1": ["--jobs", "1"],
    "processes -j2": ["--jobs", "2"],
    "local:1": ["--cluster", "local:1"],
    "local:2": ["--cluster", "local:2"],
}


def bound_clips(set_path: Path) -> list[Path]:
    """The shared clips the set binds to (the others would only fail)."""
    sys.path.insert(0, str(REPO))
    from solver.errors import InputError
    from solver.files.bvh import read_bvh
    from solver.sets.binding import bind_constraint_set
    from solver.sets.io import load_constraint_set

    cset = load_constraint_set(set_path)
    clips = []
    for path in sorted(SHARED.glob("*.bvh")):
        try:
            bind_constraint_set(cset, read_bvh(path), path=str(set_path))
        except InputError:
            continue
        clips.append(path)
    return clips


def run(set_path: Path, clips: list[Path], options: list[str], out_dir: Path) -> dict:
    """One batch: wall time, the times (from the start) at which each clip was written."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        [*DEFMOVE, "batch", str(set_path), *map(str, clips), "-o", str(out_dir), *options],
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    written, lines = [], []
    for line in proc.stderr:
        lines.append(line)
        if line.rstrip().endswith(" ok"):
            written.append(time.perf_counter() - start)
    code = proc.wait()
    wall = time.perf_counter() - start
    if code != 0 or len(written) != len(clips):
        raise SystemExit(f"batch {' '.join(options)} failed ({code}):\n{''.join(lines)}")
    digest = hashlib.sha256()
    for path in sorted(out_dir.iterdir()):
        digest.update(path.name.encode() + path.read_bytes())
    steady = (len(written) - 1) / (written[-1] - written[0]) if len(written) > 1 else float("nan")
    return {
        "wall": wall,
        "clips_per_s": len(clips) / wall,
        "first": written[0],
        "steady": steady,
        "digest": digest.hexdigest(),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--set", type=Path, default=DEMO_SET)
    p.add_argument("--runs", type=int, default=1, help="runs per configuration (best kept)")
    p.add_argument("--only", nargs="*", choices=list(CONFIGS), help="these configurations only")
    args = p.parse_args()
    clips = bound_clips(args.set)
    frames = sum(_frames(c) for c in clips)
    print(f"{len(clips)} clips ({frames} frames) of {SHARED}, set {args.set.name}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rows = {}
    for name in args.only or CONFIGS:
        best = None
        for _ in range(args.runs):
            with tempfile.TemporaryDirectory(prefix="defmove_bench_cluster_") as tmp:
                result = run(args.set, clips, CONFIGS[name], Path(tmp) / "out")
            if best is None or result["wall"] < best["wall"]:
                best = result
        rows[name] = best
        print(
            f"{name:<14} wall {best['wall']:6.1f} s  {best['clips_per_s']:5.2f} clips/s  "
            f"first clip at {best['first']:5.1f} s  steady {best['steady']:5.2f} clips/s",
            flush=True,
        )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    same = len({r["digest"] for r in rows.values()}) == 1
    print("outputs identical in every configuration" if same else "OUTPUTS DIFFER")
    if not same:
        raise SystemExit(1)


def _frames(path: Path) -> int:
    with path.open("rb") as f:
        for line in f:
            if line.startswith(b"Frames:"):
                return int(line.split()[1])
    return 0


if __name__ == "__main__":
    main()
