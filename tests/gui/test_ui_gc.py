"""Cycles are collected in the UI thread only (defmove_gui.ui_gc): a worker thread that
collected a closed window's widgets ran their destructors there and deadlocked with the UI."""

from __future__ import annotations

import gc
import threading
import weakref


class _Cycle:
    def __init__(self, seen: list[str]) -> None:
        self.me = self  # only the cyclic collector frees it
        weakref.finalize(self, lambda: seen.append(threading.current_thread().name))


def test_a_window_turns_automatic_collection_off_and_collects_on_the_ui_thread(make_window, qtbot):
    make_window()
    assert not gc.isenabled()
    seen: list[str] = []
    _Cycle(seen)
    done = threading.Event()

    def worker() -> None:  # allocates well past gen 0's threshold: no collection here
        junk = [[] for _ in range(20 * gc.get_threshold()[0])]
        del junk
        done.set()

    t = threading.Thread(target=worker, name="allocating worker")
    t.start()
    t.join()
    assert done.is_set() and seen == []  # nothing collected in the worker
    for _ in range(3):  # counts above the threshold for the UI thread's timer
        _ = [[] for _ in range(gc.get_threshold()[0] + 10)]
    qtbot.waitUntil(lambda: seen != [], timeout=5000)
    assert seen == [threading.main_thread().name]
