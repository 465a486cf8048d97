"""Peer benchmark: DefMove and PlaCo side by side on the reference problem of bench_solver.py.

The problem (`bench_solver.reference_set`): both feet hold their original trajectories (level 1),
a left-elbow goal (level 2) and a conflicting left-wrist goal (level 3) in the root's frame,
joint-angle preservation, every goal active on every frame. DefMove solves it with `edit_clip`;
PlaCo (https://github.com/Rhoban/placo, a QP-based IK in C++) gets the same problem on a robot
generated from the BVH skeleton (`skeleton_urdf`) and is driven as its users drive it (`PlacoEdit`).

    .venv/bin/python benchmarks/bench_peer.py [CLIP.bvh ...] [--runs N] [--frames N]
        [--placo-iterations N,N] [--threads N]

PlaCo is an optional extra: `.venv/bin/pip install -e ".[bench]"` (or `pip install "placo>=0.9"`).

Prints per clip, measured in the same run: ms per frame for both (wall, median of the runs; for
PlaCo also the share spent inside its update_kinematics() + solve() calls, without the Python
that sets the targets), the ratio, and both solvers' errors per level and their departure from
the original joint angles, all computed by the same code from the channels each returns.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_solver lives beside this file

from bench_solver import DEFAULT_CLIPS, reference_set

from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.units import clip_units, rest_points
from solver.ik.edit import default_threads, edit_clip
from solver.ik.problem import SolverSettings
from solver.kinematics import forward_kinematics, to_joint_frame
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from solver.sets.model import BoundSet
from solver.skeleton import Skeleton

INSTALL_HINT = (
    "PlaCo is not installed. Install the benchmark extra:\n"
    '    .venv/bin/pip install -e ".[bench]"      (or: .venv/bin/pip install "placo>=0.9")'
)

# PlaCo's soft tasks add weight * |A dq - b|^2 to one QP objective, so priorities become weight
# ratios: the wrist gives way to the elbow 1000:1, preservation to both. The feet are hard
# equality constraints. (Squared errors: 1e-3 makes the elbow's share of the conflict ~1e-3.)
ELBOW_WEIGHT = 1.0
WRIST_WEIGHT = 1e-3
POSTURE_WEIGHT = 1e-5
# DefMove's joint-space metric: a root translation of 0.02 x the figure's size (the rest pose's
# largest extent) weighs like one radian (the solver's `translation_scale`); the posture task on
# the root's prismatic joints uses the same metric, so both trade translation for rotation alike.
TRANSLATION_SCALE = 0.02
# A damping of every step (PlaCo's RegularizationTask, the magnitude its documentation uses).
# Without it (only the QP's internal 1e-8) or at 1e-6 the undamped steps of the stretched,
# conflicting arm oscillate and miss the elbow goal by 2-3 units on most frames of the jump
# clip (measured on its first 300 frames); 1e-5 to 1e-3 all converge alike.
REGULARIZATION = 1e-4
# The first frame starts from the original pose and may be far from the solution; every later
# frame starts from the previous frame's solution (PlaCo's usual control-loop warm start) and
# takes a few solve() calls. Three budgets: 3, tracking (the hard feet end within 2e-3 of the
# figure's size on both clips); 10, close to converged (within 1e-4); and 0, converged by
# DefMove's own halting rule: as many calls as each frame takes for the hard feet to be within
# DefMove's tolerance and no task's error to change by more than its variation tolerance (both
# 1e-6 of the figure's size, `SolverSettings`) from one call to the next, at most
# CONVERGED_MAX_ITERATIONS. Past the first few calls, the errors shrink by a constant factor per
# call.
FIRST_FRAME_ITERATIONS = 30
CONVERGED = 0
CONVERGED_MAX_ITERATIONS = 300
DEFAULT_PLACO_ITERATIONS = (3, 10, CONVERGED)

AXIS_VECTOR = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
BASE_LINK = "defmove_base"


def figure_size(skeleton: Skeleton) -> float:
    """The rest pose's largest extent (End Sites included), clip units: DefMove's size."""
    pts = rest_points(skeleton)
    return float((pts.max(axis=0) - pts.min(axis=0)).max())


def recruited_columns(skeleton: Skeleton, bound: BoundSet) -> set[int]:
    """Clip columns some constraint may move: the recruited joints' rotation channels and a
    recruited root's position channels (the unknowns of DefMove's solve)."""
    columns: set[int] = set()
    for c in bound.constraints:
        for j in c.recruit_joints:
            columns.update(skeleton.rotation_columns[j])
            if skeleton.parents[j] < 0:
                columns.update(int(k) for k in skeleton.position_columns[j] if k >= 0)
    return columns


def needed_joints(skeleton: Skeleton, bound: BoundSet, frames: list[int]) -> list[int]:
    """Joints whose motion can move an effector or a goal frame: those joints and their
    ancestors, in skeleton order (parents before children)."""
    keep: set[int] = set()
    for j in [c.effector for c in bound.constraints] + frames:
        keep.update(skeleton.chain(j))
    return sorted(keep)


def skeleton_urdf(
    skeleton: Skeleton, joints: list[int], metres_per_unit: float
) -> tuple[str, dict[int, str]]:
    """A URDF robot of the `joints` of `skeleton`, lengths in metres: (URDF text, the URDF
    joint name of each clip column).

    Each BVH joint becomes a chain of one-axis URDF joints under its parent's link: a prismatic
    joint per position channel, then a revolute joint per rotation channel in the joint's
    channel order (BVH rotations are intrinsic, so Zrotation Yrotation Xrotation is
    Rz(z) Ry(y) Rx(x), three nested revolute joints). The chain starts at the BVH offset (the
    position channels replace it on their axes) and ends in a link named after the BVH joint,
    whose frame is the joint's frame. Limits are wide: the reference set has none.
    """
    links = [f'<link name="{BASE_LINK}"/>']
    urdf_joints = []
    column_joint: dict[int, str] = {}
    for j in joints:
        name = skeleton.names[j]
        parent_link = BASE_LINK if skeleton.parents[j] < 0 else skeleton.names[skeleton.parents[j]]
        offset = np.array(skeleton.offsets[j], dtype=float)
        offset[skeleton.position_columns[j] >= 0] = 0.0  # position channels replace the offset
        columns = list(skeleton.columns(j))
        # Translation before rotation, whatever the channel order (BVH: T(p) R).
        columns.sort(key=lambda c: bool(skeleton.channel_is_rotation[c]))
        # Links between the one-axis joints, the last one the BVH joint's own frame.
        columns_links = [f"{name}__{c}" for c in columns[:-1]] + [name]
        origin = " ".join(f"{v * metres_per_unit:.17g}" for v in offset)
        if not columns:
            urdf_joints.append(_urdf_joint(f"{name}__fixed", "fixed", parent_link, name, origin))
        for c, child in zip(columns, columns_links, strict=True):
            kind = "revolute" if skeleton.channel_is_rotation[c] else "prismatic"
            axis = AXIS_VECTOR["XYZ"[skeleton.channel_axis[c]]]
            joint_name = f"{name}__{skeleton.channel_names(j)[c - skeleton.channel_start[j]]}"
            urdf_joints.append(_urdf_joint(joint_name, kind, parent_link, child, origin, axis))
            column_joint[c] = joint_name
            parent_link, origin = child, "0 0 0"
        links.extend(f"<link name={quoteattr(link)}/>" for link in columns_links)
    body = "\n  ".join(links + urdf_joints)
    return f'<?xml version="1.0"?>\n<robot name="bvh_skeleton">\n  {body}\n</robot>\n', column_joint


def _urdf_joint(
    name: str, kind: str, parent: str, child: str, origin: str, axis: str | None = None
) -> str:
    text = (
        f"<joint name={quoteattr(name)} type={quoteattr(kind)}>"
        f"<parent link={quoteattr(parent)}/><child link={quoteattr(child)}/>"
        f'<origin xyz="{origin}" rpy="0 0 0"/>'
    )
    if axis is not None:
        text += f'<axis xyz="{axis}"/><limit lower="-1e4" upper="1e4" effort="1" velocity="1"/>'
    return text + "</joint>"


@dataclass
class PlacoRun:
    """`channels` (F, C) the edited clip's channels; `seconds` the whole frame loop (targets
    set, iterations), `cpu_seconds` its CPU time; `solver_seconds` the wall time inside
    update_kinematics() and solve()."""

    channels: np.ndarray
    seconds: float
    cpu_seconds: float
    solver_seconds: float
    calls: int  # solve() calls over all frames


class PlacoEdit:
    """The reference problem in PlaCo, built once for a clip: held feet as hard position tasks
    in the world, goals as soft position tasks relative to their frame's link (the root's),
    weighted by priority, and soft joints tasks (posture) toward the frame's original channels.

    The unknowns are DefMove's: the recruited clip columns, as URDF joints (floating base
    masked; the root moves through its prismatic and revolute joints). Joints on the chains
    that DefMove does not recruit are masked in PlaCo and set to their original values."""

    def __init__(self, clip: Clip, bound: BoundSet) -> None:
        import placo  # the optional extra; main() says how to install it when it is missing

        check_reference_shape(bound)
        sk = clip.skeleton
        self.clip = clip
        self.metres = clip_units(clip).metres_per_unit
        goal_frames = [g.frame for c in bound.constraints for g in c.goals if g.frame >= 0]
        urdf, self.column_joint = skeleton_urdf(
            sk, needed_joints(sk, bound, goal_frames), self.metres
        )
        with tempfile.TemporaryDirectory(prefix="bench_peer_") as folder:
            path = Path(folder) / "skeleton.urdf"
            path.write_text(urdf)
            self.robot = placo.RobotWrapper(str(path), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(False)
        self.solver.add_regularization_task(REGULARIZATION)

        recruited = recruited_columns(sk, bound)
        self.free = [c for c in self.column_joint if c in recruited]
        self.masked = [c for c in self.column_joint if c not in recruited]
        for c in self.masked:
            self.solver.mask_dof(self.column_joint[c])
        self.q_free = np.array(
            [self.robot.get_joint_offset(self.column_joint[c]) for c in self.free]
        )

        original_pose = forward_kinematics(sk, clip.channels)
        self.feet, self.foot_targets = [], []  # foot targets: (F, 3) metres each
        self.goals = []
        for c in bound.constraints:
            link = sk.names[c.effector]
            if not c.goals:  # hold the original trajectory: a hard task, moving every frame
                task = self.solver.add_position_task(link, np.zeros(3))
                task.configure(c.name, "hard", 1.0)
                self.feet.append(task)
                self.foot_targets.append(original_pose.p_world[:, c.effector] * self.metres)
                continue
            goal = c.goals[0]
            target = np.asarray(goal.value, dtype=float) * self.metres
            if goal.frame >= 0:
                task = self.solver.add_relative_position_task(sk.names[goal.frame], link, target)
            else:
                task = self.solver.add_position_task(link, target)
            task.configure(c.name, "soft", ELBOW_WEIGHT if c.priority == 2 else WRIST_WEIGHT)
            self.goals.append(task)

        # Posture in DefMove's metric: radians for rotations, translation_scale x size for the
        # root's position channels.
        self.original_q = self._to_placo(clip.channels)  # (F, C) radians / metres
        size_m = figure_size(sk) * self.metres
        defaults = SolverSettings()  # DefMove's halting thresholds, in metres
        self.tolerance_m = defaults.tolerance * size_m
        self.variation_m = defaults.variation_tolerance * size_m
        is_rotation = sk.channel_is_rotation
        self.rot_cols = [c for c in self.free if is_rotation[c]]
        self.trans_cols = [c for c in self.free if not is_rotation[c]]
        self.tasks = self.feet + self.goals  # the feet first
        self.posture_rot = self.solver.add_joints_task()
        self.posture_rot.configure("posture, rotations", "soft", POSTURE_WEIGHT)
        self.posture_trans = self.solver.add_joints_task()
        trans_weight = POSTURE_WEIGHT / (TRANSLATION_SCALE * size_m) ** 2
        self.posture_trans.configure("posture, root translation", "soft", trans_weight)

    def _to_placo(self, channels: np.ndarray) -> np.ndarray:
        """(F, C) degrees / clip units -> (F, C) radians / metres."""
        rot = self.clip.skeleton.channel_is_rotation
        return np.where(rot, np.radians(channels), channels * self.metres)

    def _from_placo(self, values: np.ndarray, columns: list[int]) -> np.ndarray:
        rot = self.clip.skeleton.channel_is_rotation[columns]
        return np.where(rot, np.degrees(values), values / self.metres)

    def solve(self, frames: np.ndarray, iterations: int) -> PlacoRun:
        """Solve `frames` in order, each warm-started from the previous one's solution with
        `iterations` solve() calls; the first from its original pose. `iterations` CONVERGED:
        on each frame until every hard foot's error (before the call's step) is within
        `self.tolerance_m` and no task's error changed by more than `self.variation_m` since
        the call before, at most CONVERGED_MAX_ITERATIONS calls."""
        robot, solver = self.robot, self.solver
        names = self.column_joint
        out = np.array(self.clip.channels, copy=True)
        for c, name in names.items():
            robot.set_joint(name, float(self.original_q[frames[0], c]))
        solver_seconds = 0.0
        calls = 0
        tol, vtol = self.tolerance_m, self.variation_m
        t_start, cpu_start = time.perf_counter(), time.process_time()
        for i, f in enumerate(frames):
            q = self.original_q[f]
            for task, target in zip(self.feet, self.foot_targets, strict=True):
                task.target_world = target[f]
            self.posture_rot.set_joints({names[c]: float(q[c]) for c in self.rot_cols})
            self.posture_trans.set_joints({names[c]: float(q[c]) for c in self.trans_cols})
            for c in self.masked:
                robot.set_joint(names[c], float(q[c]))
            t = time.perf_counter()
            if iterations == CONVERGED:
                before = [np.inf] * len(self.tasks)
                for _ in range(CONVERGED_MAX_ITERATIONS):
                    robot.update_kinematics()
                    solver.solve(True)
                    calls += 1
                    now = [task.error_norm() for task in self.tasks]
                    met = all(e <= tol for e in now[: len(self.feet)])
                    if met and all(abs(a - b) <= vtol for a, b in zip(now, before, strict=True)):
                        break
                    before = now
            else:
                for _ in range(FIRST_FRAME_ITERATIONS if i == 0 else iterations):
                    robot.update_kinematics()
                    solver.solve(True)
                    calls += 1
            solver_seconds += time.perf_counter() - t
            out[f, self.free] = self._from_placo(robot.state.q[self.q_free], self.free)
        seconds, cpu = time.perf_counter() - t_start, time.process_time() - cpu_start
        return PlacoRun(out, seconds, cpu, solver_seconds, calls)


def check_reference_shape(bound: BoundSet) -> None:
    """PlacoEdit translates sets shaped like the reference set only: constraints without goals
    hold their trajectory, the others have one position goal at priority 2 or 3 (PlaCo holds it
    on every frame: its timing is not read)."""
    for c in bound.constraints:
        if len(c.goals) > 1 or (c.goals and c.goals[0].kind != "position"):
            raise ValueError(f"{c.name}: bench_peer handles one position goal per constraint")
        if c.goals and c.priority not in (2, 3):
            raise ValueError(f"{c.name}: bench_peer weights priorities 2 and 3 only")


def reference_errors(clip: Clip, bound: BoundSet, channels: np.ndarray) -> np.ndarray:
    """(F, K) distance of each effector from its goal in clip units, computed from `channels`
    (F, C) alone, the same way for both solvers: a held effector from its original world
    trajectory, a goal effector from its target in the goal's frame."""
    sk = clip.skeleton
    original = forward_kinematics(sk, clip.channels)
    edited = forward_kinematics(sk, channels)
    errors = []
    for c in bound.constraints:
        p = edited.p_world[:, c.effector]
        if c.goals:
            goal = c.goals[0]
            local = to_joint_frame(edited, goal.frame, p) if goal.frame >= 0 else p
            errors.append(np.linalg.norm(local - goal.value, axis=1))
        else:
            errors.append(np.linalg.norm(p - original.p_world[:, c.effector], axis=1))
    return np.stack(errors, axis=1)


