"""Scoring on a Dask cluster: the same Executor interface as the local pool.

`run --scheduler tcp://HOST:PORT` connects to a running Dask scheduler;
`run --scheduler local:N` starts a LocalCluster of N single-threaded worker processes on
loopback. Workers need nothing but the installed package: a worker plugin ships them the
FMU and the study's terrain tables as bytes once, when the worker starts, and builds the
evaluator there (FMU extracted, one instance per seed). A task is a batch of design
points submitted together (each point 20 runs), so Dask's own cost per task is small
next to the simulation.

Results are those of the local pool: the points and their scores are the same, only the
machines differ. When a worker dies, Dask runs its tasks again elsewhere; a point that
keeps killing workers becomes a failed point (WorkerLost), like a crash in the local pool.
"""
from __future__ import annotations

import math
import shutil
import signal
import tempfile
import threading
import time
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from pathlib import Path

from ..problem import EvaluationSettings
from . import tasks
from .evaluator import ensure_tables
from .fmu import locate_fmu
from .workers import WorkerLost

PLUGIN_NAME = "quarterbike-evaluator"
INSTALL_HINT = "Dask is not installed: install the extra with `pip install -e '.[dask]'`"


def _distributed():
    try:
        import distributed
    except ImportError:
        raise RuntimeError(INSTALL_HINT) from None
    return distributed


def parse_scheduler(text: str) -> tuple[str, int | str]:
    """('local', N) for 'local:N', ('address', text) for 'tcp://host:port'."""
    if text.startswith("local:"):
        try:
            workers = int(text[len("local:"):])
        except ValueError:
            workers = 0
        if workers < 1:
            raise ValueError(f"scheduler '{text}': local:N needs a worker count N >= 1, e.g. local:2")
        return "local", workers
    if text.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        return "address", text
    raise ValueError(f"scheduler '{text}' is neither local:N nor an address like tcp://host:8786")


def make_plugin(settings: EvaluationSettings, terrain_dir, fmu_path=None):
    """A worker plugin carrying the FMU and the tables; it builds each worker's evaluator."""
    distributed = _distributed()
    tables = ensure_tables(settings, terrain_dir)
    payload = {path.relative_to(Path(terrain_dir).resolve()).as_posix(): path.read_bytes()
               for path in tables.values()}
    fmu_bytes = Path(locate_fmu(fmu_path)).read_bytes()

    class EvaluatorPlugin(distributed.WorkerPlugin):
        def setup(self, worker):
            self.directory = Path(tempfile.mkdtemp(prefix="quarterbike-worker-"))
            fmu = self.directory / "QuarterBike.fmu"
            fmu.write_bytes(fmu_bytes)
            for name, data in payload.items():
                (self.directory / "terrain" / name).parent.mkdir(parents=True, exist_ok=True)
                (self.directory / "terrain" / name).write_bytes(data)
            tasks.start_worker(settings, self.directory / "terrain", fmu)

        def teardown(self, worker):
            tasks.stop_worker()
            shutil.rmtree(self.directory, ignore_errors=True)

    return EvaluatorPlugin()


def ignore_ctrl_c_plugin():
    """A LocalCluster's workers share the terminal's process group, so Ctrl-C reaches them
    too: they leave it to the study, which closes the cluster (no traceback per worker)."""
    distributed = _distributed()

    class IgnoreCtrlC(distributed.WorkerPlugin):
        def setup(self, worker):
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreCtrlC()


def run_batch(calls):
    """One Dask task: several calls, each result or exception kept apart."""
    outcomes = []
    for fn, args, kwargs in calls:
        try:
            outcomes.append((True, fn(*args, **kwargs)))
        except Exception as error:
            outcomes.append((False, error))
    return outcomes


class DaskExecutor(Executor):
    """concurrent.futures over a Dask client.

    Calls submitted together are sent as batches (one Dask task each) so Dask's cost per
    task is shared; batches stay small enough to give every worker work. A batch lost
    with its workers (Dask gave up rerunning it) fails its calls with WorkerLost."""

    def __init__(self, client, max_batch: int = 8, linger: float = 0.002):
        self.client, self.max_batch, self.linger = client, max_batch, linger
        self._queue: list = []           # (fn, args, kwargs, Future) not yet sent
        self._pending = set()            # Dask forgets a task nobody holds: keep them
        self._lock = threading.Condition()
        self._closed = False
        self._sender = threading.Thread(target=self._send_loop, daemon=True)
        self._sender.start()

    def submit(self, fn, /, *args, **kwargs) -> Future:
        result = Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot submit to a shut-down executor")
            self._queue.append((fn, args, kwargs, result))
            self._lock.notify()
        return result

    def _send_loop(self):
        while True:
            with self._lock:
                while not self._queue and not self._closed:
                    self._lock.wait()
                if self._closed and not self._queue:
                    return
            time.sleep(self.linger)     # let a burst of submissions arrive together
            with self._lock:
                calls, self._queue = self._queue, []
            self._send(calls)

    def _send(self, calls):
        workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        size = min(self.max_batch, max(1, math.ceil(len(calls) / (2 * workers))))
        for start in range(0, len(calls), size):
            chunk = calls[start:start + size]
            task = self.client.submit(run_batch, [c[:3] for c in chunk], pure=False)
            with self._lock:
                self._pending.add(task)
            task.add_done_callback(lambda done, chunk=chunk: self._finish(done, chunk))

    def _finish(self, done, chunk):
        distributed = _distributed()
        with self._lock:
            self._pending.discard(done)
        try:
            outcomes = done.result()
        except distributed.KilledWorker as error:
            outcomes = [(False, WorkerLost(f"the task's workers kept dying: {error}"))] * len(chunk)
        except BaseException as error:
            outcomes = [(False, error)] * len(chunk)
        for (_, _, _, future), (ok, value) in zip(chunk, outcomes):
            (future.set_result if ok else future.set_exception)(value)

    def shutdown(self, wait=True, *, cancel_futures=False):
        with self._lock:
            self._closed = True
            self._lock.notify()
            if cancel_futures:
                self.client.cancel(list(self._pending))
        if wait:
            self._sender.join()


@contextmanager
def dask_executor(scheduler: str, settings: EvaluationSettings, terrain_dir, fmu_path=None):
    """An Executor whose tasks run on the given Dask scheduler (or a new LocalCluster)."""
    distributed = _distributed()
    kind, target = parse_scheduler(scheduler)
    cluster = None
    if kind == "local":
        cluster = distributed.LocalCluster(n_workers=target, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(target, timeout=30)
        except OSError as error:
            raise RuntimeError(f"cannot reach the Dask scheduler at {target}: {error}") from None
    try:
        if cluster is not None:
            client.register_plugin(ignore_ctrl_c_plugin(), name=f"{PLUGIN_NAME}-ignore-ctrl-c")
        client.register_plugin(make_plugin(settings, terrain_dir, fmu_path), name=PLUGIN_NAME)
        executor = DaskExecutor(client)
        yield executor
        executor.shutdown(cancel_futures=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
