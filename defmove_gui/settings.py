"""What the editor remembers between runs: recent files, window geometry and dock layout."""

from __future__ import annotations

import os

from PySide6.QtCore import QByteArray, QSettings

MAX_RECENT = 8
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
