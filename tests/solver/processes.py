"""The processes of this machine as the process tests see them, read from /proc (Linux)."""

from __future__ import annotations

import os
import subprocess
import sys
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


def run_python(script: str, *args, timeout: float | None = None) -> subprocess.CompletedProcess:
    """`script` run by this Python (`python -c`) with `args` as its argv, its output captured
    as text (a command run with part of it patched)."""
    return subprocess.run(
        [sys.executable, "-c", script, *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
    )
