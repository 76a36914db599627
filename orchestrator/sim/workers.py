"""A process pool that survives its tasks: a concurrent.futures.Executor whose workers
may crash or hang inside native code without taking the caller down.

Each worker is a separate process. A task whose worker dies (a crash in the FMU, or the
worker killed from outside) is run again on a fresh worker, up to `max_attempts` times in
all; only then does it fail with WorkerLost, so a worker lost by accident changes no
result. A task that runs past the pool's time limit (a hang) fails with WorkerLost at
once: a rerun would hang again. Workers run an initializer once, so expensive state (the
loaded FMU, parsed terrain tables) lives as long as the worker. Workers ignore SIGINT:
Ctrl-C reaches the caller, which stops them.

A running task may tell its caller how far it got (`note`, e.g. the rides done): the
pool hands each note to the listener given at `submit_noted`, in its dispatcher thread.
"""
from __future__ import annotations

import collections
import contextlib
import itertools
import multiprocessing
import os
import signal
import threading
import time
import traceback
from concurrent.futures import CancelledError, Executor, Future
from dataclasses import dataclass, field
from multiprocessing.connection import wait


class WorkerLost(RuntimeError):
    """The worker running a task died too often or exceeded the time limit."""


class WorkerStartFailed(RuntimeError):
    """A worker could not start (its initializer failed): no task can run."""


class WorkerDiedStarting(WorkerStartFailed):
    """A worker process died before it was ready (killed, or crashed in the initializer)."""


NOTE = "note"          # in a worker's reply, in place of ok: a note, the task still runs
_send_note = None      # in a worker, while a task runs: sends a note of that task


def note(value) -> None:
    """Tell the pool owner something about the running task; nothing outside a pool's
    worker (a task run in place, or on Dask)."""
    if _send_note is not None:
        _send_note(value)


def _worker_main(connection, initializer, initargs):
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C is the pool owner's to handle
    try:
        if initializer is not None:
            initializer(*initargs)
        ready = None
    except BaseException as error:
        ready = f"{type(error).__name__}: {error}"
    try:
        connection.send(ready)               # None: ready
    except OSError:                          # the pool (a killed study) is gone: leave quietly
        return
    if ready is not None:
        return
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):          # the pool (or its process) is gone
            return
        if message is None:
            return
        try:
            connection.send(_run_task(connection, *message))
        except OSError:                      # the pool went away while this task ran
            return


def _run_task(connection, task_id, fn, args, kwargs) -> tuple:
    """The reply to a task: (task_id, ok, its result or error); its notes are sent meanwhile."""
    global _send_note
    _send_note = lambda value: connection.send((task_id, NOTE, value))    # noqa: E731
    try:
        return task_id, True, fn(*args, **kwargs)
    except BaseException as error:       # report it; the worker stays usable
        return task_id, False, RuntimeError(f"{type(error).__name__}: {error}\n{traceback.format_exc()}")
    finally:
        _send_note = None


@dataclass
class _Task:
    task_id: int
    fn: object
    args: tuple
    kwargs: dict
    future: Future
    exit_codes: list = field(default_factory=list)   # of the workers that died running it
    on_note: object = None                           # called with each note the task sends

    def drop(self) -> None:
        """Resolve the future as cancelled, also when it had already started."""
        if not self.future.cancel():
            self.future.set_exception(CancelledError())


class _Worker:
    def __init__(self, context, initializer, initargs):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, initializer, initargs),
                                       daemon=True)
        self.process.start()
        child.close()
        self.task: _Task | None = None      # while busy
        self.deadline = None
        self._await_ready()

    def _await_ready(self):
        try:
            problem = self.connection.recv()
        except (EOFError, OSError):
            self.process.join()
            self.stop(kill=True)
            raise WorkerDiedStarting(f"the worker process exited with code {self.process.exitcode} "
                                     f"while starting")
        if problem is not None:
            self.stop(kill=True)
            raise WorkerStartFailed(problem)

    def stop(self, kill=False):
        if kill:
            self.process.kill()
        else:
            try:
                self.connection.send(None)
            except OSError:
                pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


