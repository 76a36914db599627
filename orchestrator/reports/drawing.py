"""Where a report's figures are drawn: one by one in this process, or side by side on a pool of
worker processes, each figure an independent task.

A figure task is a module-level function and its arguments, the small tables or the trace it
draws and the path it writes (never a whole study), so that a worker needs nothing else.
Both drawers have the same two calls: ``submit(function, *args)`` and ``wait()``, after which
every figure submitted is written or the first failure, in the order submitted, is raised.

- :class:`Inline` draws each figure as it is submitted: the one-process report
  (``report --workers 1``), and the drawer of every caller that gives none.
- :class:`FigurePool` draws them on worker processes (by default one per core). Workers are
  forked from this process when it runs no other thread (Linux), else started by a fork
  server that has imported the reports once; they ignore Ctrl-C, which is this process's to
  handle (it stops them at once), and leave when this process is gone. A task's exception is
  raised here (with the worker's traceback as its cause), and its warnings are issued here,
  in the order the tasks were submitted, so that the report's output stays deterministic.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from concurrent.futures import Future, ProcessPoolExecutor

PRELOAD = ["orchestrator.reports.writer"]     # what a fork server imports before it forks workers
_WARNINGS_SEEN: dict = {}                       # the registry of the warnings issued for the workers


def default_workers() -> int:
    """The cores this process may use."""
    if hasattr(os, "process_cpu_count"):
        return os.process_cpu_count() or 1
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


def drawer(workers: int | None = None) -> Inline | FigurePool:
    """The drawer for ``workers`` processes (None: one per core): Inline for one."""
    count = default_workers() if workers is None else workers
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise ValueError(f"the reports' workers must be a whole number >= 1, got {workers!r}")
    return Inline() if count == 1 else FigurePool(count)


class Inline:
    """Draws each figure when it is submitted, in this process."""

    def submit(self, function, *args, **kwargs):
        return function(*args, **kwargs)

    def wait(self) -> None:
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> bool:
        return False


INLINE = Inline()


class FigurePool:
    """Draws the figures submitted on ``workers`` worker processes, started at the first."""

    def __init__(self, workers: int):
        self.workers = workers
        self._executor: ProcessPoolExecutor | None = None
        self._futures: list[Future] = []

    def submit(self, function, *args, **kwargs) -> Future:
        future = self._pool().submit(_run, function, args, kwargs)
        self._futures.append(future)
        return future

    def wait(self) -> None:
        """Wait for every figure submitted; issue their warnings and raise the first failure,
        in the order they were submitted."""
        futures, self._futures = self._futures, []
        for future in futures:
            for message, category, filename, lineno in future.result():
                warnings.warn_explicit(message, category, filename, lineno, registry=_WARNINGS_SEEN)

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if self._executor is not None:
            executor, self._executor = self._executor, None
            if kind is None or issubclass(kind, Exception):
                # Done, or failed: the figures being drawn are finished (no half-written file),
                # those not started are dropped.
                executor.shutdown(wait=True, cancel_futures=True)
            else:
                _stop(executor)          # Ctrl-C: stop now
        return False

    def _pool(self) -> ProcessPoolExecutor:
        if self._executor is None:
            for stream in (sys.stdout, sys.stderr):     # a forked worker would write them again
                try:
                    stream.flush()
                except (AttributeError, OSError, ValueError):
                    pass
            self._executor = ProcessPoolExecutor(self.workers, mp_context=_context(),
                                                 initializer=_start_worker)
        return self._executor


def _context():
    """fork where it is safe (Linux, no other thread that could hold a lock the child needs),
    else a fork server that imports the reports once and forks every worker from there."""
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" in methods:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return context
    return multiprocessing.get_context("spawn")


def _start_worker() -> None:
    """A worker ignores Ctrl-C (the report's process stops it) and leaves when its parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _run(function, args, kwargs) -> list[tuple]:
    """Draw one figure in a worker; its warnings, to be issued by the report's process."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        function(*args, **kwargs)
    return [(str(w.message), w.category, w.filename, w.lineno) for w in caught]


def _stop(executor: ProcessPoolExecutor) -> None:
    """Stop the workers at once, dropping every figure not finished."""
    terminate = getattr(executor, "terminate_workers", None)      # Python 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(executor, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(5)
    executor.shutdown(wait=False, cancel_futures=True)


class Counted:
    """A drawer whose figures are counted on a progress (study/progress.py): each submitted one
    grows the total, each drawn one is counted done."""

    def __init__(self, drawer: Inline | FigurePool, progress):
        self.drawer, self.progress = drawer, progress

    def submit(self, function, *args, **kwargs):
        self.progress.grow(1)
        result = self.drawer.submit(function, *args, **kwargs)
        if isinstance(result, Future):      # a figure that failed is not counted as drawn
            result.add_done_callback(lambda done: done.exception() is None and self.progress.count(1))
        else:
            self.progress.count(1)
        return result

    def wait(self) -> None:
        self.drawer.wait()

    def __enter__(self):
        self.drawer.__enter__()
        return self

    def __exit__(self, *exc):
        return self.drawer.__exit__(*exc)
