"""glTF 2.0 export of a clip: `.glb` (binary) or `.gltf` (JSON, its buffer embedded as a data URI).

What the file holds (docs/gltf.md):

- one node per BVH joint, named as the joint, in the BVH hierarchy, under one extra node (the
  armature: named after the clip, identity transform) that is the scene's only root and a
  common root for clips of several ROOTs;
- a `skin` whose joints are every joint node, with inverse bind matrices of the rest pose
  (OFFSETs, no rotation): Blender's importer, three.js and Godot build their armature from the
  skins, a mesh is not needed (docs/gltf.md says how this was checked);
- one animation, one key per frame at the clip's own times (frame i at i * frame time),
  `LINEAR`: each joint's rotation (its BVH Euler channels in their own order through
  `solver.kinematics.local_rotations`, as quaternions) and the translation of every joint with
  position channels (the root's; Bandai-Namco's other joints too), the OFFSET filling the
  components a joint has no channel for.

Lengths are metres and +Y is up, as glTF requires: the clip's unit and signed up axis
(`solver.files.units.clip_units`, detected or given) are converted by a rotation C taking the
clip's up axis to +Y (Z-up: (x, y, z) -> (x, z, -y)) and the unit's factor s. Every joint frame
is turned the same way, so local rotations become C R C^T and local translations s C t: world
positions are exactly s C times the clip's. Floats are 32-bit, as glTF stores them.

Writes are atomic (`solver.files.atomic`): a failed export leaves no partial file.
"""

from __future__ import annotations

import base64
import os
from pathlib import Path

import numpy as np

from solver.clip import Clip
from solver.files.atomic import atomic_write_bytes
from solver.files.units import ClipUnits, check_axis, clip_units
from solver.kinematics import local_rotations, local_translations
from solver.rotations import matrix_to_quat_xyzw
from solver.unused_name import unused_name

GLTF_SUFFIXES = (".glb", ".gltf")
GENERATOR = "DefMove glTF export"
_FLOAT = 5126  # GL_FLOAT, the component type of every accessor written here

# The rotation taking each signed up axis to glTF's +Y (rows: glTF axes in clip coordinates).
# Each is a proper rotation (a quarter or half turn), never a mirror: handedness is kept.
UP_TO_Y: dict[str, np.ndarray] = {
    "y": np.eye(3),
    "-y": np.diag([1.0, -1.0, -1.0]),  # half turn about X
    "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # -90 deg about X: (x, z, -y)
    "-z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # +90 deg about X: (x, -z, y)
    "x": np.array([[0, -1.0, 0], [1, 0, 0], [0, 0, 1]]),  # +90 deg about Z: (-y, x, z)
    "-x": np.array([[0, 1.0, 0], [-1, 0, 0], [0, 0, 1]]),  # -90 deg about Z: (y, -x, z)
}


def axes_to_gltf(up: str) -> np.ndarray:
    """(3, 3) rotation from clip coordinates whose up axis is `up` to glTF's (+Y up)."""
    return UP_TO_Y[check_axis(up)]


def gltf_document(clip: Clip, units: ClipUnits | None = None, name: str | None = None):
    """The clip as a `pygltflib.GLTF2` whose one buffer is its binary blob (no URI yet).

    `units`: the clip's unit and up axis (default: detected, `clip_units`); `name` names the
    armature node, the skin and the animation (default: the source file's stem, or "clip").
    """
    import pygltflib as g

    if units is None:
        units = clip_units(clip)
    skel = clip.skeleton
    if not np.isfinite(clip.channels).all():
        f, c = np.argwhere(~np.isfinite(clip.channels))[0]
        value = clip.channels[f, c]
        raise ValueError(f"channel value {value} (frame {f}, column {c}) is not finite")
    C = axes_to_gltf(units.up)
    s = float(units.metres_per_unit)
    J = skel.n_joints
    blob = _Blob()

    # Nodes: the joints first (node j is joint j), then the armature node above the roots.
    children: list[list[int]] = [[] for _ in range(J)]
    for j, p in enumerate(skel.parents):
        if p >= 0:
            children[p].append(j)
    # (J, 3) metres, glTF axes, as the file's 32-bit floats hold them (the inverse bind
    # matrices below invert exactly the rest pose a reader composes).
    rest_t = (s * skel.offsets @ C.T).astype(np.float32).astype(float)
    nodes = [
        g.Node(
            name=skel.names[j],
            children=children[j] or [],
            translation=_floats(rest_t[j]) if np.any(rest_t[j]) else None,
        )
        for j in range(J)
    ]
    arma_name = unused_name(name or _default_name(clip), set(skel.names), ".", 1)
    arma = len(nodes)
    nodes.append(g.Node(name=arma_name, children=list(skel.roots)))

    # The bind pose is the rest pose: world transforms are translations, the armature's identity.
    rest_world = np.zeros((J, 3))
    for j, p in enumerate(skel.parents):
        rest_world[j] = rest_t[j] + (rest_world[p] if p >= 0 else 0.0)
    ibm = np.broadcast_to(np.eye(4), (J, 4, 4)).copy()
    ibm[:, :3, 3] = -rest_world
    # Column-major, as glTF stores matrices.
    skin_acc = blob.accessor(ibm.transpose(0, 2, 1).reshape(J, 16), "MAT4")
    skins = [
        g.Skin(name=arma_name, joints=list(range(J)), inverseBindMatrices=skin_acc, skeleton=arma)
    ]

    animations = []
    if clip.n_frames:
        animations.append(_animation(g, clip, C, s, blob, arma_name))

    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator=GENERATOR),
        scene=0,
        scenes=[g.Scene(name=arma_name, nodes=[arma])],
        nodes=nodes,
        skins=skins,
        animations=animations,
    )
    doc.extras = {
        "defmove": {
            "source_units": units.name,
            "source_up": units.up,
            "frames": clip.n_frames,
            "frame_time": clip.frame_time,
        }
    }
    data = blob.data()
    doc.accessors = blob.accessors
    doc.bufferViews = blob.views
    doc.buffers = [g.Buffer(byteLength=len(data))]
    doc.set_binary_blob(data)
    return doc


