"""The bundle's one entry point, frozen into both executables of the folder (see
packaging/defmove.spec): `defmove-gui` starts the editor, `defmove` the command line, by the name
it was started as.

Before either starts:
- Numba's on-disk cache goes to a folder the user can write (the bundle's own folder may not be
  writable): `$NUMBA_CACHE_DIR` if set, else `$XDG_CACHE_HOME/defmove/numba` (`~/.cache/...`).
  The kernels' sources ship beside the frozen modules (the spec collects `solver` as `pyz+py`),
  so Numba's user-provided cache locator can stamp them.
- `EXE -c CODE` runs CODE, as `python -c` would: `solver.ik.kernels.warm_up(in_subprocess=True)`
  compiles the kernels in a child process started as `sys.executable -c ...`, and in the bundle
  `sys.executable` is this executable.
- `multiprocessing.freeze_support()` serves the batch's worker processes.
"""

import multiprocessing
import os
import sys


def _numba_cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "defmove", "numba")


def main() -> int:
    multiprocessing.freeze_support()
    os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
    if len(sys.argv) >= 3 and sys.argv[1] == "-c":
        code, sys.argv = sys.argv[2], ["-c", *sys.argv[3:]]
        exec(compile(code, "<string>", "exec"), {"__name__": "__main__"})
        return 0
    name = os.path.basename(sys.argv[0])
    if name.startswith("defmove-gui"):
        from defmove_gui.app import main as gui_main

        return gui_main(sys.argv[1:])
    from solver.cli.main import main as cli_main

    return cli_main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