class GuardedPool(Executor):
    """Executor over worker processes with a per-task time limit (None: no limit).

    max_workers: None for one per core, else at least 1. max_attempts: how many workers
    a task may kill before it fails with WorkerLost."""

    def __init__(self, max_workers: int | None = None, initializer=None, initargs=(),
                 task_timeout: float | None = None, start_method: str = "spawn",
                 max_attempts: int = 3):
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"a pool needs at least 1 worker, got {max_workers}")
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be at least 1, got {max_attempts}")
        self._context = multiprocessing.get_context(start_method)
        self._initializer, self._initargs = initializer, initargs
        self.task_timeout = task_timeout
        self.max_attempts = max_attempts
        self.max_workers = max_workers or os.cpu_count() or 1
        self._pending: collections.deque[_Task] = collections.deque()
        self._lock = threading.Lock()
        self._ids = itertools.count()
        self._wake_reader, self._wake_writer = self._context.Pipe(duplex=False)
        self._closing = False
        self._abandoning = False           # stop the running tasks too
        self._workers = [self._spawn() for _ in range(self.max_workers)]
        self._thread = threading.Thread(target=self._dispatch, daemon=True)
        self._thread.start()

    def _spawn(self) -> _Worker:
        """A ready worker; a start killed from outside is tried again."""
        for attempt in range(1, self.max_attempts + 1):
            try:
                return _Worker(self._context, self._initializer, self._initargs)
            except WorkerDiedStarting:
                if attempt == self.max_attempts:
                    raise

    def submit(self, fn, /, *args, **kwargs) -> Future:
        return self.submit_noted(None, fn, *args, **kwargs)

    def submit_noted(self, on_note, fn, /, *args, **kwargs) -> Future:
        """submit, with on_note(value) called (in the dispatcher thread) for each note the task
        sends; a task run again after a lost worker sends its notes again."""
        future = Future()
        with self._lock:
            if self._closing:
                raise RuntimeError("cannot submit to a pool that is shut down")
            self._pending.append(_Task(next(self._ids), fn, args, kwargs, future, on_note=on_note))
        self._wake_writer.send(b"")
        return future

    def shutdown(self, wait=True, *, cancel_futures=False, stop_running=False):
        """stop_running: kill the workers now; their tasks are cancelled (implies cancel_futures)."""
        with self._lock:
            self._closing = True
            self._abandoning = self._abandoning or stop_running
            if cancel_futures or stop_running:
                while self._pending:
                    self._pending.popleft().drop()
        self._wake_writer.send(b"")
        if wait:
            self._thread.join()

    def __exit__(self, exc_type, exc, traceback):
        # Leaving on an error (Ctrl-C, a failed study): nobody will read the results, so
        # drop the queue and stop the running tasks at once.
        self.shutdown(wait=True, stop_running=exc_type is not None)
        return False

    # ---- the dispatcher thread ---------------------------------------------------------

    def _dispatch(self):
        while True:
            self._assign()
            busy = [w for w in self._workers if w.task]
            with self._lock:
                if self._abandoning or (self._closing and not busy and not self._pending):
                    break
            timeout = None
            deadlines = [w.deadline for w in busy if w.deadline is not None]
            if deadlines:
                timeout = max(0.0, min(deadlines) - time.monotonic())
            ready = wait([self._wake_reader] + [w.connection for w in busy]
                         + [w.process.sentinel for w in busy], timeout)
            if self._wake_reader in ready:
                while self._wake_reader.poll():
                    self._wake_reader.recv()
            for worker in busy:
                self._collect(worker, ready)
        for worker in self._workers:
            if worker.task:
                worker.task.drop()
            worker.stop(kill=self._abandoning)

    def _assign(self):
        while True:
            worker = next((w for w in self._workers if not w.task), None)
            if worker is None:
                return
            with self._lock:
                if not self._pending or self._abandoning:
                    return
                task = self._pending.popleft()
            if not task.future.running() and not task.future.set_running_or_notify_cancel():
                continue
            try:
                worker.connection.send((task.task_id, task.fn, task.args, task.kwargs))
            except OSError:                   # the worker died while idle: not the task's fault
                self._requeue(task)
                self._retire(worker)
                continue
            worker.task = task
            worker.deadline = None if self.task_timeout is None else time.monotonic() + self.task_timeout

    def _collect(self, worker: _Worker, ready):
        task = worker.task
        if worker.connection in ready:
            try:
                _, ok, value = worker.connection.recv()
            except (EOFError, OSError):
                pass
            else:
                if ok != NOTE:
                    worker.task = worker.deadline = None
                    (task.future.set_result if ok else task.future.set_exception)(value)
                    return
                self._hand_note(task, value)
                ready = ()       # the worker is well; a noisy task keeps its time limit all the same
        if worker.connection in ready or worker.process.sentinel in ready:
            worker.process.join(timeout=1)
            self._worker_died(worker, task)
        elif worker.deadline is not None and time.monotonic() >= worker.deadline:
            task.future.set_exception(WorkerLost(
                f"the task exceeded the wall-clock limit of {self.task_timeout:g} s"))
            self._retire(worker)

    @staticmethod
    def _hand_note(task: _Task, value) -> None:
        """A listener that fails is dropped, with its traceback: a note must not stop the pool
        (nor its traceback, when stderr is gone)."""
        if task.on_note is None:
            return
        try:
            task.on_note(value)
        except Exception:
            task.on_note = None
            with contextlib.suppress(OSError):
                traceback.print_exc()

    def _worker_died(self, worker: _Worker, task: _Task):
        """Run the task again on a fresh worker, unless it has killed max_attempts of them."""
        task.exit_codes.append(worker.process.exitcode)
        if len(task.exit_codes) < self.max_attempts:
            self._requeue(task)
        else:
            codes = ", ".join(map(str, task.exit_codes))
            task.future.set_exception(WorkerLost(
                f"the worker process died {len(task.exit_codes)} times (exit codes {codes})"))
        self._retire(worker)

    def _requeue(self, task: _Task):
        """First in line: a rerun keeps its place ahead of the tasks submitted after it."""
        with self._lock:
            if self._abandoning:
                task.drop()
            else:
                self._pending.appendleft(task)

    def _retire(self, worker: _Worker):
        """Stop the worker and put a fresh one in its place."""
        worker.task = worker.deadline = None
        worker.stop(kill=True)
        try:
            self._workers[self._workers.index(worker)] = self._spawn()
        except WorkerStartFailed as error:
            # A replacement cannot start: nothing queued can run, so fail it rather than hang.
            self._workers.remove(worker)
            if not self._workers:
                with self._lock:
                    self._closing = True
                    while self._pending:
                        self._pending.popleft().future.set_exception(error)
