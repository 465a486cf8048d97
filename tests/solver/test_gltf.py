"""glTF 2.0 export: the Khronos validator's verdict, joint positions recomputed from the file by
this test's own node-transform code against the project's FK, and the command line's `convert`,
`apply -o OUT.glb` and `batch --format` (docs/gltf.md, ../shared/specs/cli.md)."""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from solver.clip import Clip
from solver.files.bvh import read_bvh
from solver.files.gltf import format_glb, format_gltf, write_gltf
from solver.files.units import UNIT_METRES, clip_units
from solver.kinematics import forward_kinematics
from solver.skeleton import Joint, Skeleton
from tests.conftest import SHARED_BVH, shared_bvh_files, write_set_document
from tests.solver.test_cli import defmove

REPO = Path(__file__).resolve().parents[2]
VALIDATE = REPO / "scripts" / "validate-gltf.js"
VALIDATOR_PACKAGE = REPO / ".tools" / "node_modules" / "gltf-validator" / "package.json"
TOLERANCE_M = 1e-5


# --------------------------------------------------------------------- reading the file back
def load(path: Path) -> tuple[pygltflib.GLTF2, bytes]:
    """The document and its one buffer's bytes, for a .glb or a .gltf with a data URI."""
    raw = path.read_bytes()
    if path.suffix == ".glb":
        doc = pygltflib.GLTF2.load_from_bytes(raw)
        return doc, doc.binary_blob()
    doc = pygltflib.GLTF2.from_json(raw.decode("utf-8"))
    uri = doc.buffers[0].uri
    assert uri.startswith("data:application/octet-stream;base64,"), uri[:60]
    return doc, base64.b64decode(uri.split(",", 1)[1])


