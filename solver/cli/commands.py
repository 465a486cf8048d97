"""The work of each `defmove` subcommand; `solver.cli.main` parses arguments and maps errors to
exits."""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from solver.cli.main import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_OK, print_json
from solver.errors import InputError


# ------------------------------------------------------------------------------------- info
def clip_summary(path: str, units: str = "auto", up: str = "auto") -> dict:
    """The `info --json` object for the clip at `path`."""
    from solver.files.bvh import read_bvh
    from solver.files.units import clip_units
    from solver.names.hanim import hanim_names

    clip = read_bvh(path)
    info = clip_units(
        clip,
        override_units=None if units == "auto" else units,
        override_up=None if up == "auto" else up,
    )
    sk = clip.skeleton
    hanim = hanim_names(sk.names)
    return {
        "frames": clip.n_frames,
        "frame_time": clip.frame_time,
        "units": info.name,
        "up": info.up,
        "joints": [
            {
                "name": j.name,
                "hanim": hanim[i],
                "parent": sk.names[j.parent] if j.parent >= 0 else None,
                "channels": list(j.channels),
            }
            for i, j in enumerate(sk.joints)
        ],
    }


def run_info(args: argparse.Namespace) -> int:
    summary = clip_summary(args.clip, args.units, args.up)
    if args.json:
        print_json(summary)
        return EXIT_OK
    n_ch = sum(len(j["channels"]) for j in summary["joints"])
    fps = 1.0 / summary["frame_time"]
    print(f"{args.clip}")
    print(
        f"  {summary['frames']} frames at {summary['frame_time']:g} s ({fps:.3f} fps), "
        f"{len(summary['joints'])} joints, {n_ch} channels, units {summary['units']}, "
        f"up {summary['up']}"
    )
    width = max(len(j["name"]) for j in summary["joints"])
    for j in summary["joints"]:
        hanim = j["hanim"] or "-"
        print(f"  {j['name']:<{width}}  {hanim:<20}  {' '.join(j['channels'])}")
    return EXIT_OK


# ------------------------------------------------------------------------------------- apply
def run_apply(args: argparse.Namespace) -> int:
    from solver.cli.pipeline import apply_files

    summary = apply_files(args.clip, args.set, args.output, args.report, args.clip_units)
    print(
        f"wrote {summary.output}: {summary.solved_frames} of {summary.frames} frames solved "
        f"in {summary.solve_seconds:.2f} s",
        file=sys.stderr,
    )
    return EXIT_OK


# ------------------------------------------------------------------------------------- validate
def run_validate(args: argparse.Namespace) -> int:
    from solver.sets.io import load_constraint_set

    cset = load_constraint_set(args.set)
    levels = sorted({c.priority for c in cset.constraints})
    where = ""
    if args.clip:
        from solver.files.bvh import read_bvh
        from solver.sets.binding import bind_constraint_set

        bind_constraint_set(cset, read_bvh(args.clip), path=args.set)
        where = f" and matches {args.clip}"
    print(
        f"{args.set}: valid{where}: {len(cset.constraints)} constraints on "
        f"{len(levels)} priority levels"
    )
    return EXIT_OK


# ------------------------------------------------------------------------------------- batch
def _batch_job(clip: str, set_path: str, output: str, report: str | None, units: str):
    """Runs in a worker process: returns ("ok", summary) or ("bad"/"internal", message)."""
    from solver.cli.pipeline import apply_set
    from solver.sets.io import load_constraint_set

    try:
        cset = load_constraint_set(set_path)
        return "ok", apply_set(clip, cset, output, report, units, set_path=set_path)
    except InputError as exc:
        # Name the clip when the message names another file (the set, the output).
        same = exc.path is not None and os.fspath(exc.path) == os.fspath(clip)
        return "bad", str(exc) if same else f"{clip}: {exc}"
    except Exception as exc:
        return "internal", f"{clip}: internal error: {type(exc).__name__}: {exc}"


class ProgressBar:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal)."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total, self.done, self.stream = total, 0, stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.start = time.perf_counter()

    def step(self, label: str) -> None:
        self.done += 1
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = f"[{bar}] {self.done}/{self.total} {label}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + line)
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def run_batch(args: argparse.Namespace) -> int:
    from solver.sets.io import load_constraint_set

    load_constraint_set(args.set)  # a bad set is refused before any clip is touched
    names = [Path(c).name for c in args.clips]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"several input clips share the output name(s) {dup}", args.output_dir)
    out_dir = Path(args.output_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(
            "is not a folder: -o names the folder the clips are written to", str(out_dir)
        )
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder: {exc.strerror or exc}", str(out_dir)) from None
    jobs = args.jobs or os.cpu_count() or 1
    jobs = max(1, min(jobs, len(args.clips)))
    bar = ProgressBar(len(args.clips))
    failures: list[tuple[str, str, str]] = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {}
        for clip in args.clips:
            out = out_dir / Path(clip).name
            report = str(out.with_suffix(".report.json")) if args.reports else None
            fut = pool.submit(_batch_job, clip, args.set, str(out), report, args.clip_units)
            futures[fut] = clip
        try:
            for fut in as_completed(futures):
                clip = futures[fut]
                try:
                    status, payload = fut.result()
                except Exception as exc:  # the worker process itself died
                    status, payload = "internal", f"{clip}: worker failed: {exc}"
                if status == "ok":
                    bar.step(f"{Path(clip).name} ok")
                else:
                    failures.append((clip, status, payload))
                    bar.step(f"{Path(clip).name} FAILED")
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: start no further clip
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    ok = len(args.clips) - len(failures)
    print(f"{ok} of {len(args.clips)} clips written to {out_dir}", file=sys.stderr)
    for _clip, _status, message in failures:
        print(f"defmove: failed: {message}", file=sys.stderr)
    if any(s == "internal" for _, s, _ in failures):
        return EXIT_INTERNAL
    return EXIT_BAD_INPUT if failures else EXIT_OK
