"""Writes the synthetic orientation fixtures of tests/solver/test_orientation.py (run it from the
repository: `python tests/data/orientation/make_fixtures.py`). Small clips of a 1.75 m figure
walking in place, built from world-space joint positions:

- `bone_local_rest_yup.bvh`: Mixamo-like names, Y-up, cm; every rest OFFSET in the bone's own
  axes (each bone along its local +X, as Rokoko / Mixamo presets and Bandai-Namco joint orients
  have it), the rotation channels carrying the orients: the rest pose is a line along X.
- `zup_60_joints.bvh`: 60 joints (Mixamo-like names with fingers), cm, a rest pose standing
  along Y (arms in a T) and a root rotation turning every frame Z-up, as Blender exports with
  "Z up" do: the rest pose alone says Y.
- `root_offset_far_yup.bvh`: Bandai-like names, Y-up, cm; a floor-level `joint_Root`, and a
  `Hips` whose OFFSET holds a position 4 m away that its position channels override.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))

from solver.clip import Clip
from solver.files.bvh import write_bvh
from solver.rotations import matrix_to_euler
from solver.skeleton import Joint, Skeleton

HERE = Path(__file__).resolve().parent
FRAMES, FRAME_TIME = 24, 1 / 30

Point = tuple[float, float, float]
Bone = tuple[str, str | None, Point]  # (name, parent, world rest position)


def chain(parent: str | None, names: tuple[str, ...], points: list[Point]) -> list[Bone]:
    """The joints `names` at `points`, each the child of the one before it, the first `parent`'s
    (a spine, a limb: its parents need not be written out)."""
    out = []
    for name, p in zip(names, points, strict=True):
        out.append((name, parent, p))
        parent = name
    return out


def both_sides(*left_limbs: list[Bone]) -> list[Bone]:
    """Each of `left_limbs` (joints named "Left...", parents on that side or in the middle), then
    its mirror image: "Right" for "Left" in the names and parents, x negated."""
    out = []
    for limb in left_limbs:
        out += limb
        out += [
            (name.replace("Left", "Right"), parent and parent.replace("Left", "Right"), (-x, y, z))
            for name, parent, (x, y, z) in limb
        ]
    return out


# (name, parent, world rest position in cm, Y-up), a standing figure 175 cm tall, arms in a T.
BODY = [
    *chain(
        None,
        ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"),
        [(0, 95, 0), (0, 105, 0), (0, 117, 0), (0, 130, 0), (0, 145, 0), (0, 155, 0)],
    ),
    *both_sides(
        chain(
            "Spine2",
            ("LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"),
            [(5, 140, 0), (18, 140, 0), (46, 140, 0), (72, 140, 0)],
        ),
        chain(
            "Hips",
            ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
            [(9, 90, 0), (9, 50, 0), (9, 9, 0), (9, 2, 12)],
        ),
    ),
]
HEAD_TOP = (0, 175, 2)


FINGERS = [("Thumb", 3, 4), ("Index", 4, 2.5), ("Middle", 4, 0.5), ("Ring", 4, -1.5)]
FINGERS.append(("Pinky", 4, -3))


def fingers() -> list[Bone]:
    """38 finger joints: a thumb of 3 and four fingers of 4 on each hand."""
    left = []
    for f, (name, n, z) in enumerate(FINGERS):
        joints = range(1, n + 1)
        left += chain(
            "LeftHand",
            tuple(f"LeftHand{name}{k}" for k in joints),
            [(72 + 4 + 2.5 * k if f else 72 + 2 + 2 * k, 140 - (1 if f else 2), z) for k in joints],
        )
    return both_sides(left)


def walk(n_joints: int, names: list[str]) -> np.ndarray:
    """(F, J, 3) local rotation angles (degrees, about X Y Z) of an in-place walk."""
    t = np.arange(FRAMES) * FRAME_TIME * 2 * np.pi
    rot = np.zeros((FRAMES, n_joints, 3))
    for j, name in enumerate(names):
        if name.endswith("UpLeg"):
            rot[:, j, 0] = 25 * np.sin(t) * (1 if "Left" in name else -1)
        elif name.endswith("Leg"):
            rot[:, j, 0] = 20 + 20 * np.sin(t)
        elif name.endswith("ForeArm"):
            rot[:, j, 1] = 15 * np.sin(t)
    return rot


def _matrices(angles: np.ndarray) -> np.ndarray:
    from solver.rotations import euler_to_matrix

    return euler_to_matrix(np.radians(angles), "XYZ")


def write_clip(
    path: Path,
    body: list,
    *,
    to_world: np.ndarray,
    bone_local: bool = False,
    far_hips: tuple[float, float, float] | None = None,
    root_turn: np.ndarray | None = None,
) -> None:
    """The figure of `body` walking in place, its world turned by `to_world` (3, 3); with
    `root_turn` (3, 3) the rest pose keeps its axes and the root's rotation turns the motion."""
    names = [b[0] for b in body]
    index = {n: i for i, n in enumerate(names)}
    parents = [-1 if b[1] is None else index[b[1]] for b in body]
    rest = np.array([b[2] for b in body], dtype=float) @ to_world.T
    n = len(body)
    walk_local = _matrices(walk(n, names))  # (F, J, 3, 3), in the world-aligned frames
    # Orient of each joint: world-aligned, or (bone_local) turning local +X onto its bone.
    orient = np.repeat(np.eye(3)[None], n, axis=0)
    if bone_local:
        for j in range(n):
            kids = [k for k in range(n) if parents[k] == j]
            d = (rest[kids[0]] - rest[j]) if kids else (rest[j] - rest[parents[j]])
            orient[j] = _frame_along(d)
    joints, columns = [], []
    for j, (name, _parent, _p) in enumerate(body):
        p = parents[j]
        world_offset = rest[j] - (rest[p] if p >= 0 else 0)
        offset = orient[p].T @ world_offset if p >= 0 else world_offset
        channels = ("Zrotation", "Xrotation", "Yrotation")
        if p < 0 or (far_hips is not None and name == "Hips"):
            channels = ("Xposition", "Yposition", "Zposition", *channels)
        if far_hips is not None and name == "Hips":
            offset = np.asarray(far_hips, dtype=float)
        sites = ()
        if name == "Head":
            site = np.asarray(HEAD_TOP, dtype=float) @ to_world.T - rest[j]
            sites = (tuple(float(v) for v in orient[j].T @ site),)
        # Rounded: a bone-local offset's zero components come out of a matrix product as
        # ±4e-16 noise whose last digit varies with the BLAS kernel, and the files must reproduce.
        offset = np.round(offset, 9) + 0.0  # + 0.0: no "-0"
        sites = tuple(tuple(float(v) for v in np.round(s, 9) + 0.0) for s in sites)
        joints.append(Joint(name, p, tuple(float(v) for v in offset), channels, sites))
        columns.append((p, offset, world_offset))
    rows = []
    for f in range(FRAMES):
        row = []
        # local rotation channel: parent-orient^T * walk (world-aligned) * own orient
        for j, joint in enumerate(joints):
            p = parents[j]
            w = to_world @ walk_local[f, j] @ to_world.T
            local = (orient[p].T if p >= 0 else np.eye(3)) @ w @ orient[j]
            if p < 0 and root_turn is not None:
                local = root_turn @ local
            angles = np.degrees(matrix_to_euler(local, "ZXY"))
            if "Xposition" in joint.channels:
                if p < 0 and far_hips is not None:
                    row += [0.0, 0.0, 0.0]  # the floor-level trajectory joint
                else:
                    pos = rest[j] - (rest[p] if p >= 0 else 0)
                    bob = to_world @ np.array([0.0, 2 * np.sin(4 * np.pi * f / FRAMES), 0.0])
                    if p < 0 and root_turn is not None:
                        pos, bob = root_turn @ pos, root_turn @ bob
                    row += list(pos + bob)
            row += list(angles)
        rows.append(row)
    clip = Clip(Skeleton(joints), np.round(np.array(rows), 4), FRAME_TIME)
    write_bvh(clip, path)