_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def accessor(doc: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    """(count, width) float64 values of a float accessor, read straight from the buffer."""
    acc = doc.accessors[index]
    assert acc.componentType == pygltflib.FLOAT
    view = doc.bufferViews[acc.bufferView]
    width = _WIDTH[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    stride = view.byteStride or 4 * width
    assert stride == 4 * width
    a = np.frombuffer(blob, dtype="<f4", count=acc.count * width, offset=start)
    return a.reshape(acc.count, width).astype(float)


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) x, y, z, w quaternions -> (..., 3, 3) rotation matrices (normalised first)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (N, 4) quaternions by (N,) fractions (shorter arc)."""
    dot = np.sum(a * b, axis=-1)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-8
    sin = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1 - u, np.sin((1 - u) * theta) / sin)
    wb = np.where(small, u, np.sin(u * theta) / sin)
    return wa[:, None] * a + wb[:, None] * b


def sample(times: np.ndarray, keys: np.ndarray, values: np.ndarray, rotation: bool) -> np.ndarray:
    """A LINEAR sampler evaluated at `times` (glTF: clamped outside the keys)."""
    i = np.clip(np.searchsorted(keys, times, side="right") - 1, 0, len(keys) - 1)
    k = np.minimum(i + 1, len(keys) - 1)
    span = keys[k] - keys[i]
    u = np.where(span > 0, (times - keys[i]) / np.where(span > 0, span, 1.0), 0.0)
    u = np.clip(u, 0.0, 1.0)
    if rotation:
        return slerp(values[i], values[k], u)
    return values[i] + u[:, None] * (values[k] - values[i])


def world_positions(path: Path) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """{node name: (K, 3) world position} at each of the animation's K key times, by composing
    every node's translation, rotation and scale (animated or static) down the scene's tree."""
    doc, blob = load(path)
    (anim,) = doc.animations
    inputs = {s.input for s in anim.samplers}
    assert len(inputs) == 1
    keys = accessor(doc, blob, inputs.pop())[:, 0]
    K = len(keys)
    local = {}
    for n, node in enumerate(doc.nodes):
        assert node.matrix is None
        t = np.broadcast_to(np.array(node.translation or [0.0, 0.0, 0.0]), (K, 3))
        r = np.broadcast_to(np.array(node.rotation or [0.0, 0.0, 0.0, 1.0]), (K, 4))
        s = np.broadcast_to(np.array(node.scale or [1.0, 1.0, 1.0]), (K, 3))
        local[n] = {"translation": t, "rotation": r, "scale": s}
    for channel in anim.channels:
        sampler = anim.samplers[channel.sampler]
        assert sampler.interpolation == "LINEAR"
        values = accessor(doc, blob, sampler.output)
        path_ = channel.target.path
        local[channel.target.node][path_] = sample(keys, keys, values, path_ == "rotation")
    positions: dict[str, np.ndarray] = {}

    def visit(n: int, parent: np.ndarray) -> None:
        L = np.zeros((K, 4, 4))
        L[:, :3, :3] = quat_matrix(local[n]["rotation"]) * local[n]["scale"][:, None, :]
        L[:, :3, 3] = local[n]["translation"]
        L[:, 3, 3] = 1.0
        world = parent @ L
        positions[doc.nodes[n].name] = world[:, :3, 3]
        for c in doc.nodes[n].children or []:
            visit(c, world)

    for root in doc.scenes[doc.scene].nodes:
        visit(root, np.broadcast_to(np.eye(4), (K, 4, 4)))
    return positions, keys


# The clip axes -> glTF axes this test expects: Y up stays, Z up turns upright (x, z, -y).
EXPECTED_AXES = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
}


# --------------------------------------------------------------------- the validator
def node_and_validator() -> str:
    """The node executable, when node and the validator package are there; else fail under CI
    and skip locally, saying why."""
    node = shutil.which("node")
    missing = []
    if node is None:
        missing.append("node is not on PATH")
    if not VALIDATOR_PACKAGE.is_file():
        missing.append(f"the npm package gltf-validator is not in {VALIDATOR_PACKAGE.parents[1]}")
    if missing:
        reason = "; ".join(missing) + " (scripts/setup installs them)"
        if os.environ.get("CI"):
            pytest.fail(f"the glTF validator is required under CI: {reason}")
        pytest.skip(reason)
    return node


def test_the_khronos_validator_finds_no_error_and_no_warning_in_any_shared_clip(tmp_path):
    node = node_and_validator()
    files = []
    for clip_path in shared_bvh_files():
        clip = read_bvh(clip_path)
        for suffix in (".glb", ".gltf"):
            out = tmp_path / f"{clip_path.stem}{suffix}"
            write_gltf(clip, out)
            files.append(out)
    run = subprocess.run(
        [node, VALIDATE, *map(str, files)], capture_output=True, text=True, check=False
    )
    assert run.returncode in (0, 1), run.stderr
    report = json.loads(run.stdout)
    assert set(report["files"]) == {str(f) for f in files}
    bad = {
        Path(f).name: [(m["code"], m.get("pointer"), m["message"]) for m in r["messages"]]
        for f, r in report["files"].items()
        if r["numErrors"] or r["numWarnings"]
    }
    assert bad == {}, json.dumps(bad, indent=1)[:4000]
    assert run.returncode == 0


def test_the_validator_script_reports_a_broken_file(tmp_path):
    node = node_and_validator()
    broken = tmp_path / "broken.gltf"
    text = format_gltf(read_bvh(SHARED_BVH / "simple_2joints.bvh")).decode()
    doc = json.loads(text)
    doc["animations"][0]["samplers"][0]["interpolation"] = "LINEAR"
    doc["animations"][0]["channels"][0]["target"]["node"] = 99  # no such node
    broken.write_text(json.dumps(doc))
    run = subprocess.run([node, VALIDATE, str(broken)], capture_output=True, text=True)
    assert run.returncode == 1
    assert json.loads(run.stdout)["files"][str(broken)]["numErrors"] >= 1


# --------------------------------------------------------------------- positions against FK
FK_CLIPS = [
    "cmu_05_11_dance_pirouette.bvh",  # cm, Y up, ZYX root and ZXY joints
    "fair1_jumping_zup.bvh",  # Z up, mixed XYZ / YXZ
    "cmu_131_03_hop_meters.bvh",  # metres, mixed ZYX / ZXY
    "bandai_walk_normal_001.bvh",  # cm, position channels on every joint
    "pymo_av_8walk_xyz.bvh",  # a root OFFSET far from the origin, XYZ
    "mixamo_style_fingers_freebvh.bvh",  # 55 joints, names with colons
    "pybvh_test2_yxz_crlf.bvh",  # YXZ
]


CASES = [(p.name, ".glb") for p in shared_bvh_files()] + [(n, ".gltf") for n in FK_CLIPS]


@pytest.mark.parametrize(("name", "suffix"), CASES)
def test_joint_world_positions_from_the_file_match_the_projects_fk(tmp_path, name, suffix):
    clip = read_bvh(SHARED_BVH / name)
    units = clip_units(clip)
    assert units.up in EXPECTED_AXES, units  # the shared clips are Y up or Z up
    out = tmp_path / f"clip{suffix}"
    write_gltf(clip, out, units)
    positions, keys = world_positions(out)
    # One key per frame at the clip's own times (float32 in the file).
    assert len(keys) == clip.n_frames
    np.testing.assert_allclose(keys, clip.times, rtol=0, atol=1e-6 * max(1.0, clip.duration))
    expected = (
        forward_kinematics(clip.skeleton, clip.channels).p_world
        * UNIT_METRES[units.name]
        @ EXPECTED_AXES[units.up].T
    )
    worst = 0.0
    for j, joint in enumerate(clip.skeleton.names):
        worst = max(worst, float(np.abs(positions[joint] - expected[:, j]).max()))
    assert worst <= TOLERANCE_M, f"{name}: {worst:.3g} m"


def test_a_z_up_clip_stands_upright_in_metres():
    clip = read_bvh(SHARED_BVH / "fair1_jumping_zup.bvh")
    units = clip_units(clip)
    assert units.up == "z"
    positions, _ = world_positions_of(clip, units)
    head, feet = positions["Head"], (positions["LeftFoot"] + positions["RightFoot"]) / 2
    rise = (head - feet)[0]
    assert rise[1] > 0.8 * np.linalg.norm(rise)  # up is +Y
    assert 0.3 < rise[1] < 2.5  # a human's feet-to-head height, metres


def world_positions_of(clip, units, suffix=".glb"):
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / f"clip{suffix}"
        write_gltf(clip, out, units)
        return world_positions(out)


@pytest.mark.parametrize("up", ["x", "-x", "y", "-y", "z", "-z"])
def test_every_signed_up_axis_given_becomes_plus_y(up):
    clip = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh")
    units = clip_units(clip, override_units="cm", override_up=up)
    positions, _ = world_positions_of(clip, units)
    p = forward_kinematics(clip.skeleton, clip.channels).p_world * 0.01
    axis, sign = "xyz".index(up[-1]), (-1.0 if up.startswith("-") else 1.0)
    for j, name in enumerate(clip.skeleton.names):
        np.testing.assert_allclose(positions[name][:, 1], sign * p[:, j, axis], atol=1e-6)
        # lengths are kept: a rotation, no mirror or scale besides the unit
        np.testing.assert_allclose(
            np.linalg.norm(positions[name], axis=1), np.linalg.norm(p[:, j], axis=1), atol=1e-6
        )


def odd_clip() -> Clip:
    """Two ROOTs (the second named "clip", as the armature would be), a joint turning about one
    axis, one without channels, one with a single position channel; 10 frames."""
    pos, zxy, xyz = (
        ("Xposition", "Yposition", "Zposition"),
        ("Zrotation", "Xrotation", "Yrotation"),
        ("Xrotation", "Yrotation", "Zrotation"),
    )
    skel = Skeleton(
        [
            Joint("A", -1, (0.0, 1.0, 0.0), pos + zxy),
            Joint("B", 0, (0.0, 0.5, 0.0), ("Xrotation",)),
            Joint("C", 1, (0.0, 0.3, 0.0), ()),
            Joint("D", 0, (0.2, 0.0, 0.0), ("Yposition", "Zrotation", "Yrotation")),
            Joint("clip", -1, (1.0, 0.0, 0.0), pos + xyz),
        ]
    )
    rng = np.random.default_rng(12)
    channels = rng.uniform(-170, 170, (10, skel.n_channels))
    for j in range(skel.n_joints):
        for k, c in zip(skel.columns(j), skel.joints[j].channels, strict=True):
            if c.endswith("position"):
                channels[:, k] = rng.uniform(-0.5, 0.5, 10)
    return Clip(skel, channels, 1 / 30)


def test_several_roots_partial_channels_and_a_clashing_name():
    clip = odd_clip()
    units = clip_units(clip, override_units="m", override_up="z")
    positions, keys = world_positions_of(clip, units)
    assert len(keys) == 10
    expected = forward_kinematics(clip.skeleton, clip.channels).p_world @ EXPECTED_AXES["z"].T
    for j, name in enumerate(clip.skeleton.names):
        assert np.abs(positions[name] - expected[:, j]).max() <= TOLERANCE_M, name
    assert "clip.1" in positions  # the armature node, named apart from the joint "clip"


def test_the_validator_accepts_several_roots_and_partial_channels(tmp_path):
    node = node_and_validator()
    out = tmp_path / "clip.glb"
    write_gltf(odd_clip(), out, clip_units(odd_clip(), override_units="m", override_up="z"))
    run = subprocess.run([node, VALIDATE, str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr


# --------------------------------------------------------------------- the file's structure
def test_skin_animation_and_names():
    clip = read_bvh(SHARED_BVH / "geno_lafan1_resolved_bind_fingers.bvh")
    data = format_glb(clip, name="geno")
    doc = pygltflib.GLTF2.load_from_bytes(data)
    blob = doc.binary_blob()
    names = list(clip.skeleton.names)
    (skin,) = doc.skins
    assert [doc.nodes[j].name for j in skin.joints] == names  # every joint, names kept
    assert len({n.name for n in doc.nodes}) == len(doc.nodes)  # unique
    # The hierarchy is the BVH's.
    parent_of = {c: p for p, n in enumerate(doc.nodes) for c in n.children or []}
    for j, p in enumerate(clip.skeleton.parents):
        node = skin.joints[j]
        if p >= 0:
            assert parent_of[node] == skin.joints[p]
        else:
            assert doc.nodes[parent_of[node]].name == "geno"  # the armature node
    # Inverse bind matrices invert the rest pose's world transforms (column-major).
    ibm = accessor(doc, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    rest = np.zeros((len(names), 3))
    for j, node in enumerate(skin.joints):
        p = clip.skeleton.parents[j]
        rest[j] = np.array(doc.nodes[node].translation or [0, 0, 0]) + (rest[p] if p >= 0 else 0)
        assert doc.nodes[node].rotation is None
    np.testing.assert_allclose(ibm[:, :3, 3], -rest, atol=1e-6)
    np.testing.assert_allclose(ibm[:, :3, :3], np.broadcast_to(np.eye(3), ibm[:, :3, :3].shape))
    # One animation: a rotation per joint (each has rotation channels), a translation per joint
    # with position channels (all of Geno's), every sampler LINEAR on the same key times.
    (anim,) = doc.animations
    targets = sorted((c.target.node, c.target.path) for c in anim.channels)
    expected = sorted(
        [(j, "rotation") for j in skin.joints] + [(j, "translation") for j in skin.joints]
    )
    assert targets == expected
    assert {s.interpolation for s in anim.samplers} == {"LINEAR"}
    quats = [
        accessor(doc, blob, s.output)
        for s in anim.samplers
        if doc.accessors[s.output].type == "VEC4"
    ]
    for q in quats:
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)


def test_quaternions_take_the_short_way_between_keys():
    # The dance's shoulders wrap by 358 degrees between frames (SOURCES.md): the same rotation,
    # so consecutive keys must not flip sign (LINEAR would then sweep the long way round).
    clip = read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh")
    doc = pygltflib.GLTF2.load_from_bytes(format_glb(clip))
    blob = doc.binary_blob()
    for s in doc.animations[0].samplers:
        if doc.accessors[s.output].type == "VEC4":
            q = accessor(doc, blob, s.output)
            assert (np.sum(q[1:] * q[:-1], axis=1) >= 0).all()


def test_a_clip_without_frames_or_with_one_frame_is_written():
    clip = read_bvh(SHARED_BVH / "simple_2joints.bvh")
    empty = pygltflib.GLTF2.load_from_bytes(format_glb(clip.with_channels(clip.channels[:0])))
    assert empty.animations == [] and len(empty.skins) == 1
    one = pygltflib.GLTF2.load_from_bytes(format_glb(clip.with_channels(clip.channels[:1])))
    assert one.accessors[one.animations[0].samplers[0].input].count == 1


# --------------------------------------------------------------------- command line
CLIP = SHARED_BVH / "cmu_jumping_jacks_30fps.bvh"


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".bvh", ".GLB"])
def test_convert_writes_the_clip_in_the_format_of_the_extension(tmp_path, suffix):
    out = tmp_path / f"out{suffix}"
    run = defmove("convert", CLIP, "-o", out)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temporary left
    clip = read_bvh(CLIP)
    if suffix == ".bvh":
        back = read_bvh(out)
        assert back.skeleton.names == clip.skeleton.names
        assert back.frame_time == clip.frame_time
        np.testing.assert_array_equal(back.channels, clip.channels)
        return
    same = tmp_path / f"same{suffix.lower()}"
    same.write_bytes(out.read_bytes())
    doc, _ = load(same)
    assert [n.name for n in doc.nodes[: clip.skeleton.n_joints]] == list(clip.skeleton.names)
    if suffix.lower() == ".glb":
        assert same.read_bytes()[:4] == b"glTF"
    else:
        assert json.loads(same.read_text())["asset"]["version"] == "2.0"


def test_convert_takes_the_clip_units_and_up_options(tmp_path):
    clip = read_bvh(CLIP)
    a, b = tmp_path / "a.glb", tmp_path / "b.glb"
    assert defmove("convert", CLIP, "-o", a, "--clip-units", "cm").returncode == 0
    assert defmove("convert", CLIP, "-o", b, "--clip-units", "m", "--up", "-y").returncode == 0
    pa, _ = world_positions(a)
    pb, _ = world_positions(b)
    root = clip.skeleton.names[0]
    # metres instead of centimetres, and upside down: -100 times the positions along Y
    np.testing.assert_allclose(pb[root][:, 1], -100 * pa[root][:, 1], rtol=1e-5, atol=1e-5)


def test_an_unknown_extension_is_refused_with_exit_2_and_nothing_written(tmp_path):
    for name in ("out.fbx", "out"):
        run = defmove("convert", CLIP, "-o", tmp_path / name)
        assert run.returncode == 2, run.stderr
        assert "unknown output format" in run.stderr and ".glb" in run.stderr
        assert "Traceback" not in run.stderr
    cset = write_set_document(tmp_path / "s.json")
    run = defmove("apply", CLIP, cset, "-o", tmp_path / "out.fbx")
    assert run.returncode == 2 and "unknown output format" in run.stderr, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]
    run = defmove("batch", cset, CLIP, "-o", tmp_path / "d", "--format", "fbx")
    assert run.returncode == 2 and "fbx" in run.stderr


def test_apply_and_batch_write_gltf_by_extension_and_format(tmp_path):
    cset = write_set_document(tmp_path / "s.json")  # no constraints: the clip comes out unchanged
    out = tmp_path / "edited.glb"
    run = defmove("apply", CLIP, cset, "-o", out)
    assert run.returncode == 0, run.stderr
    clip = read_bvh(CLIP)
    units = clip_units(clip)
    positions, _ = world_positions(out)
    expected = (
        forward_kinematics(clip.skeleton, clip.channels).p_world
        * units.metres_per_unit
        @ EXPECTED_AXES[units.up].T
    )
    for j, name in enumerate(clip.skeleton.names):
        assert np.abs(positions[name] - expected[:, j]).max() <= TOLERANCE_M
    second = tmp_path / "other.bvh"
    second.write_bytes((SHARED_BVH / "bandai_run_normal_001.bvh").read_bytes())
    for fmt in ("glb", "gltf"):
        folder = tmp_path / fmt
        run = defmove("batch", cset, CLIP, second, "-o", folder, "--format", fmt, "--jobs", "1")
        assert run.returncode == 0, run.stderr
        assert sorted(p.name for p in folder.iterdir()) == [f"{CLIP.stem}.{fmt}", f"other.{fmt}"]
        doc, _ = load(folder / f"other.{fmt}")
        assert doc.nodes[0].name == read_bvh(second).skeleton.names[0]
    run = defmove("batch", cset, CLIP, "-o", tmp_path / "plain", "--jobs", "1")
    assert run.returncode == 0, run.stderr
    assert [p.name for p in (tmp_path / "plain").iterdir()] == [CLIP.name]  # bvh by default


def test_a_failed_export_leaves_no_partial_file_and_keeps_an_existing_one(tmp_path):
    bad = tmp_path / "bad.bvh"
    text = CLIP.read_text().splitlines()
    bad.write_text("\n".join([*text[:-3], "1 2 nan", *text[-2:]]) + "\n")
    existing = tmp_path / "out.glb"
    existing.write_bytes(b"old")
    run = defmove("convert", bad, "-o", existing)
    assert run.returncode == 2, run.stderr
    assert existing.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.bvh", "out.glb"]


def test_an_interrupted_write_leaves_nothing(tmp_path, monkeypatch):
    from solver.files import atomic

    def broken(fd, data):
        os.write(fd, data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", broken)
    out = tmp_path / "out.glb"
    with pytest.raises(OSError):
        write_gltf(read_bvh(CLIP), out)
    assert list(tmp_path.iterdir()) == []
