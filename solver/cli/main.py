"""The `defmove` command line: info, apply, validate, batch, contacts, convert
(../shared/specs/cli.md).

Exit status 0 on success, 2 on bad input, 1 on an internal failure, 128 + the signal's number when
interrupted (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP). Messages name the file and the
place in it; no traceback unless DEFMOVE_DEBUG is set. Never imports Qt.

Signals are handled from this module's first lines on, before the heavy imports, in three phases:

- start-up (imports, argument parsing): nothing has been written, so the process says
  "interrupted" and exits at once;
- the command: the first signal unwinds it as a KeyboardInterrupt (an atomic write in progress
  drops its unnamed file, `batch` stops its workers and says which clips were written); a second
  one exits at once. Where the interrupt cannot unwind from where it lands (importlib's own
  functions, llvmlite, a finaliser or weakref callback) it is delivered again a moment later;
- once the command has its exit status (flushing, interpreter shutdown): signals are ignored, so
  that the status and the output the command reported stand.
"""

from __future__ import annotations

# Only what the interpreter has loaded already before the handlers are in place: `_signal` is
# the C module under `signal` (whose import, with its enums, takes a few milliseconds).
import os
import sys

try:
    import _signal
except ImportError:  # an interpreter without CPython's module: the wrapper has the same calls
    import signal as _signal

