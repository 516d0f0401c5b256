"""Action ``~/compute_cross_section``: the cross-section with progress and cancel.

Feedback (phase, poses solved, border poses, Newton iterations, seconds) comes
from the core's progress callback, every 0.25 s at most and at each phase; a
cancel request is polled by the propagation between waves, which then stops and
returns what it computed, ``truncated`` with reason ``canceled``.  Goals run on
the long-work pool (long_work.py); a goal past its queue is rejected at once.
"""

from __future__ import annotations

from cdpr_workspace_msgs.action import ComputeCrossSection
from rclpy.action import ActionServer, CancelResponse

from ..section.border import CANCELED
from .long_work import Busy, OrphanWatch, accept_unless_busy
from .qos import SERVICE_QOS, action_services


class SectionAction:
    def __init__(self, node, callback_group):
        self.node = node
        self.server = ActionServer(
            node, ComputeCrossSection, "~/compute_cross_section", execute_callback=self.execute,
            goal_callback=accept_unless_busy(node, "cross-section"),
            cancel_callback=lambda goal: CancelResponse.ACCEPT,
            callback_group=callback_group, **action_services(SERVICE_QOS),
        )
        self.orphans = OrphanWatch(node, "~/compute_cross_section", callback_group)

    async def execute(self, goal_handle):
        def progress(report: dict) -> None:
            feedback = ComputeCrossSection.Feedback(
                phase=report["phase"], poses_solved=int(report["poses_solved"]),
                border_poses=int(report["border_poses"]), newton_iterations=int(report["newton_iterations"]),
                seconds=float(report["seconds"]))
            goal_handle.publish_feedback(feedback)

        result = ComputeCrossSection.Result()
        self.orphans.started(goal_handle)
        try:
            await self.node.long_work.submit(lambda: self.node.compute_section(
                goal_handle.request, result, progress=progress,
                cancel=lambda: goal_handle.is_cancel_requested or self.orphans.orphaned(goal_handle)),
                reserved=True)
        except Busy as error:
            self.node.refuse(result, error)
        except Exception as error:
            self.node.internal(result, error)
        finally:
            self.orphans.finished(goal_handle)
        if not result.success:
            goal_handle.abort()  # refused, or canceled by the node's shutdown
        elif goal_handle.is_cancel_requested and result.truncated_reason == CANCELED:
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result

    def destroy(self) -> None:
        self.orphans.timer.cancel()
        self.server.destroy()
