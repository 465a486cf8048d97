"""`defmove-gui --install-desktop` / `--uninstall-desktop` (defmove_gui/desktop.py): the entry,
icon and MIME package written into the user's data folder only, with the right content, and
removed exactly; the desktop's own tools (desktop-file-validate, update-mime-database) and Qt's
MIME database agree with what was written."""

from __future__ import annotations

import configparser
import hashlib
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from defmove_gui import app, desktop

NS = {"m": "http://www.freedesktop.org/standards/shared-mime-info"}
HAVE_MIME_TOOL = shutil.which("update-mime-database") is not None


def tree(root: Path) -> dict[str, str]:
    """Every path under `root` with a digest of its content ("dir" for folders)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture
def user(tmp_path, monkeypatch):
    """A user whose HOME, config, cache and data folders are all under tmp_path."""
    home = tmp_path / "home"
    for sub in ("", ".config", ".cache"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    share = tmp_path / "share"
    share.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(home / ".config"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(home / ".cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(share))
    return share


def read_entry(path: Path) -> configparser.SectionProxy:
    cp = configparser.ConfigParser(interpolation=None, delimiters=("=",))
    cp.optionxform = str  # keys are case-sensitive
    cp.read_string(path.read_text())
    return cp["Desktop Entry"]


def test_data_home_follows_xdg_data_home_else_local_share(tmp_path):
    assert desktop.data_home({"XDG_DATA_HOME": str(tmp_path)}) == tmp_path
    home = {"HOME": "/home/ann"}
    assert desktop.data_home(home) == Path("/home/ann/.local/share")
    # the spec ignores a relative value
    assert desktop.data_home({**home, "XDG_DATA_HOME": "rel"}) == Path("/home/ann/.local/share")


def test_install_writes_the_entry_icon_and_mime_package_and_nothing_else(user, tmp_path, capsys):
    outside = tree(tmp_path / "home")
    assert app.main(["--install-desktop"]) == 0
    said = capsys.readouterr().out
    share = user
    entry_path = share / "applications" / "defmove-editor.desktop"
    assert f"wrote {entry_path}" in said

    entry = read_entry(entry_path)
    command = desktop.editor_command()
    assert entry["Type"] == "Application" and entry["Name"] == "DefMove"
    assert entry["Exec"] == " ".join(desktop.exec_arg(a) for a in command) + " %F"
    assert Path(command[0]).is_absolute() and Path(command[0]).exists()
    assert entry["Icon"] == "defmove" and entry["Terminal"] == "false"
    assert entry["MimeType"] == "application/x-bvh;application/x-defmove-constraints+json;"

    icon = share / "icons/hicolor/scalable/apps/defmove.svg"
    assert icon.read_bytes() == desktop.icon_source().read_bytes()
    assert ET.parse(icon).getroot().tag == "{http://www.w3.org/2000/svg}svg"

    root = ET.parse(share / "mime/packages/defmove.xml").getroot()
    types = {t.get("type"): t for t in root.findall("m:mime-type", NS)}
    assert set(types) == {"application/x-bvh", "application/x-defmove-constraints+json"}
    globs = {k: [g.get("pattern") for g in t.findall("m:glob", NS)] for k, t in types.items()}
    assert globs == {
        "application/x-bvh": ["*.bvh"],
        "application/x-defmove-constraints+json": ["*.defmove.json"],
    }
    sets = types["application/x-defmove-constraints+json"]
    assert sets.find("m:sub-class-of", NS).get("type") == "application/json"
    match = types["application/x-bvh"].find("m:magic/m:match", NS)
    assert (match.get("value"), match.get("offset")) == ("HIERARCHY", "0")

    if HAVE_MIME_TOOL:  # the database the desktop reads was rebuilt with both types
        globs2 = (share / "mime" / "globs2").read_text()
        assert ":application/x-bvh:*.bvh" in globs2
        assert ":application/x-defmove-constraints+json:*.defmove.json" in globs2
    if shutil.which("update-desktop-database"):
        cache = (share / "applications" / "mimeinfo.cache").read_text()
        assert "application/x-defmove-constraints+json=defmove-editor.desktop;" in cache
    # HOME, ~/.config (no mimeapps.list, no menus), ~/.cache: untouched
    assert tree(tmp_path / "home") == outside

    assert app.main(["--uninstall-desktop"]) == 0
    assert f"removed {entry_path}" in capsys.readouterr().out
    assert tree(share) == {}  # exactly what install wrote, the caches it made included
    assert tree(tmp_path / "home") == outside


def test_uninstall_keeps_what_others_installed(user):
    share = user
    other_app = share / "applications" / "other-viewer.desktop"
    other_app.parent.mkdir(parents=True)
    other_app.write_text(
        "[Desktop Entry]\nType=Application\nName=Other\nExec=other %f\nMimeType=text/x-other;\n"
    )
    other_pkg = share / "mime" / "packages" / "other.xml"
    other_pkg.parent.mkdir(parents=True)
    other_pkg.write_text(
        '<?xml version="1.0"?>\n<mime-info xmlns="http://www.freedesktop.org/standards/'
        'shared-mime-info">\n  <mime-type type="text/x-other"><glob pattern="*.other"/>'
        "</mime-type>\n</mime-info>\n"
    )
    (share / "icons").mkdir()
    tools = (("update-mime-database", "mime"), ("update-desktop-database", "applications"))
    for tool, folder in tools:
        if shutil.which(tool):
            subprocess.run([tool, str(share / folder)], check=True, capture_output=True)
    before = tree(share)

    manifest = desktop.install(share, command=["/opt/defmove/defmove-gui"])
    assert manifest["exec"] == ["/opt/defmove/defmove-gui"]
    assert "icons" not in manifest["created"] and "applications" not in manifest["created"]
    desktop.install(share, command=["/opt/defmove/defmove-gui"])  # again: the same files
    desktop.uninstall(share)

    after = tree(share)
    # the others' files are as they were; the caches were rebuilt without our types
    assert {k: v for k, v in after.items() if k in before} == {
        k: v for k, v in before.items() if k in after
    }
    assert other_app.read_text().startswith("[Desktop Entry]") and other_pkg.is_file()
    assert not (share / "applications/defmove-editor.desktop").exists()
    assert not (share / "mime/packages/defmove.xml").exists()
    assert not (share / "icons/hicolor").exists() and (share / "icons").is_dir()
    assert not (share / "defmove").exists()
    if HAVE_MIME_TOOL:
        globs2 = (share / "mime" / "globs2").read_text()
        assert "*.other" in globs2 and "defmove" not in globs2
        assert set(after) == set(before)


def test_the_entry_validates(tmp_path):
    path = tmp_path / "defmove-editor.desktop"
    path.write_text(desktop.desktop_entry(["/opt/Def Move/defmove-gui"]))
    entry = read_entry(path)
    assert entry["Exec"] == '"/opt/Def Move/defmove-gui" %F'
    assert entry["TryExec"] == '"/opt/Def Move/defmove-gui"'
    assert entry["Categories"] == "Graphics;3DGraphics;"
    validator = shutil.which("desktop-file-validate")
    if validator is None:
        pytest.skip("desktop-file-validate (Debian desktop-file-utils) is not installed")
    done = subprocess.run([validator, str(path)], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "", done.stdout + done.stderr


def test_exec_arguments_are_quoted_as_the_spec_says():
    assert desktop.exec_arg("/usr/bin/defmove-gui") == "/usr/bin/defmove-gui"
    assert desktop.exec_arg("/home/a b/x") == '"/home/a b/x"'
    assert desktop.exec_arg("/x/100%") == "/x/100%%"
    # `$` escaped in the quotes, then the backslash doubled for the string value
    assert desktop.exec_arg("/x/$y") == '"/x/\\\\$y"'


def test_the_command_is_the_bundles_own_executable_when_frozen(monkeypatch, tmp_path):
    exe = tmp_path / "defmove" / "defmove-gui"
    exe.parent.mkdir()
    exe.write_text("")
    monkeypatch.setattr(sys, "frozen", True, raising=False)
    monkeypatch.setattr(sys, "executable", str(exe))
    assert desktop.editor_command() == [str(exe)]


def test_the_command_from_a_source_tree_runs_this_interpreter(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python3"))
    monkeypatch.setenv("PATH", str(tmp_path))
    assert desktop.editor_command() == [str(tmp_path / "python3"), "-m", "defmove_gui.app"]


@pytest.mark.skipif(not HAVE_MIME_TOOL, reason="update-mime-database is not installed")
def test_qt_names_a_clip_and_a_set_by_the_installed_types(user):
    desktop.install(user, command=["/opt/defmove/defmove-gui"])
    code = (
        "from PySide6.QtCore import QMimeDatabase\n"
        "db = QMimeDatabase()\n"
        "m = QMimeDatabase.MatchMode.MatchExtension\n"
        "print(db.mimeTypeForFile('walk.bvh', m).name())\n"
        "print(db.mimeTypeForFile('arm.defmove.json', m).name())\n"
        "print(db.mimeTypeForFile('arm.json', m).name())\n"
    )
    env = {**os.environ, "XDG_DATA_HOME": str(user), "XDG_DATA_DIRS": "/usr/share"}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.stdout.split() == [
        "application/x-bvh",
        "application/x-defmove-constraints+json",
        "application/json",
    ], done.stderr
