"""Scale: `defmove info`, `apply` and `batch` on a 100,000-frame clip and on a 500-joint rig.

    .venv/bin/python benchmarks/bench_scale.py [--frames 100000] [--joints 500] [--keep DIR]

Generates (in a temporary folder, never committed) a 100,000-frame capture by repeating the rows
of the shared PyMO walk (23 joints, 72 channels: about 57 MB) and a 500-joint rig (a body with
20 long tails: 1,503 channels, 2,000 frames of smooth motion), then runs each command as a real
process under `/usr/bin/time -v` (wall time, peak resident memory of the largest process) and,
in this process, the reader alone under tracemalloc (its own peak). Prints one table; the peak
memory is also given as a multiple of the clip's channel array (frames × channels × 8 bytes),
above the resident memory of the same command on a two-frame clip (the interpreter, numpy and
Numba alone).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "bvh"
DEFMOVE = [sys.executable, "-m", "solver.cli"]


# ----------------------------------------------------------------------------- inputs
def long_clip(path: Path, frames: int) -> None:
    """The PyMO walk's rows repeated to `frames` frames (the hierarchy as it is)."""
    src = (SHARED / "pymo_av_8walk_xyz.bvh").read_bytes().replace(b"\r\n", b"\n")
    head_end = src.index(b"Frames:")
    ft = src.index(b"Frame Time:")
    rows_start = src.index(b"\n", ft) + 1
    rows = src[rows_start:].rstrip(b"\n").split(b"\n")
    with path.open("wb") as f:
        f.write(src[:head_end] + b"Frames: %d\n" % frames + src[ft:rows_start])
        for k in range(0, frames, len(rows)):
            f.write(b"\n".join(rows[: min(len(rows), frames - k)]) + b"\n")


