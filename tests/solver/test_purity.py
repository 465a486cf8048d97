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
# __main__ modules run the command when imported: they only call solver.cli.main.
names = [m.name for m in pkgutil.walk_packages(solver.__path__, 'solver.')
         if not m.name.endswith('.__main__')]
for name in names:
    importlib.import_module(name)
leaked = [m for m in sys.modules if m.split('.')[0] in {'PySide6', 'pyqtgraph', 'OpenGL'}]
assert not leaked, leaked
print(len(names))
"""


def test_every_solver_module_imports_without_qt():
    out = subprocess.run(
        [sys.executable, "-c", BLOCKER], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    top = Path(solver.__file__).parent
    # Every module and subpackage below solver/ (walk_packages does not list the top __init__).
    n_modules = len([p for p in top.rglob("*.py") if p.name != "__main__.py"]) - 1
    assert int(out.stdout.strip()) == n_modules
