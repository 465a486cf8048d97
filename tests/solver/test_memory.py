"""The writer's memory: the edited clip's text is formatted a chunk of rows at a time straight
into the atomic file, byte for byte what the whole-text writer wrote, and `defmove apply` peaks
at a small multiple of the clip's channel array (it was 11 times: docs/limits.md)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from solver.clip import Clip
from solver.files import bvh_writer
from solver.files.bvh import format_bvh, read_bvh, write_bvh
from solver.skeleton import Joint, Skeleton

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data" / "bvh"

# sha256 (its first 16 hex digits) of format_bvh's text by the writer before it wrote in chunks
# (commit 516136a), for each shared clip as read, edited (every third frame moved by an
# irrational amount: rows at the source's precision and rows at 6 decimals) and at the shortest
# exact precision.
BEFORE = {
    "bandai2_raise-up-right-hand_normal_001.bvh:as read": "856fb42d0ffdb57a",
    "bandai2_raise-up-right-hand_normal_001.bvh:edited": "d3990a0f459d615c",
    "bandai2_raise-up-right-hand_normal_001.bvh:shortest": "5f73d7d36603d6bf",
    "bandai_dance-short_normal_001.bvh:as read": "5faaef8638a18baa",
    "bandai_dance-short_normal_001.bvh:edited": "ce766e60ebd93756",
    "bandai_dance-short_normal_001.bvh:shortest": "ce766e60ebd93756",
    "bandai_run_normal_001.bvh:as read": "098756b86e202381",
    "bandai_run_normal_001.bvh:edited": "6a311ed3eba11324",
    "bandai_run_normal_001.bvh:shortest": "6a311ed3eba11324",
    "bandai_walk_normal_001.bvh:as read": "a31d161c5bf4204d",
    "bandai_walk_normal_001.bvh:edited": "efda65109e67e4eb",
    "bandai_walk_normal_001.bvh:shortest": "efda65109e67e4eb",
    "cmu_01_01_jump.bvh:as read": "d1318fead9e274a4",
    "cmu_01_01_jump.bvh:edited": "2345e6b55fb783ae",
    "cmu_01_01_jump.bvh:shortest": "c8ee174ec8b6be06",
    "cmu_05_11_dance_pirouette.bvh:as read": "e78eb676553dd41f",
    "cmu_05_11_dance_pirouette.bvh:edited": "bfb06b64c960da78",
    "cmu_05_11_dance_pirouette.bvh:shortest": "bfb06b64c960da78",
    "cmu_131_03_hop_meters.bvh:as read": "7c7a6691f0757fcf",
    "cmu_131_03_hop_meters.bvh:edited": "7cd23ac1384f96ef",
    "cmu_131_03_hop_meters.bvh:shortest": "aa3a01cfbecd3b6a",
    "cmu_jumping_jacks_30fps.bvh:as read": "7e6cf8456d15a7d9",
    "cmu_jumping_jacks_30fps.bvh:edited": "14759a58766c71e2",
    "cmu_jumping_jacks_30fps.bvh:shortest": "263d8219b0262c0f",
    "fair1_jumping_zup.bvh:as read": "12785db64ea01046",
    "fair1_jumping_zup.bvh:edited": "833c1efb5117acb3",
    "fair1_jumping_zup.bvh:shortest": "24a9e4bde60210fb",
    "frame_time_23976fps_2joints.bvh:as read": "440a2e6d7058b3a7",
    "frame_time_23976fps_2joints.bvh:edited": "38d1c113700c0bd1",
    "frame_time_23976fps_2joints.bvh:shortest": "bbad04fb97719613",
    "geno_lafan1_resolved_bind_fingers.bvh:as read": "1d9d74a53df16d1e",
    "geno_lafan1_resolved_bind_fingers.bvh:edited": "f8580b4b360748a8",
    "geno_lafan1_resolved_bind_fingers.bvh:shortest": "f8580b4b360748a8",
    "mixamo_style_fingers_freebvh.bvh:as read": "2c63924aabac2b07",
    "mixamo_style_fingers_freebvh.bvh:edited": "7800f8398d8f1c4e",
    "mixamo_style_fingers_freebvh.bvh:shortest": "07d289aaf00b6bf4",
    "mocapbank_19joints_crlf.bvh:as read": "002267b9c4b72169",
    "mocapbank_19joints_crlf.bvh:edited": "4e289f914ee673b8",
    "mocapbank_19joints_crlf.bvh:shortest": "c1b6ef795cb03f36",
    "pfnn_hierarchy_meters_crlf.bvh:as read": "c6a025559fc06579",
    "pfnn_hierarchy_meters_crlf.bvh:edited": "af08429eecebc155",
    "pfnn_hierarchy_meters_crlf.bvh:shortest": "39c73c1fc774d3a4",
    "pybvh_test2_yxz_crlf.bvh:as read": "e1216e5fa116b84c",
    "pybvh_test2_yxz_crlf.bvh:edited": "d82c89e7354ce4cf",
    "pybvh_test2_yxz_crlf.bvh:shortest": "c5206d61a34f5caf",
    "pymo_av_8walk_xyz.bvh:as read": "b880e505366c7987",
    "pymo_av_8walk_xyz.bvh:edited": "cd072f16c6d3e3bc",
    "pymo_av_8walk_xyz.bvh:shortest": "fae5761259e6c135",
    "simple_2joints.bvh:as read": "031b4be70f6ef25f",
    "simple_2joints.bvh:edited": "3ea791034c9a3d58",
    "simple_2joints.bvh:shortest": "a8e22fcd85bc2c5d",
    "sinusoidal_4joints_60fps.bvh:as read": "bbf43661ed975ccb",
    "sinusoidal_4joints_60fps.bvh:edited": "360dcf54f1449e75",
    "sinusoidal_4joints_60fps.bvh:shortest": "e0ef7f860970ab7b",
}
BEFORE_SYNTHETIC = {
    "out of order, 2 decimals": "8af93706e0e607fb",
    "out of order, 7 decimals": "f5d9af0c9ec3739d",
    "out of order, shortest": "26bfbb72732590cd",
    "no frames": "d3e5f0c1e0bd8f30",
    "no channels": "3cb7661d5c3bbb4b",
    "no channels, decimals 0": "b7a953137579ac75",
}


def _variants(clip: Clip):
    yield "as read", clip
    ch = clip.channels.copy()
    if ch.size:
        k = np.arange(0, ch.shape[0], 3)
        ch[k] += 1e-3 * np.sin(np.arange(ch[k].size)).reshape(ch[k].shape) * np.pi
    yield "edited", clip.with_channels(ch)
    yield "shortest", Clip(clip.skeleton, ch, clip.frame_time, clip.frame_time_text, None)


def _synthetic():
    """Joints out of depth-first order (the writer reorders the columns), no frames, no
    channels (a row is an empty line)."""
    rot = ("Zrotation", "Xrotation", "Yrotation")
    pos = ("Xposition", "Yposition", "Zposition")
    joints = [
        Joint("root", -1, (0.0, 1.0, 0.0), pos + rot, ()),
        Joint("a", 0, (1.0, 0.0, 0.0), rot, ()),
        Joint("b", 0, (-1.0, 0.0, 0.0), rot, ((0.0, -1.0, 0.0),)),
        Joint("a1", 1, (0.5, 0.25, 0.0), rot, ((0.1, 0.0, 0.0),)),
    ]
    sk = Skeleton(joints)
    rng = np.random.default_rng(9)
    ch = np.round(rng.normal(0, 30, (1000, sk.n_channels)), 2)
    ch[::7] += rng.normal(0, 1e-3, ch[::7].shape)
    yield "out of order, 2 decimals", Clip(sk, ch, 1 / 120, None, 2)
    yield "out of order, 7 decimals", Clip(sk, np.round(ch, 7), 1 / 120, "0.0083333", 7)
    yield "out of order, shortest", Clip(sk, ch, 1 / 120)
    yield "no frames", Clip(sk, np.zeros((0, sk.n_channels)), 0.01)
    bare = [Joint("r", -1, (0.0, 0.0, 0.0), (), ()), Joint("c", 0, (0.0, 1.0, 0.0), (), ())]
    yield "no channels", Clip(Skeleton(bare), np.zeros((300000, 0)), 0.01)
    yield "no channels, decimals 0", Clip(Skeleton(bare), np.zeros((5, 0)), 0.01, None, 0)


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@pytest.mark.parametrize("chunk_values", [bvh_writer.ROW_CHUNK_VALUES, 7])
def test_the_chunked_writer_writes_what_the_whole_text_writer_wrote(monkeypatch, chunk_values):
    monkeypatch.setattr(bvh_writer, "ROW_CHUNK_VALUES", chunk_values)  # 7: a row or so a chunk
    got = {}
    for path in sorted(SHARED.glob("*.bvh")):
        for name, clip in _variants(read_bvh(path)):
            got[f"{path.name}:{name}"] = _digest(format_bvh(clip))
    assert got == BEFORE
    assert {name: _digest(format_bvh(clip)) for name, clip in _synthetic()} == BEFORE_SYNTHETIC


def test_write_bvh_writes_format_bvh_and_says_how_far_it_is(tmp_path, monkeypatch):
    monkeypatch.setattr(bvh_writer, "ROW_CHUNK_VALUES", 1000)
    clip = read_bvh(SHARED / "cmu_01_01_jump.bvh")
    calls = []
    write_bvh(clip, tmp_path / "out.bvh", progress=lambda done, total: calls.append((done, total)))
    assert (tmp_path / "out.bvh").read_bytes() == format_bvh(clip).encode("utf-8")
    per_chunk = 1000 // clip.skeleton.n_channels
    assert calls[0] == (per_chunk, clip.n_frames) and calls[-1] == (clip.n_frames,) * 2
    assert [d for d, _ in calls] == sorted({d for d, _ in calls})
    assert len(calls) == -(-clip.n_frames // per_chunk)


def test_a_clip_that_cannot_be_written_leaves_nothing(tmp_path):
    clip = read_bvh(SHARED / "simple_2joints.bvh")
    bad = clip.channels.copy()
    bad[-1, -1] = np.nan
    out = tmp_path / "out.bvh"
    out.write_text("old", encoding="utf-8")
    with pytest.raises(ValueError, match="not finite"):
        write_bvh(clip.with_channels(bad), out)
    assert out.read_text(encoding="utf-8") == "old" and os.listdir(tmp_path) == ["out.bvh"]


# ----------------------------------------------------------------------------- peak memory
FRAMES = 20_000
# Measured here: 4.7 (3.5 at 100,000 frames: docs/limits.md); 11.4 with the whole-text writer.
PEAK_TIMES_ARRAY = 6.0

_MEASURE = """
import resource, sys
from solver.cli.main import main
status = main(sys.argv[1:])
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
sys.exit(status)
"""


def _long_clip(path: Path, frames: int) -> None:
    """The 55-joint Mixamo clip's rows repeated to `frames` frames (168 channels)."""
    src = (SHARED / "mixamo_style_fingers_freebvh.bvh").read_bytes().replace(b"\r\n", b"\n")
    ft = src.index(b"Frame Time:")
    rows_start = src.index(b"\n", ft) + 1
    rows = src[rows_start:].rstrip(b"\n").split(b"\n")
    with path.open("wb") as f:
        f.write(src[: src.index(b"Frames:")] + b"Frames: %d\n" % frames + src[ft:rows_start])
        for k in range(0, frames, len(rows)):
            f.write(b"\n".join(rows[: min(len(rows), frames - k)]) + b"\n")


