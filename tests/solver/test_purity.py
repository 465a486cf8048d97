"""The solver is pure: every solver module imports with Qt, pyqtgraph and OpenGL unimportable."""

import subprocess
import sys
from pathlib import Path

import solver

BLOCKER = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {'PySide6', 'pyqtgraph', 'OpenGL', 'defmove_gui', 'shiboken6'}:
            raise ImportError('solver must not import ' + name)
        return None
sys.meta_path.insert(0, Block())
import importlib, pkgutil, solver
for m in pkgutil.iter_modules(solver.__path__):
    importlib.import_module('solver.' + m.name)
leaked = [m for m in sys.modules if m.split('.')[0] in {'PySide6', 'pyqtgraph', 'OpenGL'}]
assert not leaked, leaked
print(len(list(pkgutil.iter_modules(solver.__path__))))
"""


def test_every_solver_module_imports_without_qt():
    out = subprocess.run(
        [sys.executable, "-c", BLOCKER], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    n_modules = len(list(Path(solver.__file__).parent.glob("*.py"))) - 1  # minus __init__
    assert int(out.stdout.strip()) == n_modules
