"""The `defmove` command line: info, apply, validate, batch (contract: ../shared/specs/cli.md).

Exit status 0 on success, 2 on bad input, 1 on an internal failure. Messages name the file and the
place in it; no traceback unless DEFMOVE_DEBUG is set. Never imports Qt.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import traceback
from collections.abc import Sequence

from solver.errors import InputError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
CLIP_UNIT_CHOICES = ("auto", "m", "cm", "mm", "in", "cmu")

log = logging.getLogger("defmove")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="defmove",
        description="DefMove batch tools: inspect clips, apply constraint sets by prioritized IK.",
    )
    p.add_argument("--verbose", "-v", action="store_true", help="log what happens")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    info = sub.add_parser("info", help="skeleton and clip summary")
    info.add_argument("clip", metavar="CLIP.bvh")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--units", choices=CLIP_UNIT_CHOICES, default="auto", help="override units")
    info.add_argument("--up", choices=("auto", "x", "y", "z"), default="auto", help="override up")

    apply = sub.add_parser("apply", help="apply a constraint set to a clip")
    apply.add_argument("clip", metavar="CLIP.bvh")
    apply.add_argument("set", metavar="SET.json")
    apply.add_argument("-o", "--output", required=True, metavar="OUT.bvh")
    apply.add_argument("--report", metavar="REPORT.json", help="write per-frame errors as JSON")
    apply.add_argument("--clip-units", choices=CLIP_UNIT_CHOICES, default="auto")

    batch = sub.add_parser("batch", help="apply a constraint set to many clips in parallel")
    batch.add_argument("set", metavar="SET.json")
    batch.add_argument("clips", nargs="+", metavar="CLIP.bvh")
    batch.add_argument("-o", "--output-dir", required=True, metavar="OUTDIR")
    batch.add_argument("--jobs", "-j", type=int, default=None, help="parallel processes")
    batch.add_argument("--clip-units", choices=CLIP_UNIT_CHOICES, default="auto")
    batch.add_argument("--reports", action="store_true", help="also write OUTDIR/NAME.report.json")

    validate = sub.add_parser("validate", help="check a constraint set (against a clip)")
    validate.add_argument("set", metavar="SET.json")
    validate.add_argument("--clip", metavar="CLIP.bvh")
    return p


def _terminated(signum, frame) -> None:
    # SIGTERM (a scheduler, `timeout`, a closing terminal) unwinds like Ctrl-C, so that an
    # atomic write in progress removes its temporary file instead of leaving it behind.
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminated)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="defmove: %(message)s",
    )
    from solver.cli import commands

    command = {
        "info": commands.run_info,
        "apply": commands.run_apply,
        "batch": commands.run_batch,
        "validate": commands.run_validate,
    }[args.command]
    try:
        return command(args)
    except InputError as exc:
        print(f"defmove: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("defmove: interrupted", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # an internal failure: say so without a bare traceback
        print(f"defmove: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("DEFMOVE_DEBUG"):
            traceback.print_exc()
        else:
            print("defmove: set DEFMOVE_DEBUG=1 to see the traceback", file=sys.stderr)
        return EXIT_INTERNAL


def print_json(obj) -> None:
    # ASCII escapes: valid JSON whatever the terminal's or pipe's encoding (names may be any text).
    json.dump(obj, sys.stdout, indent=1, ensure_ascii=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    sys.exit(main())