def _frame_along(d: np.ndarray) -> np.ndarray:
    """A rotation whose first column is the unit of `d` (a bone along its local +X)."""
    x = d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y-up world -> Z-up world

BANDAI = {
    "Spine2": "Chest",
    "LeftShoulder": "Shoulder_L",
    "LeftArm": "UpperArm_L",
    "LeftForeArm": "LowerArm_L",
    "LeftHand": "Hand_L",
    "RightShoulder": "Shoulder_R",
    "RightArm": "UpperArm_R",
    "RightForeArm": "LowerArm_R",
    "RightHand": "Hand_R",
    "LeftUpLeg": "UpperLeg_L",
    "LeftLeg": "LowerLeg_L",
    "LeftFoot": "Foot_L",
    "LeftToeBase": "Toes_L",
    "RightUpLeg": "UpperLeg_R",
    "RightLeg": "LowerLeg_R",
    "RightFoot": "Foot_R",
    "RightToeBase": "Toes_R",
}


def bandai_body() -> list:
    keep = [b for b in BODY if b[0] not in ("Spine1",)]
    out = [("joint_Root", None, (0, 0, 0))]
    for name, parent, p in keep:
        parent = "Spine" if parent == "Spine1" else parent
        out.append((BANDAI.get(name, name), BANDAI.get(parent, parent) or "joint_Root", p))
    return out


def main() -> None:
    write_clip(HERE / "bone_local_rest_yup.bvh", BODY, to_world=np.eye(3), bone_local=True)
    write_clip(HERE / "zup_60_joints.bvh", BODY + fingers(), to_world=np.eye(3), root_turn=Y_TO_Z)
    write_clip(
        HERE / "root_offset_far_yup.bvh",
        bandai_body(),
        to_world=np.eye(3),
        far_hips=(0.0, 90.0, 400.0),
    )


if __name__ == "__main__":
    main()
