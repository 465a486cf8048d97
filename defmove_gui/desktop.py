"""Desktop integration on Linux: `defmove-gui --install-desktop` / `--uninstall-desktop`.

Installs, into the user's own data folder only (`$XDG_DATA_HOME`, else `~/.local/share`):

- `applications/defmove-editor.desktop`: the editor's menu entry, `Exec=<defmove-gui> %F`, so a
  double-click on a clip or a set (or both selected) opens them in the editor;
- `icons/hicolor/scalable/apps/defmove.svg`: its icon (`Icon=defmove`);
- `mime/packages/defmove.xml`: a shared-mime-info package naming the two file types it opens,
  BVH clips (`application/x-bvh`, `*.bvh`, files starting `HIERARCHY`) and constraint sets
  (`application/x-defmove-constraints+json`, `*.defmove.json`);
- `defmove/desktop-install.json`: what the install created, so that uninstalling removes exactly
  that and nothing else;

then refreshes the caches the desktop reads, when their tools are installed:
`update-mime-database DATA/mime` (shared-mime-info) and `update-desktop-database
DATA/applications` (desktop-file-utils). The files are written directly rather than through
`xdg-desktop-menu install --mode user`, which also writes under `~/.config/menus`; the result is
the same freedesktop files. No default application is set (that would write
`~/.config/mimeapps.list`): the editor is the only application registered for these types, so a
file manager opens them with it; docs/install.md says how to make it the default where another
application also claims `*.bvh`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

DESKTOP_ID = "defmove-editor.desktop"
ICON_NAME = "defmove"
MIME_PACKAGE = "defmove.xml"
BVH_TYPE = "application/x-bvh"
SET_TYPE = "application/x-defmove-constraints+json"
SET_SUFFIX = ".defmove.json"
MIME_TYPES = (BVH_TYPE, SET_TYPE)

DESKTOP_FILE = Path("applications") / DESKTOP_ID
ICON_FILE = Path("icons/hicolor/scalable/apps") / f"{ICON_NAME}.svg"
MIME_FILE = Path("mime/packages") / MIME_PACKAGE
MANIFEST_FILE = Path("defmove/desktop-install.json")
OUR_FILES = (DESKTOP_FILE, ICON_FILE, MIME_FILE)

MIME_XML = f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- DefMove file types, installed by the editor (defmove-gui, option install-desktop) -->
<mime-info xmlns="http://www.freedesktop.org/standards/shared-mime-info">
  <mime-type type="{BVH_TYPE}">
    <comment>BVH motion capture clip</comment>
    <sub-class-of type="text/plain"/>
    <icon name="{ICON_NAME}"/>
    <magic priority="50">
      <match type="string" offset="0" value="HIERARCHY"/>
    </magic>
    <glob pattern="*.bvh"/>
  </mime-type>
  <mime-type type="{SET_TYPE}">
    <comment>DefMove constraint set</comment>
    <sub-class-of type="application/json"/>
    <icon name="{ICON_NAME}"/>
    <glob pattern="*{SET_SUFFIX}"/>
  </mime-type>
</mime-info>
"""

Runner = Callable[[list[str]], object]


def data_home(env: Mapping[str, str] | None = None) -> Path:
    """The user's data folder: `$XDG_DATA_HOME` when set to an absolute path (the spec ignores
    a relative one), else `~/.local/share`."""
    env = os.environ if env is None else env
    value = env.get("XDG_DATA_HOME", "")
    if value and os.path.isabs(value):
        return Path(value)
    home = env.get("HOME") or os.path.expanduser("~")
    return Path(home) / ".local" / "share"


def editor_command() -> list[str]:
    """How the desktop starts this editor: the bundle's own executable when frozen; else the
    `defmove-gui` script installed beside this interpreter (a venv's bin/), or on PATH; else
    this interpreter running the module."""
    if getattr(sys, "frozen", False):
        return [str(Path(sys.executable).resolve())]
    beside = Path(sys.executable).parent / "defmove-gui"
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside.absolute())]
    found = shutil.which("defmove-gui")
    if found:
        return [str(Path(found).absolute())]
    return [str(Path(sys.executable).absolute()), "-m", "defmove_gui.app"]


_RESERVED = set(" \t\n\"'\\><~|&;$*?#()`")


def exec_arg(arg: str) -> str:
    """One argument of an Exec key (Desktop Entry spec, "The Exec key"): quoted when it holds a
    reserved character, `"`, `` ` ``, `$` and `\\` escaped inside the quotes, `%` doubled; then
    backslashes doubled once more for the string value the key is."""
    arg = arg.replace("%", "%%")
    if any(c in _RESERVED for c in arg):
        inner = "".join("\\" + c if c in '"`$\\' else c for c in arg)
        arg = f'"{inner}"'
    return arg.replace("\\", "\\\\")


def desktop_entry(command: list[str]) -> str:
    """The `.desktop` file that starts `command` with the files opened (`%F`)."""
    exec_line = " ".join(exec_arg(a) for a in command)
    lines = [
        "[Desktop Entry]",
        "Type=Application",
        "Version=1.0",
        "Name=DefMove",
        "GenericName=Motion-capture editor",
        "Comment=Edit motion-capture clips with prioritized inverse-kinematics constraints",
        f"Exec={exec_line} %F",
        f"TryExec={exec_arg(command[0])}",
        f"Icon={ICON_NAME}",
        "Terminal=false",
        "Categories=Graphics;3DGraphics;",
        "Keywords=mocap;motion capture;BVH;animation;IK;",
        f"MimeType={';'.join(MIME_TYPES)};",
        "StartupWMClass=defmove-gui",
        "StartupNotify=true",
    ]
    return "\n".join(lines) + "\n"