def _animation(g, clip: Clip, C: np.ndarray, s: float, blob: _Blob, name: str):
    skel = clip.skeleton
    times = clip.times.astype(np.float32)
    time_acc = blob.accessor(times[:, None], "SCALAR", with_bounds=True)
    # Local rotations in glTF axes: C R C^T (every joint frame turned by C).
    R = C @ local_rotations(skel, clip.channels) @ C.T  # (F, J, 3, 3)
    quats = _continuous(matrix_to_quat_xyzw(R))  # (F, J, 4)
    trans = s * local_translations(skel, clip.channels) @ C.T  # (F, J, 3)
    moved = np.any(skel.position_columns >= 0, axis=1)
    samplers, channels = [], []

    def add(joint: int, path: str, values: np.ndarray, kind: str) -> None:
        out = blob.accessor(values, kind)
        samplers.append(g.AnimationSampler(input=time_acc, output=out, interpolation="LINEAR"))
        target = g.AnimationChannelTarget(node=joint, path=path)
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=target))

    for j in range(skel.n_joints):
        if skel.rotation_order[j]:
            add(j, "rotation", _unit_f32(quats[:, j]), "VEC4")
        if moved[j]:
            add(j, "translation", trans[:, j].astype(np.float32), "VEC3")
    return g.Animation(name=name, samplers=samplers, channels=channels)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (F, J, 4) with each frame's sign chosen nearest the previous frame's (q and
    -q are the same rotation; a sign flip between keys would interpolate the long way)."""
    q = np.array(q, dtype=float)
    if len(q) > 1:
        flip = np.sum(q[1:] * q[:-1], axis=-1) < 0  # (F - 1, J)
        sign = np.where(np.cumsum(flip, axis=0) % 2 == 1, -1.0, 1.0)
        q[1:] *= sign[..., None]
    return q


def _unit_f32(q: np.ndarray) -> np.ndarray:
    """Unit quaternions as float32, normalised again after the rounding."""
    q32 = q.astype(np.float32)
    norm = np.linalg.norm(q32.astype(np.float64), axis=-1, keepdims=True)
    return (q32 / norm).astype(np.float32)


class _Blob:
    """The one binary buffer: every accessor gets its own buffer view, 4-byte aligned."""

    def __init__(self) -> None:
        import pygltflib as g

        self._g = g
        self._parts: list[bytes] = []
        self._size = 0
        self.accessors: list = []
        self.views: list = []

    def accessor(self, values: np.ndarray, kind: str, with_bounds: bool = False) -> int:
        """Store `values` (count, components) float32; return the new accessor's index."""
        g = self._g
        values = np.ascontiguousarray(values, dtype="<f4")
        raw = values.tobytes()
        self.views.append(g.BufferView(buffer=0, byteOffset=self._size, byteLength=len(raw)))
        self._parts.append(raw)
        self._size += len(raw)
        pad = -self._size % 4
        if pad:
            self._parts.append(b"\0" * pad)
            self._size += pad
        acc = g.Accessor(
            bufferView=len(self.views) - 1,
            componentType=_FLOAT,
            count=int(values.shape[0]),
            type=kind,
        )
        if with_bounds:
            acc.min = [float(x) for x in values.min(axis=0)]
            acc.max = [float(x) for x in values.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self._parts)


def _floats(v: np.ndarray) -> list[float]:
    # The float32 value glTF readers will see, written as the shortest text for it.
    return [float(np.float32(x)) for x in v]


def _default_name(clip: Clip) -> str:
    return Path(clip.source).stem if clip.source else "clip"


# --------------------------------------------------------------------------- bytes and files
def format_glb(clip: Clip, units: ClipUnits | None = None, name: str | None = None) -> bytes:
    """The `.glb` bytes of `clip` (see the module docstring)."""
    return b"".join(gltf_document(clip, units, name).save_to_bytes())


def format_gltf(clip: Clip, units: ClipUnits | None = None, name: str | None = None) -> bytes:
    """The `.gltf` (JSON, UTF-8) bytes of `clip`, its buffer embedded as a base64 data URI: one
    self-contained file, written in one atomic step."""
    doc = gltf_document(clip, units, name)
    data = doc.binary_blob()
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
    doc.destroy_binary_blob()
    return (doc.gltf_to_json(indent=None, separators=(",", ":")) + "\n").encode("utf-8")


def format_gltf_file(
    clip: Clip, path: str | os.PathLike[str], units: ClipUnits | None = None
) -> bytes:
    """The bytes of `path`'s format (".glb" or ".gltf", by its suffix), named after its stem."""
    suffix = Path(path).suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise ValueError(f"not a glTF file name: {os.fspath(path)!r} (.glb or .gltf)")
    fmt = format_glb if suffix == ".glb" else format_gltf
    return fmt(clip, units, name=Path(path).stem or None)


def write_gltf(clip: Clip, path: str | os.PathLike[str], units: ClipUnits | None = None) -> None:
    """Write `clip` to `path` (".glb" or ".gltf") atomically."""
    atomic_write_bytes(path, format_gltf_file(clip, path, units))