def quality(clip: Clip, bound: BoundSet, channels: np.ndarray) -> dict:
    """Errors per level (median, max over frames; the levels' constraints combined as in
    bench_solver) and the RMS change of the recruited rotation channels (degrees,
    median over frames: how much of the motion each solver keeps)."""
    e = reference_errors(clip, bound, channels)
    levels = {}
    for p in sorted({c.priority for c in bound.constraints}):
        ks = [k for k, c in enumerate(bound.constraints) if c.priority == p]
        lv = np.linalg.norm(e[:, ks], axis=1)
        levels[p] = (float(np.median(lv)), float(lv.max()))
    sk = clip.skeleton
    rot = [c for c in sorted(recruited_columns(sk, bound)) if sk.channel_is_rotation[c]]
    change = np.sqrt(np.mean((channels[:, rot] - clip.channels[:, rot]) ** 2, axis=1))
    return {"levels": levels, "angle_change_deg": float(np.median(change))}


def warm_up_defmove(clip: Clip, bound: BoundSet) -> None:
    """Compile or load the solver's kernels before anything is timed."""
    try:
        from solver.ik.kernels import warm_up  # the compiled core; absent before it lands
    except ImportError:
        pass
    else:
        warm_up()
    edit_clip(clip, bound, frames=range(min(8, clip.n_frames)), threads=1)


