"""A tiny edit that exercises every kernel call of a real solve (solver.ik.kernels.warm_up)."""

from __future__ import annotations

import numpy as np

from solver.clip import Clip
from solver.sets.model import BoundConstraint, BoundGoal, BoundSet
from solver.skeleton import Joint, Skeleton


def solve_tiny_problem() -> None:
    """A root (6 channels), a 3-channel joint and a 1-channel joint (free rows and channel
    unknowns), one point goal and one limited channel (the clamping loop): whole-clip solve,
    both passes, and a single frame as the editor's drag solves it."""
    from solver.ik.edit import prepare_edit  # solver.ik.edit imports the kernels

    skeleton = Skeleton(
        [
            Joint(
                "root",
                -1,
                (0.0, 0.0, 0.0),
                ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ),
            Joint("upper", 0, (0.0, 1.0, 0.0), ("Zrotation", "Xrotation", "Yrotation")),
            Joint("lower", 1, (0.0, 1.0, 0.0), ("Xrotation",)),
            Joint("tip", 2, (0.0, 1.0, 0.0), ()),
        ]
    )
    channels = np.zeros((4, skeleton.n_channels))
    channels[:, 6] = np.linspace(0.0, 10.0, 4)
    clip = Clip(skeleton, channels, frame_time=0.01)
    always = (0.0, 0.0, clip.duration, clip.duration)
    goal = BoundGoal("offset", np.array([0.1, -0.1, 0.1]), always)
    reach = BoundConstraint("tip", 1, 3, np.zeros(3), (0, 1, 2), np.eye(3), True, (goal,))
    bound = BoundSet(
        (reach,), preserve_joint_angles=True, limits={9: (-30.0, 30.0)}, set_to_clip=1.0
    )
    prepared = prepare_edit(clip, bound)
    prepared.solve(threads=1)
    prepared.solve_frame(1, start=channels[1])
    # The pop gate (solver.ik.pops) measures only where the first pass's edit jerks, which this
    # edit need not do: its kernels on the argument types PreparedEdit._pop_gate passes.
    from solver.ik import pops

    slot_cols, slot_axes = skeleton.rotation_slots
    J, m = skeleton.n_joints, len(channels)
    wo, chain, every = np.zeros((J, m - 1, 3)), np.zeros((J, m - 2)), np.ones(J, dtype=np.bool_)
    frames = np.array(channels)
    pops.original_steps(frames, slot_cols, slot_axes, skeleton.parents, every, wo, chain)
    pops.pop_excess(frames, wo, chain, slot_cols, slot_axes, every, 0.01, np.empty(m - 2))
