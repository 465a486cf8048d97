"""The editor's Export offers BVH and glTF: the dialog's filters, the format by extension, the
unit and up axis in force, refusals (docs/gltf.md)."""

from __future__ import annotations

import subprocess

import numpy as np
import pygltflib

from defmove_gui import file_actions
from solver.files.bvh import read_bvh
from solver.kinematics import forward_kinematics
from tests.gui.conftest import wait_solved
from tests.gui.test_clip_orientation import menu_action
from tests.solver.test_contract_cli import DEFMOVE
from tests.solver.test_gltf import EXPECTED_AXES, world_positions


def answer(monkeypatch, path, chosen: str, offered: list):
    """The save dialog answers `path` with the filter `chosen`, recording what it was offered."""

    def get(_parent, _title, start, filters, **_options):
        offered.append((start, filters))
        return (str(path), chosen)

    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", get)


def test_export_offers_bvh_and_gltf_and_writes_the_edited_motion_as_glb(
    window, monkeypatch, tmp_path, qtbot
):
    w = window
    offered: list = []
    out = tmp_path / "edited.glb"
    answer(monkeypatch, out, "glTF 2.0 binary (*.glb)", offered)
    w.menus.export_action.trigger()  # File > Export clip…
    qtbot.waitUntil(out.exists, timeout=30_000)
    filters = offered[0][1].split(";;")
    assert [f for f in filters if "*.bvh" in f or "*.glb" in f or "*.gltf" in f] == [
        "BVH motion (*.bvh)",
        "glTF 2.0 binary (*.glb)",
        "glTF 2.0 JSON (*.gltf)",
    ]
    assert w.errors_shown == []
    doc = pygltflib.GLTF2.load_from_bytes(out.read_bytes())
    names = w.doc.clip.skeleton.names
    assert [n.name for n in doc.nodes[: len(names)]] == list(names)
    # The edited motion (not the input's), in metres and Y up (the dance is in cm, Y up).
    positions, keys = world_positions(out)
    assert len(keys) == w.doc.n_frames
    edited = forward_kinematics(w.doc.clip.skeleton, w.doc.edited_channels).p_world * 0.01
    original = forward_kinematics(w.doc.clip.skeleton, w.doc.clip.channels).p_world * 0.01
    hand = names.index("rHand")
    assert np.abs(positions["rHand"] - edited[:, hand]).max() <= 1e-5
    assert np.abs(positions["rHand"] - original[:, hand]).max() > 0.01  # the edit is in it


def test_a_name_without_extension_takes_the_chosen_filters_and_bvh_stays_bvh(
    window, monkeypatch, tmp_path, qtbot
):
    w = window
    offered: list = []
    answer(monkeypatch, tmp_path / "take", "glTF 2.0 JSON (*.gltf)", offered)
    w.files.export_clip_dialog()
    qtbot.waitUntil((tmp_path / "take.gltf").exists, timeout=30_000)
    assert pygltflib.GLTF2.load(str(tmp_path / "take.gltf")).asset.version == "2.0"
    # The extension decides: a .bvh name is BVH whatever filter was chosen.
    answer(monkeypatch, tmp_path / "take.bvh", "glTF 2.0 binary (*.glb)", offered)
    w.files.export_clip_dialog()
    qtbot.waitUntil((tmp_path / "take.bvh").exists, timeout=30_000)
    back = read_bvh(tmp_path / "take.bvh")
    np.testing.assert_allclose(back.channels, w.doc.edited_channels, atol=1e-4)
    assert w.errors_shown == []


def test_an_unknown_extension_is_refused_and_nothing_written(window, monkeypatch, tmp_path):
    w = window
    folder = tmp_path / "out"
    folder.mkdir()
    answer(monkeypatch, folder / "take.fbx", "All files (*)", [])
    w.files.export_clip_dialog()
    answer(monkeypatch, folder / "take", "All files (*)", [])
    w.files.export_clip_dialog()
    assert list(folder.iterdir()) == []
    assert len(w.errors_shown) == 2
    (title, message), (_, second) = w.errors_shown
    assert "export" in title.lower() and ".glb" in message and "take.fbx" in message
    assert "no extension" in second


def test_gltf_export_uses_the_chosen_up_axis_and_matches_defmove_apply(
    window, qtbot, tmp_path, clip_path, set_path
):
    w = window
    menu_action(w.orientation.menu, "+Z up").trigger()
    assert w.doc.clip_up_choice == "z"
    wait_solved(qtbot, w)
    (tmp_path / "editor").mkdir()
    (tmp_path / "cli").mkdir()
    out = tmp_path / "editor" / "edited.glb"
    w.files.export_clip(out)
    qtbot.waitUntil(out.exists, timeout=30_000)
    units = w.doc.units()
    assert units.up == "z"
    positions, _ = world_positions(out)
    p = forward_kinematics(w.doc.clip.skeleton, w.doc.edited_channels).p_world
    expected = p * units.metres_per_unit @ EXPECTED_AXES["z"].T
    for j, name in enumerate(w.doc.clip.skeleton.names):
        assert np.abs(positions[name] - expected[:, j]).max() <= 1e-5
    # The command line with the same choice writes the same file.
    cli = tmp_path / "cli" / "edited.glb"
    run = subprocess.run(
        [str(DEFMOVE), "apply", str(clip_path), str(set_path), "-o", str(cli), "--up=z"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert cli.read_bytes() == out.read_bytes()


def test_the_export_action_says_it_writes_gltf_too(window):
    assert "glTF" in window.menus.export_action.statusTip() + window.menus.export_action.toolTip()