def rig(path: Path, joints: int, frames: int) -> list[str]:
    """A body (hips, spine, two legs, two arms) and tails of 24 joints up to `joints` joints,
    with smooth motion; returns the names of the tails' tips."""
    lines = ["HIERARCHY", "ROOT Hips", "{", "\tOFFSET 0 90 0"]
    lines.append("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    count, tips = 1, []

    def chain(prefix: str, n: int, step: str, depth: int) -> None:
        nonlocal count
        for i in range(n):
            tab = "\t" * (depth + i)
            lines.extend([f"{tab}JOINT {prefix}{i}", f"{tab}{{", f"{tab}\tOFFSET {step}"])
            lines.append(f"{tab}\tCHANNELS 3 Zrotation Xrotation Yrotation")
            count += 1
        tab = "\t" * (depth + n)
        lines.extend([f"{tab}End Site", f"{tab}{{", f"{tab}\tOFFSET {step}", f"{tab}}}"])
        for i in reversed(range(n)):
            lines.append("\t" * (depth + i) + "}")

    for name, step in (("LLeg", "0 -9 0"), ("RLeg", "0 -9 0"), ("Spine", "0 6 0")):
        chain(name, 5 if "Leg" in name else 4, step, 1)
    for name, step in (("LArm", "6 0 0"), ("RArm", "-6 0 0")):
        chain(name, 4, step, 1)
    k = 0
    while count < joints:
        n = min(24, joints - count)
        chain(f"Tail{k}_", n, "0 0 -2", 1)
        tips.append(f"Tail{k}_{n - 1}")
        k += 1
    lines.append("}")
    channels = 6 + 3 * (count - 1)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    with path.open("w") as f:
        f.write("\n".join(lines) + "\n")
        for t in range(frames):
            phase = 2 * math.pi * t / 120
            row = ["0", "90", f"{t * 0.5:.4f}", "0", "0", "0"]
            angle = f"{10 * math.sin(phase):.4f}"
            row += [angle, "0", "0"] * ((channels - 6) // 3)
            f.write(" ".join(row) + "\n")
    return tips


def tiny(path: Path, source: Path) -> None:
    """The first two frames of `source`: the baseline (imports, Numba cache) of a command."""
    text = source.read_text()
    head, _, rest = text.partition("Frame Time:")
    ft, _, rows = rest.partition("\n")
    head = re.sub(r"Frames:\s*\d+", "Frames: 2", head)
    path.write_text(head + "Frame Time:" + ft + "\n" + "\n".join(rows.split("\n")[:2]) + "\n")


def rig_set(path: Path, tips: list[str]) -> None:
    doc = {
        "format": "defmove.constraints",
        "version": 1,
        "constraints": [
            {"name": "left foot", "effector": "LLeg4", "priority": 1},
            {"name": "right foot", "effector": "RLeg4", "priority": 1},
            {
                "name": "tail",
                "effector": tips[0],
                "priority": 2,
                "recruit": 12,
                "goals": [{"kind": "offset", "offset": [0, 10, 0], "timing": [5, 10, 40, 50]}],
            },
        ],
    }
    path.write_text(json.dumps(doc, indent=1))


# ----------------------------------------------------------------------------- measuring
def timed(args: list[str]) -> tuple[float, int, int]:
    """(wall seconds, peak RSS in bytes of the largest process, exit status) of a command."""
    run = subprocess.run(
        ["/usr/bin/time", "-v", *args], cwd=REPO, capture_output=True, text=True, check=False
    )
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", run.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", run.stderr)
    parts = [float(x) for x in wall.group(1).split(":")]
    seconds = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    if run.returncode:
        tail = [line for line in run.stderr.splitlines() if line.startswith("defmove")]
        print(f"  ! exit {run.returncode}: {' | '.join(tail[-3:])}", file=sys.stderr)
    return seconds, rss * 1024, run.returncode


def _apply(clip: Path, set_path: Path, out: Path) -> list[str]:
    edited, report = out / "edited.bvh", out / "edited.report.json"
    return ["apply", str(clip), str(set_path), "-o", str(edited), "--report", str(report)]


def _batch(clip: Path, set_path: Path, out: Path) -> list[str]:
    return ["batch", str(set_path), str(clip), "-o", str(out / "batch"), "--jobs", "1", "--reports"]


def reader_alone(path: Path) -> tuple[float, int, tuple[int, int]]:
    from solver.files.bvh import read_bvh

    tracemalloc.start()
    t0 = time.perf_counter()
    clip = read_bvh(path)
    seconds = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return seconds, peak, clip.channels.shape


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--joints", type=int, default=500)
    ap.add_argument("--rig-frames", type=int, default=2_000)
    ap.add_argument("--keep", type=Path, default=None, help="generate into DIR and keep it")
    args = ap.parse_args(argv)
    work = args.keep or Path(tempfile.mkdtemp(prefix="defmove-scale-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        walk, body = work / "walk_100k.bvh", work / "rig_500.bvh"
        long_clip(walk, args.frames)
        tips = rig(body, args.joints, args.rig_frames)
        rig_set(work / "rig_set.json", tips)
        tiny(work / "walk_tiny.bvh", walk)
        tiny(work / "rig_tiny.bvh", body)
        walk_set = REPO / "resources" / "demo_reach.json"
        cases = [
            ("walk", walk, walk_set, work / "walk_tiny.bvh"),
            ("rig", body, work / "rig_set.json", work / "rig_tiny.bvh"),
        ]
        warm = [*DEFMOVE, "info", str(work / "walk_tiny.bvh")]
        subprocess.run(warm, cwd=REPO, check=True, capture_output=True)
        head = ("clip", "command", "MB", "frames", "chan", "wall s", "peak MB", "base MB")
        print("{:5s} {:7s} {:>6s} {:>7s} {:>5s} {:>7s} {:>8s} {:>8s}".format(*head), end="")
        print("  (peak-base)/array")
        for label, clip, set_path, small in cases:
            size = clip.stat().st_size
            seconds, peak, shape = reader_alone(clip)
            array = shape[0] * shape[1] * 8
            print(
                f"{label:5s} {'read':7s} {size / 1e6:6.1f} {shape[0]:7d} {shape[1]:5d} "
                f"{seconds:7.2f} {peak / 1e6:8.1f} {'':>8s} {peak / array:17.2f}x  (tracemalloc)"
            )
            out = work / f"out_{label}"
            out.mkdir(exist_ok=True)
            commands = {
                "info": lambda c: ["info", str(c)],
                "apply": lambda c, o=out, s=set_path: _apply(c, s, o),
                "batch": lambda c, o=out, s=set_path: _batch(c, s, o),
            }
            for name, make in commands.items():
                _, base, _ = timed([*DEFMOVE, *make(small)])
                seconds, peak, code = timed([*DEFMOVE, *make(clip)])
                ratio = (peak - base) / array
                print(
                    f"{label:5s} {name:7s} {size / 1e6:6.1f} {shape[0]:7d} {shape[1]:5d} "
                    f"{seconds:7.2f} {peak / 1e6:8.1f} {base / 1e6:8.1f} {ratio:17.2f}x"
                    + ("" if code == 0 else f"  exit {code}"),
                    flush=True,
                )
        print(f"(channel array = frames × channels × 8 bytes; inputs in {work})")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