def _ms(seconds: list[float], n_frames: int) -> float:
    return 1e3 * float(np.median(seconds)) / n_frames


def measure(
    path: str, runs: int, frames: int, iterations: tuple[int, ...], threads: int | None
) -> None:
    """Solve the reference set on the clip at `path` with both solvers, alternating, `runs`
    times each; print the figures."""
    clip = read_bvh(path)
    if frames:
        clip = clip.with_channels(clip.channels[:frames])
    bound = bind_constraint_set(constraint_set_from_dict(reference_set(clip)), clip)
    all_frames = np.arange(clip.n_frames)
    n = clip.n_frames

    warm_up_defmove(clip, bound)
    importlib.import_module("placo")
    t = time.perf_counter()
    placo_edit = PlacoEdit(clip, bound)  # once per clip, outside the timed runs
    setup_s = time.perf_counter() - t
    placo_edit.solve(all_frames[: min(8, n)], 1)  # first-call costs out of the timing

    # Alternate the solvers within each run so that a change of the machine's load hits all.
    wall: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}
    inside: dict[int, list[float]] = {k: [] for k in iterations}
    calls: dict[int, int] = {}
    channels: dict[str, np.ndarray] = {}
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        result = edit_clip(clip, bound, threads=threads)
        wall.setdefault("DefMove", []).append(time.perf_counter() - t)
        cpu.setdefault("DefMove", []).append(time.process_time() - c)
        channels["DefMove"] = result.clip.channels
        for k in iterations:
            run = placo_edit.solve(all_frames, k)
            wall.setdefault(budget_name(k), []).append(run.seconds)
            cpu.setdefault(budget_name(k), []).append(run.cpu_seconds)
            inside[k].append(run.solver_seconds)
            calls[k] = run.calls
            channels[budget_name(k)] = run.channels

    n_threads = default_threads() if threads is None else threads
    print(f"{Path(path).name} ({clip_units(clip).name}): {n} frames, {runs} runs, alternating")
    d_ms = _ms(wall["DefMove"], n)
    print(
        f"  DefMove edit_clip, {n_threads} thread(s): {d_ms:.3f} ms per frame wall, "
        f"{_ms(cpu['DefMove'], n):.3f} ms CPU (runs {_rounded(wall['DefMove'])} s)"
    )
    version = importlib.metadata.version("placo")
    print(
        f"  PlaCo set-up (URDF, robot, tasks, foot targets), once, not timed below: {setup_s:.3f} s"
    )
    for k in iterations:
        name = budget_name(k)
        p_ms = _ms(wall[name], n)
        if k == CONVERGED:
            budget = (
                f"solve() until converged by DefMove's rule (feet within and errors steady to "
                f"{placo_edit.tolerance_m:.2g} m), {calls[k] / n:.1f} per frame on average"
            )
        else:
            budget = f"{k} solve() per frame (first frame {FIRST_FRAME_ITERATIONS})"
        print(
            f"  PlaCo {version}, 1 thread, {budget}: {p_ms:.3f} ms per frame wall, "
            f"{_ms(cpu[name], n):.3f} ms CPU, {_ms(inside[k], n):.3f} inside "
            f"update_kinematics + solve (runs {_rounded(wall[name])} s)"
        )
        print(f"    DefMove's speed / {name}'s (wall time ratio): {p_ms / d_ms:.2f}x")
    print(
        "  errors per level (clip units, median / max over frames); RMS change of the "
        "recruited rotation channels from the original (median over frames):"
    )
    for name, edited in channels.items():
        q = quality(clip, bound, edited)
        levels = ", ".join(f"L{p} {med:.2g} / {mx:.2g}" for p, (med, mx) in q["levels"].items())
        print(f"    {name:12s} {levels}; {q['angle_change_deg']:.2f} deg")


def budget_name(iterations: int) -> str:
    """How the figures name a PlaCo budget: `PlaCo xK`, or `PlaCo to tol` (CONVERGED)."""
    return "PlaCo to tol" if iterations == CONVERGED else f"PlaCo x{iterations}"


def _rounded(seconds: list[float]) -> list[float]:
    return [round(s, 3) for s in seconds]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clips", nargs="*", default=[str(c) for c in DEFAULT_CLIPS])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=0, help="use only the first N frames (0: all)")
    ap.add_argument(
        "--placo-iterations",
        default=",".join(str(k) for k in DEFAULT_PLACO_ITERATIONS),
        help="PlaCo solve() calls per frame after the first, comma-separated list; 0: until "
        "the held feet reach DefMove's tolerance",
    )
    ap.add_argument("--threads", type=int, default=None, help="DefMove's threads (default: auto)")
    args = ap.parse_args()
    if importlib.util.find_spec("placo") is None:
        print(INSTALL_HINT, file=sys.stderr)
        return 2
    for path in args.clips:
        iterations = tuple(int(k) for k in args.placo_iterations.split(","))
        measure(path, args.runs, args.frames, iterations, args.threads)
    return 0


if __name__ == "__main__":
    sys.exit(main())
