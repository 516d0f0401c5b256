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

from ..errors import OperationError

#: Sections computed at a time (two cores here; the kernels release the GIL, so
#: the executor's threads still get the interpreter for the fast services).
WORKERS = 2
#: Sections that may wait for a worker; more are refused as busy.
QUEUE = 4


class Busy(OperationError):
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

    def reserve(self) -> bool:
        """Count a goal just accepted as in, before its execute callback
        submits it (``submit(..., reserved=True)``); False when ``workers +
        queue`` requests are in already.  Without it, goals sent in a burst
        were all accepted against a count their execute callbacks had not
        raised yet, and the last ones were aborted as busy instead of
        rejected."""
        with self._lock:
            if self._in >= self.workers + self.queue:
                return False
            self._in += 1
            return True

    def submit(self, work, executor=None, reserved: bool = False) -> Future:
        """Run ``work()`` on the pool; an rclpy Future (awaitable in a callback of
        ``executor``, default the node's) of its result.  Raises Busy when
        ``workers + queue`` requests are in already, unless the request holds a
        place (``reserved``: :meth:`reserve`)."""
        with self._lock:
            if not reserved:
                if self._in >= self.workers + self.queue:
                    raise Busy(f"busy: {self._in} cross-sections running or waiting (at most {self.workers} "
                               f"running and {self.queue} waiting); try again later")
                self._in += 1
        executor = executor or self.node.executor
        result = Future(executor=executor)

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
                # The coroutine awaiting ``result`` only polls it when its
                # executor wakes: without this, the answer waited for the next
                # timer of the node (up to a second; measured 0.3-0.9 s).
                if executor is not None:
                    executor.wake()

        self._pool.submit(run)
        return result

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=False)


def accept_unless_busy(node, what: str):
    """An action's goal callback: reject a goal past the long-work queue at once;
    an accepted goal holds its place (LongWork.reserve), which its execute
    callback takes with ``submit(..., reserved=True)``."""
    from rclpy.action import GoalResponse

    def accept(goal) -> GoalResponse:
        if not node.long_work.reserve():
            node.get_logger().warning(f"{what} goal rejected: busy (the long-work queue is full)")
            node.count("refused")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    return accept


class OrphanWatch:
    """Goals nobody can read any more: when no client of an action is left on
    the graph (the process that sent its goals died), its running goals are
    orphaned; their work polls :meth:`orphaned` with its cancel and stops.
    Checked every PERIOD seconds by a timer of the node (rclpy does not say
    which client sent which goal, so only "no client left" is detected).  A
    killed client leaves the graph when its DDS lease ends: 20 s with Fast
    DDS's defaults, so its goals stop within about 21 s."""

    PERIOD = 1.0

    def __init__(self, node, action_name: str, callback_group):
        self.node = node
        self._result_service = None
        self._action_name = action_name
        self._running: set = set()
        self._orphaned: set = set()
        self._lock = threading.Lock()
        self.timer = node.create_timer(self.PERIOD, self._check, callback_group=callback_group)

    def started(self, goal_handle) -> None:
        with self._lock:
            self._running.add(id(goal_handle))

    def finished(self, goal_handle) -> None:
        with self._lock:
            self._running.discard(id(goal_handle))
            self._orphaned.discard(id(goal_handle))

    def orphaned(self, goal_handle) -> bool:
        return id(goal_handle) in self._orphaned

    def _check(self) -> None:
        with self._lock:
            if not self._running:
                return
        if self._result_service is None:
            self._result_service = self.node.resolve_service_name(self._action_name) + "/_action/get_result"
        if self.node.count_clients(self._result_service) > 0:
            return
        with self._lock:
            fresh = self._running - self._orphaned
            self._orphaned |= fresh
        if fresh:
            self.node.count("orphaned", len(fresh))
            self.node.get_logger().warning(f"{len(fresh)} goal(s) of {self._result_service.rsplit('/_action', 1)[0]} "
                                           "canceled: no client of the action is left to read their results")
