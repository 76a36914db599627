"""A process pool that survives its tasks: a concurrent.futures.Executor whose workers
may crash or hang inside native code without taking the caller down.

Each worker is a separate process. A task whose worker dies (a crash in the FMU) or runs
past the pool's time limit (a hang) fails with WorkerLost; the worker is replaced and
the other tasks go on. Workers run an initializer once, so expensive state (the loaded
FMU, parsed terrain tables) lives as long as the worker.
"""
from __future__ import annotations

import collections
import itertools
import multiprocessing
import os
import threading
import time
import traceback
from concurrent.futures import Executor, Future
from multiprocessing.connection import wait


class WorkerLost(RuntimeError):
    """The worker running a task died or exceeded the time limit."""


class WorkerStartFailed(RuntimeError):
    """A worker could not start (its initializer failed): no task can run."""


def _worker_main(connection, initializer, initargs):
    try:
        if initializer is not None:
            initializer(*initargs)
    except BaseException as error:
        connection.send(f"{type(error).__name__}: {error}")
        return
    connection.send(None)                    # ready
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):          # the pool (or its process) is gone
            return
        if message is None:
            return
        task_id, fn, args, kwargs = message
        try:
            reply = (task_id, True, fn(*args, **kwargs))
        except BaseException as error:       # report it; the worker stays usable
            reply = (task_id, False, RuntimeError(f"{type(error).__name__}: {error}\n"
                                                  f"{traceback.format_exc()}"))
        try:
            connection.send(reply)
        except OSError:                      # the pool went away while this task ran
            return


class _Worker:
    def __init__(self, context, initializer, initargs):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, initializer, initargs),
                                       daemon=True)
        self.process.start()
        child.close()
        self.task = None            # (task_id, future) while busy
        self.deadline = None
        self._await_ready()

    def _await_ready(self):
        try:
            problem = self.connection.recv()
        except (EOFError, OSError):
            self.process.join()
            problem = f"the worker process exited with code {self.process.exitcode} while starting"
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
    """Executor over worker processes with a per-task time limit (None: no limit)."""

    def __init__(self, max_workers: int | None = None, initializer=None, initargs=(),
                 task_timeout: float | None = None, start_method: str = "spawn"):
        self._context = multiprocessing.get_context(start_method)
        self._initializer, self._initargs = initializer, initargs
        self.task_timeout = task_timeout
        self.max_workers = max_workers or os.cpu_count() or 1
        self._pending: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._ids = itertools.count()
        self._wake_reader, self._wake_writer = self._context.Pipe(duplex=False)
        self._closing = False
        self._workers = [self._spawn() for _ in range(self.max_workers)]
        self._thread = threading.Thread(target=self._dispatch, daemon=True)
        self._thread.start()

    def _spawn(self) -> _Worker:
        return _Worker(self._context, self._initializer, self._initargs)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future = Future()
        with self._lock:
            if self._closing:
                raise RuntimeError("cannot submit to a pool that is shut down")
            self._pending.append((next(self._ids), fn, args, kwargs, future))
        self._wake_writer.send(b"")
        return future

    def shutdown(self, wait=True, *, cancel_futures=False):
        with self._lock:
            self._closing = True
            if cancel_futures:
                while self._pending:
                    self._pending.popleft()[-1].cancel()
        self._wake_writer.send(b"")
        if wait:
            self._thread.join()

    def __exit__(self, exc_type, exc, traceback):
        # Leaving on an error (Ctrl-C, a failed study): drop the queue, finish what runs.
        self.shutdown(wait=True, cancel_futures=exc_type is not None)
        return False

    # ---- the dispatcher thread ---------------------------------------------------------

    def _dispatch(self):
        while True:
            self._assign()
            busy = [w for w in self._workers if w.task]
            with self._lock:
                if self._closing and not busy and not self._pending:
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
            worker.stop()

    def _assign(self):
        for worker in self._workers:
            if worker.task:
                continue
            with self._lock:
                if not self._pending:
                    return
                task_id, fn, args, kwargs, future = self._pending.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            worker.connection.send((task_id, fn, args, kwargs))
            worker.task = (task_id, future)
            worker.deadline = None if self.task_timeout is None else time.monotonic() + self.task_timeout

    def _collect(self, worker: _Worker, ready):
        task_id, future = worker.task
        if worker.connection in ready:
            try:
                _, ok, value = worker.connection.recv()
            except (EOFError, OSError):
                ok, value = False, None
            else:
                worker.task = worker.deadline = None
                (future.set_result if ok else future.set_exception)(value)
                return
        if worker.connection in ready or worker.process.sentinel in ready:
            worker.process.join(timeout=1)
            self._replace(worker, f"the worker process died (exit code {worker.process.exitcode})")
        elif worker.deadline is not None and time.monotonic() >= worker.deadline:
            self._replace(worker, f"the task exceeded the wall-clock limit of {self.task_timeout:g} s")

    def _replace(self, worker: _Worker, reason: str):
        _, future = worker.task
        worker.stop(kill=True)
        future.set_exception(WorkerLost(reason))
        try:
            self._workers[self._workers.index(worker)] = self._spawn()
        except WorkerStartFailed as error:
            # A replacement cannot start: nothing queued can run, so fail it rather than hang.
            self._workers.remove(worker)
            if not self._workers:
                with self._lock:
                    self._closing = True
                    while self._pending:
                        self._pending.popleft()[-1].set_exception(error)