def icon_source() -> Path:
    """The application's SVG icon: the bundled resource (resources/icons/defmove.svg)."""
    from defmove_resources import resource_path

    path = resource_path(f"icons/{ICON_NAME}.svg")
    if not path.is_file():  # a source tree whose package resolves elsewhere: its own resources/
        path = Path(__file__).resolve().parents[1] / "resources" / "icons" / f"{ICON_NAME}.svg"
    return path


def _run_tool(run: Runner | None, args: list[str]) -> str | None:
    """Run a cache tool if it is installed; its name when it ran, None when it is missing."""
    if shutil.which(args[0]) is None:
        return None
    if run is None:
        subprocess.run(args, check=False, capture_output=True)
    else:
        run(args)
    return args[0]


def _snapshot(home: Path) -> set[Path]:
    """Every path under the folders an install writes to (relative to `home`)."""
    found: set[Path] = set()
    for top in ("applications", "mime", "icons", "defmove"):
        root = home / top
        if root.exists():
            found.add(Path(top))
            found.update(p.relative_to(home) for p in root.rglob("*"))
    return found


def install(
    home: Path | None = None, command: list[str] | None = None, run: Runner | None = None
) -> dict:
    """Write the entry, icon and MIME package under `home` (the user's data folder) and refresh
    the caches; returns the manifest (what was written and created). Installing again replaces
    the files and keeps the first install's record of what did not exist before."""
    home = data_home() if home is None else Path(home)
    command = editor_command() if command is None else command
    manifest_path = home / MANIFEST_FILE
    previous = _read_manifest(home)
    before = _snapshot(home)
    contents = {
        DESKTOP_FILE: desktop_entry(command).encode(),
        ICON_FILE: icon_source().read_bytes(),
        MIME_FILE: MIME_XML.encode(),
    }
    for rel, data in contents.items():
        path = home / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    tools = [
        _run_tool(run, ["update-mime-database", str(home / "mime")]),
        _run_tool(run, ["update-desktop-database", str(home / "applications")]),
    ]
    manifest_path.parent.mkdir(parents=True, exist_ok=True)
    created = (_snapshot(home) | {MANIFEST_FILE}) - before
    if previous:
        created |= {Path(p) for p in previous.get("created", [])}
    manifest = {
        "files": [str(p) for p in OUR_FILES],
        "created": sorted(str(p) for p in created),
        "exec": command,
        "tools": [t for t in tools if t],
    }
    manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def _read_manifest(home: Path) -> dict | None:
    try:
        return json.loads((home / MANIFEST_FILE).read_text())
    except (OSError, ValueError):
        return None


def uninstall(home: Path | None = None, run: Runner | None = None) -> list[Path]:
    """Remove what `install` wrote under `home`: its three files, then the caches it created
    (regenerated instead where other entries or MIME packages remain, so that theirs stay
    registered), then the folders it created, if empty. Returns the paths removed."""
    home = data_home() if home is None else Path(home)
    manifest = _read_manifest(home) or {}
    created = [Path(p) for p in manifest.get("created", [])]
    removed: list[Path] = []

    def remove(rel: Path) -> None:
        path = home / rel
        if path.is_symlink() or path.is_file():
            path.unlink()
            removed.append(path)
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
            removed.append(path)

    for rel in OUR_FILES:
        remove(rel)
    packages = home / "mime" / "packages"
    if packages.is_dir() and any(packages.iterdir()):  # others' packages: their database stays
        _run_tool(run, ["update-mime-database", str(home / "mime")])
        # (the folders it made stay listed: they go if the rebuilt database left them empty)
        created = [
            p for p in created if not _generated_mime(p) or _our_mime_type(p) or (home / p).is_dir()
        ]
    apps = home / "applications"
    if apps.is_dir() and any(p.suffix == ".desktop" for p in apps.iterdir()):
        _run_tool(run, ["update-desktop-database", str(apps)])
        created = [p for p in created if p != Path("applications/mimeinfo.cache")]
    # deepest first: files, then the folders they were in
    for rel in sorted(created, key=lambda p: len(p.parts), reverse=True):
        remove(rel)
    return removed


def _generated_mime(rel: Path) -> bool:
    """A file update-mime-database writes (not a package)."""
    return rel.parts[:1] == ("mime",) and rel.parts[1:2] != ("packages",)


def _our_mime_type(rel: Path) -> bool:
    """The database's own copy of one of our types (`mime/application/x-bvh.xml`)."""
    return len(rel.parts) == 3 and f"{rel.parts[1]}/{Path(rel.parts[2]).stem}" in MIME_TYPES


def main_install(uninstalling: bool = False) -> int:
    """`defmove-gui --install-desktop` / `--uninstall-desktop`: do it and say what was done."""
    if not sys.platform.startswith("linux"):
        print("defmove-gui: desktop integration is for Linux desktops (freedesktop.org)")
        return 2
    home = data_home()
    try:
        if uninstalling:
            removed = uninstall(home)
            if not removed:
                print(f"defmove-gui: nothing of DefMove's desktop integration under {home}")
            for path in removed:
                print(f"removed {path}")
            return 0
        manifest = install(home)
    except OSError as exc:
        print(f"defmove-gui: {exc}", file=sys.stderr)
        return 1
    for rel in OUR_FILES:
        print(f"wrote {home / rel}")
    print(f"Exec: {' '.join(manifest['exec'])} %F")
    tools = manifest["tools"]
    print(f"refreshed with {', '.join(tools)}" if tools else "no cache tool found")
    if "update-mime-database" not in tools:
        print(
            "note: update-mime-database (Debian package shared-mime-info) is not installed: "
            "the file types take effect once it runs on " + str(home / "mime")
        )
    return 0
