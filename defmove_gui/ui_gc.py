"""Python's cyclic garbage collector, run in the UI thread only.

Python collects cycles in whichever thread allocates when a generation's threshold is crossed.
When that is a worker thread (the solver's, the preview's) and the garbage holds Qt objects of
the UI (a closed window's widgets, say), their C++ destructors run in that thread: a QObject's
destructor takes Qt's signal-slot lock, then wants the GIL for PySide's overrides, while the UI
thread holds the GIL and waits for the same lock in a destructor of its own. The editor hung
that way in the test suite (found with py-spy and gdb on a stuck run). So automatic collection
is off and the UI thread collects on a timer (pyqtgraph's GarbageCollector, made for this)."""

from __future__ import annotations

import gc

_collector = None


def collect_in_ui_thread() -> None:
    """Turn automatic collection off and collect on a 0.5 s timer of the calling (UI) thread's
    event loop; again after a caller turned it back on (the tests do between windows)."""
    global _collector
    if _collector is None:
        from pyqtgraph.util.garbage_collector import GarbageCollector

        _collector = GarbageCollector(interval=0.5)
    gc.disable()
