"""The guarded pool: crashes and hangs in a task cost that task, not the study."""
from __future__ import annotations

import os
import signal
import time
from concurrent.futures import CancelledError

import psutil
import pytest

from orchestrator.sim.workers import GuardedPool, WorkerLost, WorkerStartFailed, note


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


def count_to(n, pause=0.0):
    for i in range(1, n + 1):
        note(i)
        time.sleep(pause)
    return "counted"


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


def crash_until(counter, survive_at):
    """Kills its worker until it has been started survive_at times, then returns the count."""
    with open(counter, "a+") as f:
        f.write("x")
    attempts = len(open(counter).read())
    if attempts < survive_at:
        os._exit(3)
    return attempts


def interrupt_self():
    os.kill(os.getpid(), signal.SIGINT)      # as Ctrl-C in the terminal reaches every worker
    return "still here"


def wait_until_dead(pid):
    process = psutil.Process(pid)
    while process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
        time.sleep(0.01)


def is_gone(pid):
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_a_task_whose_worker_dies_is_run_again_on_a_fresh_worker(tmp_path):
    with GuardedPool(1) as pool:
        assert pool.submit(crash_until, tmp_path / "count", 3).result() == 3


def test_a_task_that_kills_every_worker_fails_after_three_attempts(tmp_path):
    with GuardedPool(1) as pool:
        with pytest.raises(WorkerLost, match=r"died 3 times \(exit codes 3, 3, 3\)"):
            pool.submit(crash_until, tmp_path / "count", 99).result()
        assert len((tmp_path / "count").read_text()) == 3
        assert pool.submit(square, 3).result() == 9


def test_a_worker_killed_while_idle_costs_no_task_an_attempt():
    with GuardedPool(1, max_attempts=1) as pool:
        idle = pool.submit(pid).result()
        os.kill(idle, signal.SIGKILL)
        wait_until_dead(idle)
        assert pool.submit(square, 4).result(timeout=60) == 16     # not a hung dispatcher
        assert pool.submit(pid).result() != idle


def test_workers_ignore_ctrl_c():
    with GuardedPool(1) as pool:
        assert pool.submit(interrupt_self).result() == "still here"


def test_leaving_the_pool_on_an_error_stops_the_running_tasks():
    pool = GuardedPool(1)
    worker = pool.submit(pid).result()
    hung = pool.submit(hang, 30)
    queued = pool.submit(square, 2)
    while not hung.running():
        time.sleep(0.01)
    with pytest.raises(KeyboardInterrupt):
        with pool:
            raise KeyboardInterrupt
    with pytest.raises(CancelledError):
        hung.result()
    assert queued.cancelled()
    assert is_gone(worker)


@pytest.mark.parametrize("workers", [0, -1])
def test_a_pool_needs_at_least_one_worker(workers):
    with pytest.raises(ValueError, match="at least 1 worker"):
        GuardedPool(workers)


def test_a_worker_whose_pool_is_gone_before_it_is_ready_leaves_quietly():
    """After kill -9 of a study, workers still starting find no one to tell they are ready:
    they return, with no BrokenPipeError traceback."""
    import multiprocessing
    import signal

    from orchestrator.sim.workers import _worker_main
    pool_end, worker_end = multiprocessing.Pipe()
    pool_end.close()
    previous = signal.getsignal(signal.SIGINT)
    try:
        assert _worker_main(worker_end, None, ()) is None
    finally:
        signal.signal(signal.SIGINT, previous)
        worker_end.close()


def test_a_task_notes_how_far_it_got_before_its_result():
    heard = []
    with GuardedPool(1) as pool:
        future = pool.submit_noted(heard.append, count_to, 5)
        assert future.result() == "counted"
        assert heard == [1, 2, 3, 4, 5]
        assert pool.submit(count_to, 2).result() == "counted"      # no listener: notes are dropped


def test_a_note_outside_a_pool_does_nothing():
    assert count_to(3) == "counted"


def test_a_failing_listener_is_dropped_and_the_pool_goes_on(capsys):
    def refuse(value):
        raise ValueError("bad listener")

    with GuardedPool(1) as pool:
        assert pool.submit_noted(refuse, count_to, 3).result(timeout=60) == "counted"
        assert pool.submit(square, 5).result(timeout=60) == 25
    assert capsys.readouterr().err.count("ValueError: bad listener") == 1     # once, not per note


def test_a_task_that_keeps_noting_is_still_stopped_at_the_time_limit():
    with GuardedPool(1, task_timeout=0.5) as pool:
        with pytest.raises(WorkerLost, match="wall-clock limit"):
            pool.submit_noted(lambda value: None, count_to, 1000, 0.01).result(timeout=60)
