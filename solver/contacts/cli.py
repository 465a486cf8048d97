"""The command-line work of foot contacts: `defmove contacts` and `--plant-feet` (apply, batch).

Kept here so that solver/cli/ only parses arguments and calls these (foot-contacts.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from solver.errors import InputError

if TYPE_CHECKING:
    from solver.clip import Clip
    from solver.contacts.detect import Detection
    from solver.sets.model import ConstraintSet

# Only the parser's options are needed at start-up: the work imports numpy in its functions.


def planted_set(
    cset: ConstraintSet,
    clip: Clip,
    clip_units: str | None = None,
    up: str | None = None,
    feet: Sequence[str] | None = None,
) -> tuple[ConstraintSet, Detection]:
    """`cset` with `clip`'s plant set above it (priority 1; the set's own priorities moved
    down by one), the plant set written in `cset`'s units; and the detection."""
    from solver.contacts.detect import detect_contacts
    from solver.contacts.plant import plant_for_set, plant_set, with_plant
    from solver.sets.binding import set_to_clip_factor

    detection = detect_contacts(clip, feet=feet, clip_units_override=clip_units, up=up)
    factor = set_to_clip_factor(cset, clip, clip_units, up)
    plant = plant_for_set(cset, plant_set(detection), factor)
    return with_plant(cset, plant), detection


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `defmove contacts` (beside CLIP.bvh, --clip-units and --up)."""
    p.add_argument("-o", "--output", metavar="SET.json", help="write the plant set (version 1)")
    p.add_argument(
        "--feet",
        metavar="J,...",
        help="the foot joints (own or H-Anim names), comma-separated (default: heel and toe "
        "of each leg found by H-Anim names)",
    )
    p.add_argument(
        "--height",
        type=float,
        metavar="H",
        help="largest height above the floor in contact, clip units (default 0.03 x the "
        "figure's height)",
    )
    p.add_argument(
        "--speed",
        type=float,
        metavar="V",
        help="largest speed in contact, clip units per second (default 0.5 x the figure's "
        "height per second)",
    )
    p.add_argument(
        "--min-contact", type=float, default=0.1, metavar="S", help="shortest contact, s (0.1)"
    )
    p.add_argument(
        "--min-gap", type=float, default=0.05, metavar="S", help="shortest gap kept, s (0.05)"
    )
    p.add_argument("--json", action="store_true", help="print the contacts as JSON")


def feet_list(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--feet needs at least one joint name", None)
    return names


def run_contacts(args: argparse.Namespace) -> int:
    """`defmove contacts`: detect, write the set (-o) and/or print the contacts (--json)."""
    from solver.cli.main import EXIT_OK, print_json
    from solver.cli.pipeline import _write, check_output_paths, units_override
    from solver.contacts.detect import detect_contacts
    from solver.contacts.plant import plant_set
    from solver.files.bvh import read_bvh
    from solver.sets.io import dump_constraint_set

    if args.output is None and not args.json:
        raise InputError("nothing to do: give -o SET.json and/or --json", args.clip)
    check_output_paths([args.clip], [args.output])
    clip = read_bvh(args.clip)
    detection = detect_contacts(
        clip,
        feet=feet_list(args.feet),
        height=args.height,
        speed=args.speed,
        min_contact=args.min_contact,
        min_gap=args.min_gap,
        clip_units_override=units_override(args.clip_units),
        up=units_override(args.up),
    )
    if args.output is not None:
        _write(args.output, dump_constraint_set(plant_set(detection)))
    if args.json:
        print_json(detection.to_json(clip))
    shares = ", ".join(
        f"{p.name} {len(detection.of_point(k))} ({100 * detection.share(k):.0f} % of frames)"
        for k, p in enumerate(detection.points)
    )
    where = f"wrote {args.output}: " if args.output else ""
    print(f"{where}{len(detection.contacts)} contacts: {shares}", file=sys.stderr)
    return EXIT_OK