_SIGNALS = tuple(
    getattr(_signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(_signal, n)
)


class _State:
    def __init__(self) -> None:
        self.phase = "start"  # "start" | "command" | "done"
        self.pid: int | None = None  # the process that installed the handlers (not a worker)
        self.received: int | None = None  # the signal that interrupted the command
        self.previous: dict[int, object] = {}  # the handlers replaced, to restore
        self.unraisable_hook = None  # sys.unraisablehook replaced, to restore


_state = _State()


def _say(text: str) -> None:
    # os.write, not print: the handler may have interrupted a print to stderr.
    try:  # noqa: SIM105 - contextlib is not loaded yet at start-up
        os.write(2, f"defmove: {text}\n".encode())
    except OSError:  # stderr closed (a terminal that hung up)
        pass


def _on_signal(signum: int, frame) -> None:
    if os.getpid() != _state.pid:  # a forked batch worker before its initializer ran
        os._exit(128 + signum)
    if _state.phase == "done":
        return
    if _state.phase == "command" and _state.received is None:
        if _in_import_machinery(frame) or _in_llvmlite(frame):
            # Raised inside importlib's own functions, which the interpreter calls from C (a
            # module lock taken or released), the interrupt was once printed as a bare
            # traceback. Raised inside llvmlite, while the process compiles (Numba builds its
            # runtime's module at the first kernel call of every process, even with every
            # kernel cached), it was printed as "Exception ignored" and lost in a ctypes
            # callback, or left an object half made whose finaliser printed a traceback at
            # exit. Deliver it again a moment later, outside them.
            _deliver_later(signum)
            return
        _state.received = signum
        raise KeyboardInterrupt
    _say("interrupted again: stopped at once" if _state.received else "interrupted")
    os._exit(128 + (_state.received or signum))


def _in_import_machinery(frame) -> bool:
    """The interrupted frame is one of importlib's bootstrap functions."""
    return frame is not None and frame.f_code.co_filename.startswith("<frozen importlib")


_LLVMLITE = f"{os.sep}llvmlite{os.sep}"


def _in_llvmlite(frame) -> bool:
    """The interrupted frame, or one of its callers, is llvmlite's (LLVM's Python binding)."""
    while frame is not None:
        if _LLVMLITE in frame.f_code.co_filename:
            return True
        frame = getattr(frame, "f_back", None)
    return False


def _deliver_later(signum: int, seconds: float = 0.02) -> None:
    """Send `signum` to this process again after `seconds` (a timer thread)."""
    import threading

    pid = os.getpid()
    timer = threading.Timer(seconds, os.kill, (pid, signum))
    timer.daemon = True
    timer.start()


def _on_unraisable(unraisable) -> None:
    """sys.unraisablehook: an exception that a finaliser or a weakref callback raised, which
    Python can only print. Where it is the KeyboardInterrupt `_on_signal` raised (the signal
    came while such a callback ran: Numba's type-cache clean-up, which the garbage collector
    runs at any moment), the interrupt was printed as "Exception ignored" with a traceback and
    lost, and the command ran on; it is delivered again a moment later, in the command's code."""
    if (
        isinstance(unraisable.exc_value, KeyboardInterrupt)
        and _state.phase == "command"
        and _state.received is not None
    ):
        signum, _state.received = _state.received, None
        _deliver_later(signum)
        return
    (_state.unraisable_hook or sys.__unraisablehook__)(unraisable)


def install_signal_handlers() -> bool:
    """SIGINT, SIGTERM and SIGHUP handled as the module docstring says; True if installed now.

    A signal the caller ignores (`nohup`, a background job) stays ignored, and a handler someone
    else installed is kept. Only the main thread can install handlers: elsewhere, nothing.
    """
    if _state.pid == os.getpid():
        return False
    previous = {}
    try:
        for signum in _SIGNALS:
            current = _signal.getsignal(signum)
            if current == _signal.SIG_DFL or current is _signal.default_int_handler:
                _signal.signal(signum, _on_signal)
                previous[signum] = current
    except ValueError:  # not the main thread: the first replacement raised, nothing replaced
        return False
    _state.pid, _state.previous = os.getpid(), previous
    _state.phase, _state.received = "start", None
    _state.unraisable_hook, sys.unraisablehook = sys.unraisablehook, _on_unraisable
    return True


def restore_signal_handlers() -> None:
    for signum, handler in _state.previous.items():
        _signal.signal(signum, handler)
    if _state.unraisable_hook is not None:
        sys.unraisablehook, _state.unraisable_hook = _state.unraisable_hook, None
    _state.pid, _state.previous = None, {}


def was_interrupted() -> bool:
    """A signal has interrupted the command (whatever exception it became)."""
    return _state.received is not None


def interrupted_status() -> int:
    """The exit status of a command interrupted by a signal: 128 + its number (130: Ctrl-C)."""
    return 128 + (_state.received or _signal.SIGINT)


def _launched_as_program() -> bool:
    """The process is the command: `defmove` (the console script) or `python -m solver.cli`."""
    main_module = sys.modules.get("__main__")
    spec = getattr(main_module, "__spec__", None)
    if spec is not None and spec.name in ("solver.cli.__main__", "solver.cli.main"):
        return True
    path = getattr(main_module, "__file__", None) or (sys.argv[0] if sys.argv else "")
    return os.path.basename(path or "").split(".")[0] in ("defmove", "defmove-script")


if __name__ != "__main__" and _launched_as_program():
    install_signal_handlers()

import argparse  # noqa: E402 - after the handlers: a signal during these imports is handled
import contextlib  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import traceback  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from solver.errors import InputError  # noqa: E402

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
CLIP_UNIT_CHOICES = ("auto", "m", "cm", "mm", "in", "cmu")
UP_CHOICES = ("auto", "x", "y", "z", "-x", "-y", "-z")
_UP_HELP = "the clip's up axis when detection guesses wrong (default: detected from the motion)"
_UNITS_HELP = "the clip's length unit when detection guesses wrong (default: detected)"
_EXT = ".bvh, .glb (binary glTF) or .gltf (glTF JSON, buffer embedded); glTF is metres, Y up"
_PLANT_HELP = "detect the clip's foot contacts and plant them at priority 1, above the set"


class _Parser(argparse.ArgumentParser):
    """argparse's parser, its errors one line as every other error of the command (argparse
    prints the usage block first), exit status 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _at_least_one(text: str) -> int:
    """An argument that counts something there must be one of at least (argparse's type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _clip_options(p: argparse.ArgumentParser, *unit_flags: str) -> None:
    """--clip-units (and its older spellings) and --up, as the contract shares them."""
    p.add_argument(
        *unit_flags, dest="clip_units", choices=CLIP_UNIT_CHOICES, default="auto", help=_UNITS_HELP
    )
    p.add_argument("--up", choices=UP_CHOICES, default="auto", help=_UP_HELP)


def _plant_options(p: argparse.ArgumentParser) -> None:
    """`contacts`' detection options, for --plant-feet (solver.contacts.cli)."""
    from solver.contacts.cli import add_threshold_arguments

    add_threshold_arguments(p.add_argument_group("foot contacts, with --plant-feet"))


log = logging.getLogger("defmove")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="defmove",
        description="DefMove batch tools: inspect clips, apply constraint sets by prioritized IK.",
    )
    p.add_argument("--verbose", "-v", action="store_true", help="log what happens")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    info = sub.add_parser("info", help="skeleton and clip summary")
    info.add_argument("clip", metavar="CLIP.bvh")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    _clip_options(info, "--clip-units", "--units")

    apply = sub.add_parser("apply", help="apply a constraint set to a clip")
    apply.add_argument("clip", metavar="CLIP.bvh")
    apply.add_argument("set", metavar="SET.json")
    apply.add_argument(
        "-o", "--output", required=True, metavar="OUT.bvh", help="the format by extension: " + _EXT
    )
    apply.add_argument("--report", metavar="REPORT.json", help="write per-frame errors as JSON")
    _clip_options(apply, "--clip-units")
    apply.add_argument("--plant-feet", action="store_true", help=_PLANT_HELP)
    _plant_options(apply)
    apply.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show the solve's and the writing's progress on stderr (default: when stderr is a "
        "terminal)",
    )

    batch = sub.add_parser("batch", help="apply a constraint set to many clips in parallel")
    batch.add_argument("set", metavar="SET.json")
    batch.add_argument("clips", nargs="+", metavar="CLIP.bvh")
    batch.add_argument("-o", "--output-dir", required=True, metavar="OUTDIR")
    batch.add_argument(
        "--jobs", "-j", type=_at_least_one, default=None, help="parallel processes (default: cores)"
    )
    _clip_options(batch, "--clip-units")
    batch.add_argument("--reports", action="store_true", help="also write OUTDIR/NAME.report.json")
    batch.add_argument(
        "--format", choices=("bvh", "glb", "gltf"), default="bvh", help="output format (bvh)"
    )
    batch.add_argument("--plant-feet", action="store_true", help=_PLANT_HELP)
    _plant_options(batch)
    from solver.cli.cluster import add_arguments as cluster_arguments  # --cluster, --scheduler

    cluster_arguments(batch)

    validate = sub.add_parser("validate", help="check a constraint set (against a clip)")
    validate.add_argument("set", metavar="SET.json")
    validate.add_argument("--clip", metavar="CLIP.bvh")

    contacts = sub.add_parser("contacts", help="detect foot contacts, write the set planting them")
    contacts.add_argument("clip", metavar="CLIP.bvh")
    from solver.contacts.cli import add_arguments as contacts_arguments

    contacts_arguments(contacts)
    _clip_options(contacts, "--clip-units")

    convert = sub.add_parser("convert", help="write a clip unchanged in another format")
    convert.add_argument("clip", metavar="CLIP.bvh")
    convert.add_argument(
        "-o", "--output", required=True, metavar="OUT.glb", help="the format by extension: " + _EXT
    )
    _clip_options(convert, "--clip-units")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns its exit status (argparse's own errors exit 2 by SystemExit).

    Called by the program, the signal handlers stay installed until the process ends; called
    from other code, the handlers it had are restored on return.
    """
    installed_here = install_signal_handlers()
    try:
        try:
            status = _run(argv)
            _state.phase = "done"
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: an atomic write in progress left nothing
            print("defmove: interrupted", file=sys.stderr)
            status = interrupted_status()
    finally:
        _state.phase = "done"
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more to say
                stream.flush()
        if installed_here and not _launched_as_program():
            restore_signal_handlers()
        elif _state.pid == os.getpid():
            # The process ends now: ignore these signals through the interpreter's shutdown
            # (which resets Python-level handlers to the default action, but not SIG_IGN).
            for signum in _state.previous:
                _signal.signal(signum, _signal.SIG_IGN)
    return status


def _signed_up(argv: list[str]) -> list[str]:
    """`--up -y` as `--up=-y`: argparse reads a value that starts with "-" as an option."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] == "--up" and arg.lower() in ("-x", "-y", "-z"):
            out[-1] = f"--up={arg}"
        else:
            out.append(arg)
    return out


def _run(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(_signed_up(sys.argv[1:] if argv is None else list(argv)))
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="defmove: %(message)s",
    )
    _state.phase = "command"
    try:
        from solver.cli import commands

        command = {
            "info": commands.run_info,
            "apply": commands.run_apply,
            "batch": commands.run_batch,
            "validate": commands.run_validate,
            "contacts": commands.run_contacts,
            "convert": commands.run_convert,
        }[args.command]
        return command(args)
    except BrokenPipeError:  # `defmove info ... | head`: the reader has all it wanted
        _quiet_stdout()
        return EXIT_OK
    except Exception as exc:
        if was_interrupted():  # the signal's KeyboardInterrupt, turned into another error by a
            raise KeyboardInterrupt from None  # library (numpy's import makes it ImportError)
        return _failed(exc)


def _quiet_stdout() -> None:
    """stdout's reader went away: point stdout at /dev/null so that nothing more written (the
    interpreter's last flush included) raises BrokenPipeError again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real stdout: nothing to quiet
        pass


def _failed(exc: Exception) -> int:
    """Say what went wrong, without a bare traceback; the exit status."""
    if isinstance(exc, InputError):
        print(f"defmove: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"defmove: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
    if os.environ.get("DEFMOVE_DEBUG"):
        traceback.print_exception(exc)
    else:
        print("defmove: set DEFMOVE_DEBUG=1 to see the traceback", file=sys.stderr)
    return EXIT_INTERNAL


def print_json(obj) -> None:
    # ASCII escapes: valid JSON whatever the terminal's or pipe's encoding (names may be any text).
    json.dump(obj, sys.stdout, indent=1, ensure_ascii=True)
    sys.stdout.write("\n")


if __name__ == "__main__":  # python -m solver.cli.main: run the module the commands import
    from solver.cli.main import main as _main

    sys.exit(_main())
