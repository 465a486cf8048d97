"""The processes of this machine as the process tests see them, read from /proc (Linux)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path


def proc_file(pid: int | str, name: str) -> bytes:
    """The bytes of /proc/<pid>/<name> (stat, cmdline...), b"" once the process is gone."""
    try:
        return Path(f"/proc/{pid}/{name}").read_bytes()
    except OSError:
        return b""


def process_stats() -> Iterator[tuple[int, list[str]]]:
    """(pid, fields) of every process whose stat can still be read; `fields` are the stat
    fields after the command name: [state, ppid, pgrp, session, ...]."""
    for entry in os.listdir("/proc"):
        stat = proc_file(entry, "stat") if entry.isdigit() else b""
        if stat:
            yield int(entry), stat[stat.rindex(b")") + 2 :].decode("ascii").split()


def group_members(pgid: int) -> list[str]:
    """Processes of the group `pgid` that are still alive, as "pid (state)" (zombies are not:
    nobody may reap them in a container whose init does not)."""
    return [
        f"{pid} ({fields[0]})"
        for pid, fields in process_stats()
        if int(fields[2]) == pgid and fields[0] != "Z"
    ]
