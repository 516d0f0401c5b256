"""Long requests (cross-sections) on a bounded pool of their own.

The executor's threads only start them and are free again at once (the service
and action callbacks are coroutines awaiting the pool's result), so IK,
reachability and parameter requests never wait behind cross-sections.  At most
``workers`` sections compute at a time and ``queue`` more wait; past that a
request is answered "busy" at once.  Memory is bounded by that count too.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

from rclpy.task import Future

#: Sections computed at a time (two cores here; the kernels release the GIL, so
#: the executor's threads still get the interpreter for the fast services).
WORKERS = 2
#: Sections that may wait for a worker; more are refused as busy.
QUEUE = 4


class Busy(RuntimeError):
    """The pool and its queue are full."""


class LongWork:
    def __init__(self, node, workers: int = WORKERS, queue: int = QUEUE):
        self.node, self.workers, self.queue = node, int(workers), int(queue)
        self._pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="cdpr_section")
        self._lock = threading.Lock()
        self._in = 0  # running or waiting

    @property
    def in_flight(self) -> int:
        with self._lock:
            return self._in

    def submit(self, work) -> Future:
        """Run ``work()`` on the pool; an rclpy Future (awaitable in a callback) of
        its result.  Raises Busy when ``workers + queue`` requests are in already."""
        with self._lock:
            if self._in >= self.workers + self.queue:
                raise Busy(f"busy: {self._in} cross-sections running or waiting (at most {self.workers} "
                           f"running and {self.queue} waiting); try again later")
            self._in += 1
        result = Future(executor=self.node.executor)

        def run():
            try:
                value = work()
            except BaseException as error:  # the callback reports it
                result.set_exception(error)
            else:
                result.set_result(value)
            finally:
                with self._lock:
                    self._in -= 1

        self._pool.submit(run)
        return result

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=False)


def accept_unless_busy(node, what: str):
    """An action's goal callback: reject a goal past the long-work queue at once."""
    from rclpy.action import GoalResponse

    def accept(goal) -> GoalResponse:
        work = node.long_work
        if work.in_flight >= work.workers + work.queue:
            node.get_logger().warning(f"{what} goal rejected: busy (the long-work queue is full)")
            node.count("refused")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    return accept
