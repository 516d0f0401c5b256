"""Action ``~/compute_atlas``: the 3D workspace with feedback per level and cancel.

Goals run on the long-work pool (long_work.py), like cross-sections, so fast
services keep answering; with ``workers`` > 0 the levels run on a LocalCluster
started for the goal (or on the cluster at ``scheduler``).  The finished atlas is
published on ``~/atlas_border`` (PointCloud2: x, y, z, status, condition of every
level's border poses) and ``~/atlas_markers`` (one TRIANGLE_LIST: the envelope
mesh of the first orientation), latched, and recorded when the node records.
"""

from __future__ import annotations

import math
import time

import numpy as np
from cdpr_workspace_msgs.action import ComputeAtlas
from rclpy.action import ActionServer, CancelResponse

from ..atlas.levels import MAX_LEVELS, AtlasCanceled, AtlasError, AtlasRequest, atlas, close_client, make_client
from ..compiled import threads
from ..errors import InputError
from ..model.pose import matrix_to_rpy
from . import convert
from .long_work import Busy, OrphanWatch, accept_unless_busy
from .qos import SERVICE_QOS, action_services


def atlas_request_from_msg(goal, settings) -> AtlasRequest:
    if len(goal.orientations) > MAX_LEVELS:  # counted before any is converted
        raise AtlasError(f"orientations: got {len(goal.orientations)}, expected at most {MAX_LEVELS} levels in all")
    orientations = tuple(matrix_to_rpy(convert.rotation_from_msg(q, f"orientations[{k}]"))
                         for k, q in enumerate(goal.orientations)) or (settings.robot.section_rpy,)
    values = {name: convert._finite(getattr(goal, name), name, "m") for name in ("z_min", "z_max", "dz", "alpha",
                                                                                 "scan_spacing")}
    return AtlasRequest(values["z_min"], values["z_max"], values["dz"], alpha=values["alpha"] or settings.default_alpha,
                        orientations=orientations,
                        conditions=convert.condition_names(goal.conditions, settings.default_conditions),
                        limits=convert.limits_from_msg(goal), scan_spacing=values["scan_spacing"] or None,
                        max_poses=settings.max_poses)


class AtlasAction:
    def __init__(self, node, callback_group):
        self.node = node
        self.server = ActionServer(node, ComputeAtlas, "~/compute_atlas", execute_callback=self.execute,
                                   goal_callback=accept_unless_busy(node, "atlas"),
                                   cancel_callback=lambda goal: CancelResponse.ACCEPT,
                                   callback_group=callback_group, **action_services(SERVICE_QOS))
        self.orphans = OrphanWatch(node, "~/compute_atlas", callback_group)

    async def execute(self, goal_handle):
        result = ComputeAtlas.Result()
        canceled = False

        def work():
            nonlocal canceled
            settings = self.node.settings
            threads.use_in_this_thread(settings.section_threads)  # the levels computed here, not on workers
            request = atlas_request_from_msg(goal_handle.request, settings)
            t0 = time.perf_counter()

            def progress(done, total):
                goal_handle.publish_feedback(ComputeAtlas.Feedback(levels_done=done, levels_total=total,
                                                                   seconds=time.perf_counter() - t0))

            def stop() -> bool:
                return (goal_handle.is_cancel_requested or self.node.shutting_down.is_set()
                        or self.orphans.orphaned(goal_handle))

            request.check(settings.robot)
            client = make_client(int(goal_handle.request.workers), goal_handle.request.scheduler or None,
                                 policy=self.node.cluster_policy)
            try:
                done = atlas(settings.robot, request, client=client, progress=progress, cancel=stop)
            except AtlasCanceled as error:
                canceled = True
                result.message = str(error)
                return
            finally:
                close_client(client)
            fill_atlas_result(result, done)
            self.node.publish_atlas(done)

        self.orphans.started(goal_handle)
        try:
            await self.node.long_work.submit(work, reserved=True)
        except (InputError, Busy) as error:
            self.node.refuse(result, error)
        except Exception as error:
            self.node.internal(result, error)
        finally:
            self.orphans.finished(goal_handle)
        if canceled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif not result.success:
            goal_handle.abort()
        else:
            goal_handle.succeed()
        return result

    def destroy(self) -> None:
        self.orphans.timer.cancel()
        self.server.destroy()


def fill_atlas_result(result, done) -> None:
    summary = done.summary()
    result.success = True
    result.altitudes = done.altitudes.tolist()
    result.area = [lv.area for row in done.levels for lv in row]
    result.components = [lv.components for row in done.levels for lv in row]
    result.volume = summary["volume"]
    result.intersection_volume = summary["total_orientation"]["intersection_volume"]
    result.union_volume = summary["total_orientation"]["union_volume"]
    z_range = summary["z_range"][0]
    result.z_low, result.z_high = z_range if z_range else (math.nan, math.nan)
    result.sections = summary["stats"]["sections"]
    result.seconds = summary["stats"]["seconds"]
    result.message = (f"{summary['stats']['levels']} levels, volume {summary['volume'][0]:.3f} m^3"
                      + (f", z from {z_range[0]:g} to {z_range[1]:g} m" if z_range else ", no workspace"))


def atlas_cloud_array(done) -> np.ndarray:
    """Every level's border poses as CLOUD_DTYPE points (filled in place: joining
    padded structured arrays would drop their padding)."""
    levels = [lv for row in done.levels for lv in row]
    points = np.zeros(sum(lv.border_poses for lv in levels), dtype=convert.CLOUD_DTYPE)
    start = 0
    for lv in levels:
        part = points[start:start + lv.border_poses]
        part["x"], part["y"], part["z"] = lv.border_x, lv.border_y, lv.z
        part["status"] = lv.border_inside.astype(np.uint8)
        part["condition"] = [convert.CONDITION_CODES.get(str(c), convert.CUSTOM_CODE) for c in lv.border_condition]
        start += lv.border_poses
    return points
