"""`defmove contacts`, `apply --plant-feet`, `batch --plant-feet` and the report's foot drift
(issue 11, ../shared/specs/foot-contacts.md and cli.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from solver.files.bvh import format_bvh, read_bvh
from solver.sets.io import dump_constraint_set, load_constraint_set
from tests.conftest import SHARED_BVH
from tests.solver.test_contract_cli import assert_refused, defmove, write_set

WALK = SHARED_BVH / "bandai_walk_normal_001.bvh"  # Bandai-Namco names, 30 fps, cm
NO_FEET = SHARED_BVH / "sinusoidal_4joints_60fps.bvh"  # base -> child1 -> child2 -> child3
PLANT = 6e-5


def short_clip(folder: Path, source: str, frames: int, name: str | None = None) -> Path:
    """The first `frames` frames of a shared clip, written to `folder`."""
    clip = read_bvh(SHARED_BVH / source)
    out = folder / (name or source)
    out.write_text(format_bvh(clip.with_channels(clip.channels[:frames])), encoding="utf-8")
    return out


def test_contacts_writes_a_valid_plant_set(tmp_path: Path):
    out = tmp_path / "plant.json"
    run = defmove("contacts", WALK, "-o", out)
    assert run.returncode == 0, run.stderr
    assert "left heel" in run.stderr and "% of frames" in run.stderr
    cset = load_constraint_set(out)
    assert dump_constraint_set(cset) == out.read_text(encoding="utf-8")  # round trip
    assert {c.name for c in cset.constraints} == {
        "left heel",
        "left toe",
        "right heel",
        "right toe",
    }
    assert all(c.priority == 1 and not c.hold_when_inactive for c in cset.constraints)
    check = defmove("validate", out, "--clip", WALK)
    assert check.returncode == 0, check.stderr


def test_contacts_json_lists_the_contacts(tmp_path: Path):
    run = defmove("contacts", WALK, "--json")
    assert run.returncode == 0, run.stderr
    doc = json.loads(run.stdout)
    assert doc["up"] == "y" and isinstance(doc["floor"], float)
    assert doc["contacts"]
    for c in doc["contacts"]:
        assert c["point"] in ("left heel", "left toe", "right heel", "right toe")
        assert c["joint"] in ("Foot_L", "Foot_R", "Toes_L", "Toes_R")
        first, last = c["frames"]
        assert 0 <= first <= last < 195
        assert c["start"] == pytest.approx(first / 30, abs=1e-4)
        assert c["end"] == pytest.approx(last / 30, abs=1e-4)
    # The set written beside it has one goal per contact.
    out = tmp_path / "plant.json"
    assert defmove("contacts", WALK, "-o", out, "--json").returncode == 0
    goals = sum(len(c.goals) for c in load_constraint_set(out).constraints)
    assert goals == len(doc["contacts"])


def test_contacts_thresholds_change_what_is_found():
    def count(*args: object) -> int:
        run = defmove("contacts", WALK, "--json", *args)
        assert run.returncode == 0, run.stderr
        return len(json.loads(run.stdout)["contacts"])

    assert count("--height", "0", "--speed", "0") == 0
    assert count("--height", "1e9", "--speed", "1e9") == 4  # one per point, the whole clip
    assert count() > 4  # several steps per foot point


def test_contacts_refuses_a_clip_without_feet(tmp_path: Path):
    run = defmove("contacts", NO_FEET, "-o", tmp_path / "x.json")
    assert_refused(run, 2, NO_FEET.name, "l_talocrural", "r_talocrural", "--feet")
    assert not (tmp_path / "x.json").exists()


def test_contacts_feet_option(tmp_path: Path):
    out = tmp_path / "x.json"
    run = defmove("contacts", NO_FEET, "-o", out, "--feet", "child3")
    assert run.returncode == 0, run.stderr
    assert [c.effector for c in load_constraint_set(out).constraints] == ["child3"]
    bad = defmove("contacts", NO_FEET, "-o", out, "--feet", "child9")
    assert_refused(bad, 2, NO_FEET.name, "child9")


@pytest.mark.parametrize("command", ["contacts", "apply --plant-feet"])
def test_a_foot_name_like_none_of_the_clips_lists_its_joints(tmp_path: Path, command: str):
    # "heel" is like none of base, child1, child2, child3: the refusal says what the names are
    # and where to see them, as binding's refusal of an unknown joint does.
    args = {
        "contacts": ["contacts", NO_FEET, "--json"],
        "apply --plant-feet": [
            "apply", NO_FEET, write_set(tmp_path / "s.json", []), "-o", tmp_path / "o.bvh",
            "--plant-feet",
        ],
    }[command]  # fmt: skip
    run = defmove(*args, "--feet", "heel")
    assert_refused(
        run,
        2,
        f"{NO_FEET}: --feet: unknown joint 'heel'; the clip's 4 joints: 'base', 'child1', "
        f"'child2', 'child3' (`defmove info {NO_FEET}` lists them with their H-Anim names)",
    )


def test_contacts_needs_an_output_or_json():
    assert_refused(defmove("contacts", WALK), 2, "-o", "--json")


def test_apply_plant_feet_puts_contacts_above_the_set(tmp_path: Path):
    clip = short_clip(tmp_path, "pymo_av_8walk_xyz.bvh", 240)  # Mixamo-like names, 120 fps
    lift = {"kind": "offset", "offset": [0.0, 2.0, 0.0], "timing": [0.5, 0.7, 1.2, 1.4]}
    own = write_set(
        tmp_path / "set.json",
        [{"name": "hips", "effector": "humanoid_root", "priority": 1, "goals": [lift]}],
    )
    out, report = tmp_path / "out.bvh", tmp_path / "report.json"
    run = defmove("apply", clip, own, "-o", out, "--plant-feet", "--report", report)
    assert run.returncode == 0, run.stderr
    doc = json.loads(report.read_text(encoding="utf-8"))
    levels = {c["name"]: c["priority"] for c in doc["constraints"]}
    assert levels["hips"] == 2
    assert {levels[n] for n in ("left heel", "left toe", "right heel", "right toe")} == {1}
    drift = doc["foot_drift"]
    size = drift["figure_size"]
    assert [p["point"] for p in drift["points"]] == [
        "left heel",
        "left toe",
        "right heel",
        "right toe",
    ]
    for p in drift["points"]:
        assert p["contacts"] == len(p["before"]) == len(p["after"]) > 0
        assert p["max_before"] > 2e-3 * size  # the original slides visibly
        assert p["max_after"] <= PLANT * size
    # Without --plant-feet: the set alone, no foot figures.
    plain = defmove("apply", clip, own, "-o", tmp_path / "plain.bvh", "--report", report)
    assert plain.returncode == 0, plain.stderr
    doc = json.loads(report.read_text(encoding="utf-8"))
    assert "foot_drift" not in doc and [c["priority"] for c in doc["constraints"]] == [1]


def test_apply_plant_feet_refuses_a_clip_without_feet(tmp_path: Path):
    own = write_set(tmp_path / "set.json", [])
    run = defmove("apply", NO_FEET, own, "-o", tmp_path / "o.bvh", "--plant-feet")
    assert_refused(run, 2, NO_FEET.name, "l_talocrural")
    assert not (tmp_path / "o.bvh").exists()


def test_batch_plant_feet_on_clips_of_different_characters(tmp_path: Path):
    clips = [
        short_clip(tmp_path, "bandai_walk_normal_001.bvh", 120),  # Bandai-Namco, cm, 30 fps
        short_clip(tmp_path, "pymo_av_8walk_xyz.bvh", 180),  # PyMO, inches, 120 fps
        short_clip(tmp_path, "mixamo_style_fingers_freebvh.bvh", 69),  # mixamorig:, cm
        short_clip(tmp_path, "mocapbank_19joints_crlf.bvh", 120),  # Biovision, End Site toes
        short_clip(tmp_path, "sinusoidal_4joints_60fps.bvh", 30),  # no feet: refused alone
    ]
    empty = write_set(tmp_path / "empty.json", [], units="m")
    outdir = tmp_path / "out"
    run = defmove("batch", empty, *clips, "-o", outdir, "--plant-feet", "--reports", "-j", "2")
    assert run.returncode == 2, run.stderr  # one clip refused, the others written
    assert "4 of 5 clips written" in run.stderr
    assert "sinusoidal_4joints_60fps.bvh" in run.stderr and "l_talocrural" in run.stderr
    for clip in clips[:4]:
        out = outdir / clip.name
        original, edited = read_bvh(clip), read_bvh(out)
        assert edited.skeleton.names == original.skeleton.names
        assert not np.array_equal(edited.channels, original.channels)
        report = json.loads(out.with_suffix(".report.json").read_text(encoding="utf-8"))
        drift = report["foot_drift"]
        assert drift["points"]
        for p in drift["points"]:
            if p["contacts"]:
                assert p["max_after"] <= PLANT * drift["figure_size"], (clip.name, p)
    assert not (outdir / "sinusoidal_4joints_60fps.bvh").exists()


# ------------------------------------------------------------------- --plant-feet thresholds
THRESHOLDS = ("--height", "2", "--speed", "40", "--min-contact", "0.35", "--min-gap", "0.1")


def contacts_per_point(*args: object) -> dict[str, int]:
    run = defmove("contacts", *args, "--json")
    assert run.returncode == 0, run.stderr
    out: dict[str, int] = {}
    for c in json.loads(run.stdout)["contacts"]:
        out[c["point"]] = out.get(c["point"], 0) + 1
    return out


def drift_contacts(report: Path) -> dict[str, int]:
    doc = json.loads(report.read_text(encoding="utf-8"))
    return {p["point"]: p["contacts"] for p in doc["foot_drift"]["points"] if p["contacts"]}


def test_apply_plant_feet_takes_the_thresholds_of_contacts(tmp_path: Path):
    clip = short_clip(tmp_path, "bandai_walk_normal_001.bvh", 90)
    own = write_set(tmp_path / "set.json", [])
    out, report = tmp_path / "out.bvh", tmp_path / "report.json"
    default = contacts_per_point(clip)
    chosen = contacts_per_point(clip, *THRESHOLDS)
    assert chosen != default  # the thresholds change what is found
    run = defmove("apply", clip, own, "-o", out, "--plant-feet", *THRESHOLDS, "--report", report)
    assert run.returncode == 0, run.stderr
    assert drift_contacts(report) == chosen
    # --feet: the named joints only, each planted on its own.
    run = defmove(
        "apply", clip, own, "-o", out, "--plant-feet", "--feet", "Toes_L,r_talocrural",
        "--report", report,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    doc = json.loads(report.read_text(encoding="utf-8"))
    assert [p["point"] for p in doc["foot_drift"]["points"]] == ["Toes_L", "r_talocrural"]
    assert [p["joint"] for p in doc["foot_drift"]["points"]] == ["Toes_L", "Foot_R"]
    # Thresholds that find nothing: the set alone is applied, every point without contacts.
    run = defmove(
        "apply", clip, own, "-o", out, "--plant-feet", "--height", "0", "--report", report
    )
    assert run.returncode == 0, run.stderr
    assert drift_contacts(report) == {}


def test_plant_feet_thresholds_are_refused_without_plant_feet_or_out_of_range(tmp_path: Path):
    clip = short_clip(tmp_path, "bandai_walk_normal_001.bvh", 30)
    own = write_set(tmp_path / "set.json", [])
    out = tmp_path / "out.bvh"
    assert_refused(
        defmove("apply", clip, own, "-o", out, "--height", "3"), 2, "--height", "--plant-feet"
    )
    run = defmove("batch", own, clip, "-o", tmp_path / "d", "--min-gap", "0.2", "--feet", "Toes_L")
    assert_refused(run, 2, "--feet", "--min-gap", "--plant-feet")
    run = defmove("apply", clip, own, "-o", out, "--plant-feet", "--speed", "-1")
    assert_refused(run, 2, "--speed", "-1")
    run = defmove("batch", own, clip, "-o", tmp_path / "d", "--plant-feet", "--height", "nan")
    assert_refused(run, 2, "--height", "nan")
    assert not out.exists() and not (tmp_path / "d" / clip.name).exists()


def test_batch_plant_feet_takes_the_thresholds_per_clip(tmp_path: Path):
    clips = [
        short_clip(tmp_path, "bandai_walk_normal_001.bvh", 90),  # Bandai-Namco, cm
        short_clip(tmp_path, "pymo_av_8walk_xyz.bvh", 180),  # PyMO, inches, 120 fps
    ]
    empty = write_set(tmp_path / "empty.json", [])
    outdir = tmp_path / "out"
    args = ("--min-contact", "0.4", "--min-gap", "0.2")  # times in seconds: fit every clip
    run = defmove("batch", empty, *clips, "-o", outdir, "--plant-feet", *args, "--reports")
    assert run.returncode == 0, run.stderr
    for clip in clips:
        report = outdir / f"{clip.stem}.report.json"
        found = contacts_per_point(clip, *args)
        assert found != contacts_per_point(clip), clip.name  # the options changed something
        assert drift_contacts(report) == found, clip.name
