"""The long-work pool the cross-section service and action run on."""

from __future__ import annotations

import threading
import types

import pytest

from test.support.ros_fixtures import rclpy  # noqa: F401  (ROS or skip)

from cdpr_workspace.ros.long_work import Busy, LongWork  # noqa: E402


class _Executor:
    """What LongWork needs of an executor: to be woken."""

    def __init__(self):
        self.woken = threading.Event()

    def wake(self) -> None:
        self.woken.set()


@pytest.mark.parametrize("work, expected", [(lambda: 42, 42), (lambda: 1 / 0, ZeroDivisionError)])
def test_a_finished_long_request_wakes_the_executor_awaiting_it(work, expected):
    """The coroutine awaiting a long request polls its future only when its
    executor wakes; the pool wakes it as the work ends, result or error.
    Without it, a cross-section's answer waited for the node's next timer
    (bench/bench_actions.py: 0.3-0.9 s after a cancel was seen)."""
    executor = _Executor()
    pool = LongWork(types.SimpleNamespace(executor=None), workers=1, queue=0)
    try:
        future = pool.submit(work, executor=executor)
        assert executor.woken.wait(30.0), "the executor was never woken"
        assert future.done()
        if expected is ZeroDivisionError:
            assert isinstance(future.exception(), ZeroDivisionError)
        else:
            assert future.result() == expected
        assert pool.in_flight == 0
    finally:
        pool.shutdown()


def test_the_pool_past_its_queue_refuses_at_once():
    release = threading.Event()
    pool = LongWork(types.SimpleNamespace(executor=None), workers=1, queue=1)
    try:
        pool.submit(release.wait, executor=_Executor())
        pool.submit(release.wait, executor=_Executor())
        with pytest.raises(Busy, match="busy: 2 cross-sections running or waiting"):
            pool.submit(release.wait, executor=_Executor())
    finally:
        release.set()
        pool.shutdown()


def test_accepted_goals_hold_their_place_before_they_are_submitted():
    """A burst of goals is accepted or rejected on the places reserved at
    acceptance, not on the requests their execute callbacks submitted so far:
    the node accepted a seventh goal of a burst when the sixth's callback had
    not run yet, and then aborted one as busy.  A reserved request is submitted
    without being counted twice, and gives its place back when it ends."""
    release = threading.Event()
    pool = LongWork(types.SimpleNamespace(executor=None), workers=1, queue=1)
    try:
        assert pool.reserve() and pool.reserve()
        assert not pool.reserve()  # full before either was submitted
        assert pool.in_flight == 2
        with pytest.raises(Busy):
            pool.submit(release.wait, executor=_Executor())
        executor = _Executor()
        first = pool.submit(lambda: 1, executor=executor, reserved=True)
        assert executor.woken.wait(30.0) and first.result() == 1
        assert pool.in_flight == 1
        pool.submit(release.wait, executor=_Executor(), reserved=True)
        assert pool.in_flight == 1
        assert pool.reserve() and not pool.reserve()
    finally:
        release.set()
        pool.shutdown()
