"""The `--report` JSON of `defmove apply` (see ../shared/specs/cli.md and docs/cli.md).

Outputs are always finite: `check_finite_result` refuses a solve whose clip or errors hold a
NaN or an infinity before anything is written, and `dump_report` writes strict JSON only
(`allow_nan=False`), refusing a non-finite value at its JSON path. One exception, by the
contract (constraint-set-v2.md): an aim constraint has no direction on a frame where its goal
sits on the effector point; the solver gives that frame's error as NaN, `check_finite_result`
lets exactly those NaNs through, and the report writes them as `null`.

Units: each constraint object says its `"unit"`: the set's length unit ("clip", "m", ...) for
point, line, plane and centre-of-mass constraints, "deg" for orientation and aim constraints,
whose errors the solver gives in degrees.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from solver.clip import Clip
from solver.errors import NonFiniteOutputError
from solver.ik.smoothness import edit_smoothness
from solver.sets.model import BoundSet
from solver.sets.strict_json import json_path

_TO_REPORT = "nothing was written; an input within docs/limits.md should not do this: report it"


ANGLE_TASKS = ("orientation", "aim")


def constraint_unit(task: str, units: str) -> str:
    """The unit of a constraint's errors: "deg" for orientation and aim, else `units`."""
    return "deg" if task in ANGLE_TASKS else units


def _errors(column: np.ndarray, task: str) -> list[float | None]:
    """One constraint's errors as JSON values: an aim's NaN (no direction) is null."""
    if task == "aim":
        return [None if math.isnan(e) else float(e) for e in column.tolist()]
    return [float(e) for e in column]


def edit_report(
    original: Clip,
    edited: Clip,
    bound: BoundSet,
    errors,
    solve_seconds: float,
    units: str = "clip",
) -> dict[str, Any]:
    """The report document: frames, frame time, solve time, per-constraint error per frame with
    its unit, and how smooth the edit is (`solver.ik.smoothness`).

    `errors` (F, K), K in `bound` order (0 where the constraint is not active): for point, line,
    plane and centre-of-mass constraints the distance in the set's units (`units`, the set's
    length unit) between the effector and its instantaneous goal in the constrained dimensions;
    for orientation and aim constraints an angle in degrees, NaN (written null) on the frames
    where an aim has no direction.
    """
    return {
        "frames": original.n_frames,
        "frame_time": original.frame_time,
        "solve_seconds": float(solve_seconds),
        "constraints": [
            {
                "name": c.name,
                "priority": int(c.priority),
                "unit": constraint_unit(c.task, units),
                "error": _errors(np.asarray(errors[:, k], dtype=float), c.task),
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


def check_finite_result(
    result: Any, clip_path: Any = None, set_path: Any = None, bound: BoundSet | None = None
) -> None:
    """Refuse (`NonFiniteOutputError`, nothing written) an edit whose clip or per-frame errors
    hold a NaN or an infinity: names the clip file, the frame and the channel or constraint.

    `result` is a `solver.ik.edit.EditResult` (its `clip` and `errors` (F, K) are read). With
    `bound` (the set the solve used), a NaN in the errors of an aim constraint is let through:
    the frames where the aim had no direction (the report writes null); nothing else is."""
    check_finite_clip(result.clip, clip_path, set_path)
    errors = np.asarray(result.errors, dtype=float)
    bad = ~np.isfinite(errors)
    if bound is not None and errors.ndim == 2 and errors.shape[1] == len(bound.constraints):
        aims = np.array([c.task == "aim" for c in bound.constraints], dtype=bool)
        bad &= ~(np.isnan(errors) & aims[None, :])
    if errors.size and bad.any():
        f, k = (int(i) for i in np.argwhere(bad)[0])
        raise NonFiniteOutputError.of_solve(
            f"constraint {k} the non-finite error {errors[f, k]}; {_TO_REPORT}",
            clip_path,
            set_path,
            f,
        )


def check_finite_clip(clip: Clip, clip_path: Any = None, set_path: Any = None) -> None:
    """Refuse a clip to be written whose channels are not all finite (the first one named)."""
    channels = clip.channels
    if np.isfinite(channels).all():
        return
    f, c = (int(i) for i in np.argwhere(~np.isfinite(channels))[0])
    skel = clip.skeleton
    j = int(skel.channel_joint[c])
    channel = skel.joints[j].channels[c - int(skel.channel_start[j])]
    raise NonFiniteOutputError.of_solve(
        f"{skel.names[j]}.{channel} the non-finite value {channels[f, c]}; {_TO_REPORT}",
        clip_path,
        set_path,
        f,
    )


def _first_non_finite(doc: Any) -> list[str | int] | None:
    """JSON path parts of the first number of `doc` that is not finite (iterative walk)."""
    stack: list[tuple[Any, list[str | int]]] = [(doc, [])]
    while stack:
        node, parts = stack.pop()
        if isinstance(node, float) and not math.isfinite(node):
            return parts
        if isinstance(node, dict):
            stack.extend((v, [*parts, k]) for k, v in reversed(list(node.items())))
        elif isinstance(node, list | tuple):
            if all(type(x) is float for x in node):  # the long per-frame error lists
                bad = [i for i, x in enumerate(node) if not math.isfinite(x)]
                if bad:
                    return [*parts, bad[0]]
                continue
            stack.extend((v, [*parts, i]) for i, v in reversed(list(enumerate(node))))
    return None


def dump_report(report: dict[str, Any], path: Any = None) -> str:
    """The report's text: strict JSON (no NaN or Infinity, which are not JSON), one space indent.

    Raises `NonFiniteOutputError` at the JSON path of a non-finite number (`path` the report)."""
    where = _first_non_finite(report)
    if where is not None:
        raise NonFiniteOutputError(
            f"the report would hold a non-finite number, which JSON cannot; {_TO_REPORT}",
            None if path is None else str(path),
            json_path(where),
        )
    return json.dumps(report, indent=1, allow_nan=False) + "\n"
