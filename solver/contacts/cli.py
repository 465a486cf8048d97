"""The command-line work of foot contacts: `defmove contacts` and `--plant-feet` (apply, batch).

Kept here so that solver/cli/ only parses arguments and calls these (foot-contacts.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

from solver.errors import InputError

if TYPE_CHECKING:
    from solver.clip import Clip
    from solver.contacts.detect import Detection
    from solver.sets.model import ConstraintSet

# Only the parser's options are needed at start-up: the work imports numpy in its functions.
# The defaults (solver.contacts.detect: MIN_CONTACT_S, MIN_GAP_S), repeated for the help texts.
_MIN_CONTACT_S, _MIN_GAP_S = 0.1, 0.05
# The detection's options, shared by `contacts` and by `apply` / `batch` with --plant-feet:
# (flag, attribute).
THRESHOLD_OPTIONS = (
    ("--feet", "feet"),
    ("--height", "height"),
    ("--speed", "speed"),
    ("--min-contact", "min_contact"),
    ("--min-gap", "min_gap"),
)


@dataclass(frozen=True)
class PlantOptions:
    """The detection's options for `--plant-feet` (None: the default); picklable for batch's
    worker processes."""

    feet: tuple[str, ...] | None = None
    height: float | None = None
    speed: float | None = None
    min_contact: float | None = None
    min_gap: float | None = None

    def detect_arguments(self) -> dict:
        """Keyword arguments of `detect_contacts` (beside the clip, its unit and up axis)."""
        return {
            "feet": list(self.feet) if self.feet else None,
            "height": self.height,
            "speed": self.speed,
            "min_contact": _MIN_CONTACT_S if self.min_contact is None else self.min_contact,
            "min_gap": _MIN_GAP_S if self.min_gap is None else self.min_gap,
        }


def plant_options(args: argparse.Namespace) -> PlantOptions | None:
    """The `--plant-feet` options of `apply` / `batch` (None without --plant-feet). A
    threshold given without --plant-feet, or a negative or non-finite one, is refused."""
    given = [flag for flag, attr in THRESHOLD_OPTIONS if getattr(args, attr, None) is not None]
    if not getattr(args, "plant_feet", False):
        if given:
            raise InputError(f"{', '.join(given)}: only with --plant-feet", None)
        return None
    for flag, attr in THRESHOLD_OPTIONS[1:]:
        value = getattr(args, attr)
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise InputError(f"{flag} must be a finite number >= 0, got {value!r}", None)
    feet = feet_list(args.feet)
    return PlantOptions(
        feet=tuple(feet) if feet else None,
        height=args.height,
        speed=args.speed,
        min_contact=args.min_contact,
        min_gap=args.min_gap,
    )


def planted_set(
    cset: ConstraintSet,
    clip: Clip,
    clip_units: str | None = None,
    up: str | None = None,
    options: PlantOptions | bool | None = None,
) -> tuple[ConstraintSet, Detection]:
    """`cset` with `clip`'s plant set above it (priority 1; the set's own priorities moved
    down by one), the plant set written in `cset`'s units; and the detection, with `options`'
    thresholds (True or None: the defaults)."""
    from solver.contacts.detect import detect_contacts
    from solver.contacts.plant import plant_for_set, plant_set, with_plant
    from solver.sets.binding import set_to_clip_factor

    if not isinstance(options, PlantOptions):
        options = PlantOptions()
    detection = detect_contacts(
        clip, **options.detect_arguments(), clip_units_override=clip_units, up=up
    )
    factor = set_to_clip_factor(cset, clip, clip_units, up)
    plant = plant_for_set(cset, plant_set(detection), factor)
    return with_plant(cset, plant), detection


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `defmove contacts` (beside CLIP.bvh, --clip-units and --up)."""
    p.add_argument("-o", "--output", metavar="SET.json", help="write the plant set (version 1)")
    add_threshold_arguments(p)
    p.add_argument("--json", action="store_true", help="print the contacts as JSON")


def add_threshold_arguments(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The detection's options (THRESHOLD_OPTIONS): `contacts`' own, and `apply`'s and
    `batch`'s for --plant-feet. Each defaults to None (the detection's default)."""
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
        "--min-contact",
        type=float,
        metavar="S",
        help=f"shortest contact, s (default {_MIN_CONTACT_S:g})",
    )
    p.add_argument(
        "--min-gap", type=float, metavar="S", help=f"shortest gap kept, s (default {_MIN_GAP_S:g})"
    )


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
    feet = feet_list(args.feet)
    options = PlantOptions(
        tuple(feet) if feet else None, args.height, args.speed, args.min_contact, args.min_gap
    )
    detection = detect_contacts(
        clip,
        **options.detect_arguments(),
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