def _peak(tmp_path: Path, clip: Path) -> int:
    """Peak resident bytes of `defmove apply --report` on `clip` in a fresh process."""
    out, report = tmp_path / f"{clip.stem}.out.bvh", tmp_path / f"{clip.stem}.json"
    cmd = [
        sys.executable,
        "-c",
        _MEASURE,
        "apply",
        str(clip),
        str(REPO / "resources/demo_reach.json"),
    ]
    cmd += ["-o", str(out), "--report", str(report), "--no-progress"]
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads(report.read_text())["frames"] == read_bvh(clip).n_frames
    return int(done.stdout.split()[-1])


def test_apply_peaks_at_a_small_multiple_of_the_channel_array(tmp_path):
    """Peak resident memory of the command on a 20,000-frame clip above the same command on a
    two-frame clip of the same rig (the interpreter, numpy, Numba), over its channel array."""
    long, short = tmp_path / "long.bvh", tmp_path / "short.bvh"
    _long_clip(long, FRAMES)
    _long_clip(short, 2)
    array = FRAMES * read_bvh(short).skeleton.n_channels * 8
    ratio = (_peak(tmp_path, long) - _peak(tmp_path, short)) / array
    assert ratio < PEAK_TIMES_ARRAY, f"apply peaked at {ratio:.1f} times the channel array"
