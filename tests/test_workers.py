"""The guarded pool: crashes and hangs in a task cost that task, not the study."""
from __future__ import annotations

import os
import time

import pytest

from orchestrator.workers import GuardedPool, WorkerLost, WorkerStartFailed


def square(x):
    return x * x


def pid(_=None):
    return os.getpid()


def hang(seconds):
    time.sleep(seconds)
    return "woke up"


def crash(_):
    os._exit(3)          # as a segfault in native code would: no exception, no reply


def fail(_):
    raise ValueError("bad point")


def refuse_to_start():
    raise FileNotFoundError("no FMU here")


def test_results_come_back_in_order_of_submission():
    with GuardedPool(2) as pool:
        futures = [pool.submit(square, k) for k in range(20)]
        assert [f.result() for f in futures] == [k * k for k in range(20)]


def test_an_exception_in_a_task_is_reported_and_the_worker_stays():
    with GuardedPool(1) as pool:
        before = pool.submit(pid).result()
        with pytest.raises(RuntimeError, match="ValueError: bad point"):
            pool.submit(fail, 1).result()
        assert pool.submit(pid).result() == before


def test_a_hung_task_is_stopped_at_the_time_limit_and_the_pool_goes_on():
    with GuardedPool(1, task_timeout=1.0) as pool:
        started = time.monotonic()
        hung = pool.submit(hang, 60)
        after = pool.submit(square, 7)
        with pytest.raises(WorkerLost, match="wall-clock limit of 1 s"):
            hung.result()
        assert time.monotonic() - started < 20
        assert after.result() == 49


def test_a_crashed_worker_is_replaced():
    with GuardedPool(1) as pool:
        first = pool.submit(pid).result()
        with pytest.raises(WorkerLost, match="died"):
            pool.submit(crash, 0).result()
        assert pool.submit(pid).result() != first
        assert pool.submit(square, 3).result() == 9


def test_a_worker_that_cannot_start_is_a_clear_error():
    with pytest.raises(WorkerStartFailed, match="FileNotFoundError: no FMU here"):
        GuardedPool(1, initializer=refuse_to_start)
