"""The `--report` JSON of `defmove apply` (see ../shared/specs/cli.md)."""

from __future__ import annotations

import json
from typing import Any

from solver.clip import Clip
from solver.sets.model import BoundSet


def edit_report(clip: Clip, bound: BoundSet, errors, solve_seconds: float) -> dict[str, Any]:
    """The report document: frames, frame time, solve time, per-constraint error per frame.

    `errors` (F, K) distances in the set's units between each effector and its instantaneous goal
    in the constrained dimensions (0 where the constraint is not active), K in `bound` order.
    """
    return {
        "frames": clip.n_frames,
        "frame_time": clip.frame_time,
        "solve_seconds": float(solve_seconds),
        "constraints": [
            {
                "name": c.name,
                "priority": int(c.priority),
                "error": [float(e) for e in errors[:, k]],
            }
            for k, c in enumerate(bound.constraints)
        ],
    }


def dump_report(report: dict[str, Any]) -> str:
    return json.dumps(report, indent=1) + "\n"
