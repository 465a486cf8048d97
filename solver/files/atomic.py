"""Atomic writes: the data goes to a file in the target's folder that has no name, or only a
temporary one, until it is complete and flushed; then it replaces the target in one rename.

An interrupted or failed write leaves no partial file and never touches an existing output: the
target is the old file or the new complete one at every moment.

- Linux: the file is opened unnamed (``O_TMPFILE``) and written; a process killed at any moment
  of the write, even by SIGKILL, leaves nothing behind (the kernel frees a file without a name).
  Once complete it is linked in: straight under the target's name when there is none yet,
  otherwise under a temporary name renamed over the target at once. Those last two steps run
  inside `signals_deferred`: SIGINT, SIGTERM and SIGHUP wait until they are done. Only a SIGKILL
  that lands between them (two system calls, microseconds) can leave the temporary name.
- Elsewhere, or on a file system without ``O_TMPFILE``: a named temporary file (``mkstemp``)
  written, flushed and renamed entirely inside `signals_deferred`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path

# Held while an output has a temporary name: whoever ends the process from another thread (the
# batch workers' parent-death watchdog) takes it first, so that no temporary name is left behind.
PUBLISH_LOCK = threading.RLock()

_DEFERRED = frozenset(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
# errno values by which open(O_TMPFILE) says the kernel or the file system does not support it.
_NO_TMPFILE = {errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL, errno.ENOSYS}


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """Block SIGINT, SIGTERM and SIGHUP in this thread for the body (threads started meanwhile
    inherit the block). A signal that arrives meanwhile is delivered when the body ends: a
    default action (a batch worker's SIGTERM) ends the process then, a Python handler runs."""
    if not hasattr(signal, "pthread_sigmask"):  # Windows: no POSIX signals to block
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """`signals_blocked`, holding `PUBLISH_LOCK`: what an output's naming steps run in."""
    with PUBLISH_LOCK, signals_blocked():
        yield


def _new_lock_in_child() -> None:
    # A fork while another thread held the lock would leave the child's copy held forever.
    global PUBLISH_LOCK
    PUBLISH_LOCK = threading.RLock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock_in_child)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` atomically (see the module docstring)."""
    atomic_write_chunks(path, (data,))


def atomic_write_chunks(path: str | os.PathLike[str], chunks: Iterable[bytes]) -> None:
    """Write the concatenation of `chunks` to `path` atomically, one chunk at a time (the whole
    is never held in memory). An exception raised while `chunks` is iterated, or an interrupt,
    leaves nothing behind and any existing file untouched, as a failed write does."""
    target = Path(path)
    folder = target.parent
    fd = _open_unnamed(folder)
    if fd is None:
        _write_named_temporary(target, folder, chunks)
        return
    try:
        for chunk in chunks:
            _write_all(fd, chunk)
        with contextlib.suppress(FileNotFoundError):
            os.fchmod(fd, target.stat().st_mode & 0o777)  # an existing output keeps its mode
        os.fsync(fd)
        dir_fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:
            with signals_deferred():
                _link_over(fd, target.name, dir_fd)
        finally:
            os.close(dir_fd)
    finally:
        os.close(fd)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically, encoded as `encoding`, newlines left as given."""
    atomic_write_bytes(path, text.encode(encoding))


def _open_unnamed(folder: Path) -> int | None:
    """An unnamed file open for writing in `folder` (mode 0o666 less the umask), or None where
    the system cannot make one."""
    flag = getattr(os, "O_TMPFILE", 0)
    if not flag or not os.path.isdir("/proc/self/fd"):  # linking it in goes through /proc
        return None
    try:
        return os.open(folder, flag | os.O_WRONLY | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        if exc.errno in _NO_TMPFILE:
            return None
        raise


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _link_over(fd: int, name: str, dir_fd: int) -> None:
    """Give the complete unnamed file `fd` the name `name` in the folder `dir_fd`, replacing any
    file there. (linkat through /proc with AT_SYMLINK_FOLLOW: os.link passes the flag only when
    given a folder descriptor.)"""
    source = f"/proc/self/fd/{fd}"
    try:  # no file there yet: named in one step
        os.link(source, name, dst_dir_fd=dir_fd, follow_symlinks=True)
        return
    except FileExistsError:
        pass
    for _ in range(100):
        temporary = f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            os.link(source, temporary, dst_dir_fd=dir_fd, follow_symlinks=True)
            break
        except FileExistsError:
            continue
    else:
        raise FileExistsError(errno.EEXIST, "no free temporary name", name)
    try:
        os.replace(temporary, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary, dir_fd=dir_fd)
        raise


def _write_named_temporary(target: Path, folder: Path, chunks: Iterable[bytes]) -> None:
    with signals_deferred():
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "wb") as tmp:
                for chunk in chunks:
                    tmp.write(chunk)
                tmp.flush()
                os.fsync(tmp.fileno())
            if target.exists():
                os.chmod(tmp_name, target.stat().st_mode & 0o777)
            else:
                os.chmod(tmp_name, 0o666 & ~_current_umask())
            os.replace(tmp_name, target)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp_name)
            raise


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
