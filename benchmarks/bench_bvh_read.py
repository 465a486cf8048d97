"""Read (and write) time of the shared BVH files: median of several runs, in milliseconds.

    .venv/bin/python benchmarks/bench_bvh_read.py [--runs N] [FOLDER]

Prints the largest file first (the number the issue asks for), then every file.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from solver.files.bvh import format_bvh, read_bvh

DEFAULT_FOLDER = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bvh"


def median_seconds(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=DEFAULT_FOLDER)
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args(argv)
    files = sorted(args.folder.glob("*.bvh"), key=lambda p: p.stat().st_size, reverse=True)
    if not files:
        print(f"no .bvh files in {args.folder}", file=sys.stderr)
        return 2
    read_bvh(files[0])  # warm imports and caches once
    largest = files[0]
    t = median_seconds(lambda: read_bvh(largest), args.runs)
    size_mb = largest.stat().st_size / 1e6
    print(f"largest file: {largest.name} ({size_mb:.2f} MB): median read {t * 1e3:.1f} ms")
    print(f"(median of {args.runs} runs each)\n")
    print(f"{'file':45s} {'MB':>6s} {'frames':>7s} {'chan':>5s} {'read ms':>8s} {'write ms':>9s}")
    for path in files:
        clip = read_bvh(path)
        r = median_seconds(lambda p=path: read_bvh(p), args.runs)
        w = median_seconds(lambda c=clip: format_bvh(c), args.runs)
        print(
            f"{path.name:45s} {path.stat().st_size / 1e6:6.2f} {clip.n_frames:7d} "
            f"{clip.skeleton.n_channels:5d} {r * 1e3:8.1f} {w * 1e3:9.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
