# PyInstaller spec of DefMove's one-folder application (built by scripts/bundle):
#   dist/defmove/defmove-gui   the editor
#   dist/defmove/defmove       the command line
#   dist/defmove/_internal/    the libraries both share (Python, numpy, scipy, Numba/llvmlite, Qt
#                              with its xcb platform plugin), the resources (defmove_resources/)
# Both executables are frozen from one analysis of packaging/launcher.py, which picks the editor
# or the command line by the name it is started as; they are the same file twice, so that Numba's
# cache (stamped with the executable's content) serves both.
# ruff: noqa
import os
from pathlib import Path

REPO = Path(SPECPATH).resolve().parent

# `defmove_resources` is the folder resources/ (pyproject's package-dir): a link under the work
# folder lets the analysis import it by its package name from this source tree.
pkgsrc = Path(workpath) / "pkgsrc"
pkgsrc.mkdir(parents=True, exist_ok=True)
link = pkgsrc / "defmove_resources"
if link.is_symlink() or link.exists():
    link.unlink()
link.symlink_to(REPO / "resources", target_is_directory=True)

datas = [
    (str(p), "defmove_resources")
    for p in sorted((REPO / "resources").iterdir())
    if p.suffix in {".bvh", ".json", ".md"}
]
datas += [(str(p), "defmove_resources/icons") for p in sorted((REPO / "resources/icons").glob("*"))]

a = Analysis(
    [str(REPO / "packaging" / "launcher.py")],
    pathex=[str(REPO), str(pkgsrc)],
    datas=datas,
    # imported by name at run time, not by an import statement the analysis sees
    hiddenimports=["solver.ik.warmup"],
    # Not the application's: test and development tools, and what optional imports of the
    # libraries would drag in (scipy's array-API helpers import dask, which brings distributed,
    # zmq, tornado, pandas...; pygments brings Pillow). The cluster extra (dask) is left out.
    excludes=[
        "tkinter", "matplotlib", "IPython", "pytest", "hypothesis", "atheris", "placo",
        "dask", "distributed", "pandas", "zmq", "tornado", "bokeh", "PIL", "pygments",
    ],
    # The solver is imported from its .py files (not the archive), so that the Numba kernels'
    # code objects carry the real, absolute path of kernels.py: Numba's cache locators only take
    # NUMBA_CACHE_DIR for a function whose source file exists (frozen in the archive, its path is
    # relative and the cache falls back to Numba's user-wide folder, ~/.cache/numba).
    module_collection_mode={"solver": "py"},
    noarchive=False,
)
# Qt's GTK platform theme would load the desktop's GTK against the bundle's copies of some of its
# libraries (GTK itself is not bundled); the translations are unused (the editor is English).
DROP = ("PySide6/Qt/plugins/platformthemes/libqgtk3.so", "PySide6/Qt/translations/")
a.binaries = [b for b in a.binaries if not b[0].startswith(DROP)]
a.datas = [d for d in a.datas if not d[0].startswith(DROP)]

pyz = PYZ(a.pure)


def executable(name):
    return EXE(
        pyz,
        a.scripts,
        [],
        exclude_binaries=True,
        name=name,
        console=True,
        strip=False,
        upx=False,
    )


coll = COLLECT(
    executable("defmove-gui"),
    executable("defmove"),
    a.binaries,
    a.datas,
    strip=False,
    upx=False,
    name="defmove",
)
