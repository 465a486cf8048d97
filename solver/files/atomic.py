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

`atomic_write_files` writes several files all or none: each is written and flushed first (the
step that runs out of space or finds a folder read-only), and only then are they named, so a
failure to write any of them leaves every existing output as it was (an edited clip and its
report). A temporary name is the target's name, cut to fit the system's limit on a name's
length, with a random part: a target whose name is near the limit can still be replaced. A
target that is a symlink is written through: the file it points to is replaced, the link kept.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

# Held while an output has a temporary name: whoever ends the process from another thread (the
# batch workers' parent-death watchdog) takes it first, so that no temporary name is left behind.
PUBLISH_LOCK = threading.RLock()

_DEFERRED = frozenset(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
# errno values by which open(O_TMPFILE) says the kernel or the file system does not support it.
_NO_TMPFILE = {errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL, errno.ENOSYS}
# The longest file name (bytes) Linux, macOS and Windows file systems all take.
NAME_MAX = 255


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
    atomic_write_files([(path, chunks)])


def atomic_write_files(writes: Sequence[tuple[str | os.PathLike[str], Iterable[bytes]]]) -> None:
    """Write each (path, chunks) of `writes` as `atomic_write_chunks` does, all or none: every
    file is complete and flushed before the first is named. A failure while writing any of them
    (no space, a read-only folder, an exception from its chunks) leaves every target as it was;
    an `OSError` then names the path it was writing as given (`filename`: a symlink's own name,
    not the file it resolves to). Only a failure of the naming itself (a rename in a folder just
    written to) could leave the targets named before it."""
    staged: list[_Staged] = []
    # A named temporary file is written with the signals deferred until it is renamed or
    # removed: a signal's default action (SIGTERM) would otherwise leave its name behind.
    with contextlib.ExitStack() as named_deferral:
        try:
            for path, chunks in writes:
                staged.append(_stage(path, chunks, named_deferral))
            with signals_deferred():
                for item in staged:
                    item.publish()
        finally:
            for item in staged:
                item.discard()


class _Staged:
    """A complete, flushed file waiting for its target's name: unnamed (`fd`) or under a
    temporary name in the target's folder (`temporary`). `given` is the path as the caller
    spelt it (a symlink's own name), the one an error names."""

    def __init__(
        self, target: Path, given: str, fd: int | None = None, temporary: str | None = None
    ):
        self.target, self.given, self.fd, self.temporary = target, given, fd, temporary

    def publish(self) -> None:
        try:
            self._name_it()
        except OSError as exc:
            raise _naming(exc, self.given) from exc

    def _name_it(self) -> None:
        if self.fd is not None:
            dir_fd = os.open(self.target.parent, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            try:
                _link_over(self.fd, self.target.name, dir_fd)
            finally:
                os.close(dir_fd)
        else:
            os.replace(self.temporary, self.target)
            self.temporary = None

    def discard(self) -> None:
        """Close the unnamed file (the kernel frees it) or remove a temporary name left."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.temporary is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.temporary)
            self.temporary = None


def _naming(exc: OSError, given: str) -> OSError:
    """`exc` naming `given`: the user typed a symlink's name, not the file it resolves to."""
    return OSError(exc.errno, exc.strerror, given)


def _stage(
    path: str | os.PathLike[str], chunks: Iterable[bytes], named_deferral: contextlib.ExitStack
) -> _Staged:
    """Write `chunks` into a new file beside `path`'s target, flushed, the target's mode given;
    a named one with the signals deferred on `named_deferral` (left deferred until the caller
    is done). An `OSError` names `path` as given."""
    given = os.fspath(path)
    target = Path(os.path.realpath(given))  # through a symlink: the link stays
    folder = target.parent
    try:
        fd = _open_unnamed(folder)
        if fd is None:
            named_deferral.enter_context(signals_deferred())
            return _stage_named(target, given, folder, chunks)
        staged = _Staged(target, given, fd=fd)
        try:
            for chunk in chunks:
                _write_all(fd, chunk)
            with contextlib.suppress(FileNotFoundError):
                os.fchmod(fd, target.stat().st_mode & 0o777)  # an existing output keeps its mode
            os.fsync(fd)
        except BaseException:
            staged.discard()
            raise
        return staged
    except OSError as exc:
        raise _naming(exc, given) from exc


def _stage_named(target: Path, given: str, folder: Path, chunks: Iterable[bytes]) -> _Staged:
    """`_stage` under a temporary name (the caller has deferred the signals)."""
    prefix = _temporary_prefix(target.name, len(".tmp") + 8)  # mkstemp adds 8 characters
    fd, tmp_name = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=folder)
    staged = _Staged(target, given, temporary=tmp_name)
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
    except BaseException:
        staged.discard()
        raise
    return staged


def _temporary_prefix(name: str, tail: int) -> str:
    """ ".name." cut (at a character) so that the prefix and `tail` more bytes fit NAME_MAX."""
    room = NAME_MAX - tail - 2
    cut = os.fsencode(name)[:room]
    while cut and os.fsdecode(cut) != name[: len(os.fsdecode(cut))]:
        cut = cut[:-1]  # a multi-byte character cut in the middle
    return f".{os.fsdecode(cut)}."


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
    prefix = _temporary_prefix(name, len(".tmp") + 8)
    for _ in range(100):
        temporary = f"{prefix}{secrets.token_hex(4)}.tmp"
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


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
