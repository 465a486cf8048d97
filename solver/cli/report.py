"""The `--report` JSON of `defmove apply` (see ../shared/specs/cli.md and docs/cli.md)."""

from __future__ import annotations

import json
from typing import Any

from solver.clip import Clip
from solver.ik.smoothness import edit_smoothness
from solver.sets.model import BoundSet


def edit_report(
    original: Clip, edited: Clip, bound: BoundSet, errors, solve_seconds: float
) -> dict[str, Any]:
    """The report document: frames, frame time, solve time, per-constraint error per frame, and
    how smooth the edit is (`solver.ik.smoothness`).

    `errors` (F, K) distances in the set's units between each effector and its instantaneous goal
    in the constrained dimensions (0 where the constraint is not active), K in `bound` order.
    """
    return {
        "frames": original.n_frames,
        "frame_time": original.frame_time,
        "solve_seconds": float(solve_seconds),
        "constraints": [
            {
                "name": c.name,
                "priority": int(c.priority),
                "error": [float(e) for e in errors[:, k]],
            }
            for k, c in enumerate(bound.constraints)
        ],
        **smoothness_fields(original, edited),
    }


def smoothness_fields(original: Clip, edited: Clip) -> dict[str, Any]:
    """`"smoothness"`: {joint name: largest |u_{t+1} − u_t| in degrees}, as the contract says;
    `"smoothness_summary"`: the worst rotation jump, the translation figure (joints with position
    channels: the root) and the bounds in force at the clip's frame rate (issue 7's rule)."""
    s = edit_smoothness(original, edited)
    worst = s.worst_rotation()
    return {
        "smoothness": s.joint_max_deg(),
        "smoothness_summary": {
            "frame_rate": s.frame_rate,
            "rotation_bound_deg": s.rotation_bound_deg,
            "rotation_max_deg": worst.value,
            "rotation_max_joint": worst.joint or None,
            "rotation_max_frame": worst.frame if worst.frame >= 0 else None,
            "rotation_values_over_bound": len(s.rotation_jumps()),
            "rotation_values_over_bound_beyond_original_jerk": len(s.excess_jumps()),
            "translation_unit": "figure size per frame^2",
            "translation_bound": s.translation_bound,
            "translation_max": s.worst_translation().value,
            "translation_values_over_bound": len(s.translation_jumps()),
            "figure_size": s.size,
        },
    }


def dump_report(report: dict[str, Any]) -> str:
    return json.dumps(report, indent=1) + "\n"
