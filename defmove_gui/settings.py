"""What the editor remembers between runs: recent files, window geometry and dock layout, the
folders last saved and exported to, and the unit and up axis chosen for each clip file."""

from __future__ import annotations

import hashlib
import json
import os

from PySide6.QtCore import QByteArray, QSettings

MAX_RECENT = 8
# (units, up) chosen for a clip file; None for either: detected.
Orientation = tuple[str | None, str | None]
ORGANISATION = "DefMove"
APPLICATION = "defmove-gui"


class Settings:
    """A thin typed layer over QSettings. `path` selects an INI file (tests use a temporary
    one); without it the platform's usual place is used. `DEFMOVE_GUI_SETTINGS` in the
    environment overrides the place too."""

    def __init__(self, path: str | None = None):
        path = path or os.environ.get("DEFMOVE_GUI_SETTINGS")
        if path:
            self.q = QSettings(path, QSettings.Format.IniFormat)
        else:
            self.q = QSettings(
                QSettings.Format.IniFormat, QSettings.Scope.UserScope, ORGANISATION, APPLICATION
            )

    # ------------------------------------------------------------------ recent files
    def recent_files(self) -> list[str]:
        value = self.q.value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or []) if v]

    def add_recent_file(self, path: str) -> list[str]:
        """Put `path` first in the list (without duplicates); returns the new list."""
        path = os.path.abspath(path)
        files = [path] + [f for f in self.recent_files() if f != path]
        files = files[:MAX_RECENT]
        self.q.setValue("recent_files", files)
        return files

    def clear_recent_files(self) -> None:
        self.q.setValue("recent_files", [])

    # ------------------------------------------------------------------ folders
    def last_folder(self, kind: str) -> str | None:
        """The folder last saved to (`kind` "set") or exported to ("export"), if any."""
        v = self.q.value(f"folders/{kind}")
        return str(v) if v else None

    def set_last_folder(self, kind: str, folder: str) -> None:
        self.q.setValue(f"folders/{kind}", os.path.abspath(folder))

    # ------------------------------------------------------------------ per clip
    @staticmethod
    def _clip_key(path: str) -> str:
        digest = hashlib.sha1(os.path.abspath(path).encode("utf-8", "surrogatepass"))
        return f"clips/{digest.hexdigest()}"

    def clip_orientation(self, path: str | None) -> Orientation:
        """The (units, up) chosen for the clip file at `path`; (None, None) if none."""
        if not path:
            return None, None
        raw = self.q.value(self._clip_key(path))
        try:
            doc = json.loads(str(raw)) if raw else {}
        except ValueError:
            return None, None
        if not isinstance(doc, dict) or doc.get("path") != os.path.abspath(path):
            return None, None
        units, up = doc.get("units"), doc.get("up")
        return (units if isinstance(units, str) else None, up if isinstance(up, str) else None)

    def set_clip_orientation(self, path: str, units: str | None, up: str | None) -> None:
        """Remember (units, up) for the clip file at `path` (both None: forget it)."""
        key = self._clip_key(path)
        if units is None and up is None:
            self.q.remove(key)
            return
        doc = {"path": os.path.abspath(path), "units": units, "up": up}
        self.q.setValue(key, json.dumps(doc))

    def autosave_dir(self) -> str:
        """Folder of the autosaved constraint edits (beside the settings file)."""
        return os.path.join(os.path.dirname(os.path.abspath(self.q.fileName())), "autosave")

    # ------------------------------------------------------------------ window
    def geometry(self) -> QByteArray | None:
        v = self.q.value("window/geometry")
        return v if isinstance(v, QByteArray) else None

    def state(self) -> QByteArray | None:
        v = self.q.value("window/state")
        return v if isinstance(v, QByteArray) else None

    def save_window(self, geometry: QByteArray, state: QByteArray) -> None:
        self.q.setValue("window/geometry", geometry)
        self.q.setValue("window/state", state)

    def sync(self) -> None:
        self.q.sync()
