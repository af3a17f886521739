"""rtcore.workers.forked_map: results as they finish, a worker's exception or death
raised in the parent, and no worker left however the caller stops."""

import multiprocessing
import os
import signal
import time

import pytest

from rtcore import workers

pytestmark = pytest.mark.skipif(not workers.available(), reason="workers need fork")


def test_every_item_once_through_several_workers():
    base = 10  # a closure: forked workers inherit it, nothing is pickled on the way in

    def item(k):
        time.sleep(0.02)  # long enough for every worker to take some
        return base + k, os.getpid()

    got = dict(workers.forked_map(item, range(40), 3))
    assert sorted(got) == list(range(40)) and all(v[0] == 10 + k for k, v in got.items())
    assert len({pid for _, pid in got.values()} - {os.getpid()}) >= 2
    assert multiprocessing.active_children() == []


def test_a_worker_exception_is_raised_with_its_type():
    def fail_on_7(k):
        if k == 7:
            raise ValueError("item 7 is bad")
        return k

    with pytest.raises(ValueError, match="item 7 is bad"):
        list(workers.forked_map(fail_on_7, range(20), 2))
    assert multiprocessing.active_children() == []


def test_a_dead_worker_is_an_error_not_a_hang():
    def die_on_3(k):
        if k == 3:
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(0.01)
        return k

    start = time.perf_counter()
    with pytest.raises(workers.WorkerDied, match="exit status -9"):
        list(workers.forked_map(die_on_3, range(20), 2))
    assert time.perf_counter() - start < 30
    assert multiprocessing.active_children() == []


def test_stopping_early_terminates_the_busy_workers():
    def slow(k):
        time.sleep(30)
        return k

    results = workers.forked_map(lambda k: k if k == 0 else slow(k), range(4), 2)
    assert next(results) == (0, 0)
    start = time.perf_counter()
    results.close()                 # e.g. a cancelled render: the worker sleeping in slow() is not waited for
    assert time.perf_counter() - start < 5
    assert multiprocessing.active_children() == []
