"""Service callbacks: ``~/solve_ik``, ``~/check_pose``, ``~/check_path``,
``~/solve_fk``, ``~/compute_cross_section``.

Each converts its request, calls the core with the node's settings snapshot
taken at the start of the call, and converts the answer; nothing is computed
here.  A refused request answers ``success: false`` (``invalid_request`` for
check_pose) with a message naming the field.
"""

from __future__ import annotations

import math

import numpy as np
from cdpr_workspace_msgs.srv import CheckPath, CheckPose, ComputeCrossSection, SolveFK, SolveIK

from ..errors import InputError
from ..kinematics.fk import solve_fk
from ..kinematics.crane import solve_ik
from ..model.pose import matrix_to_rpy
from ..reach.path import check_path
from ..reach.pose_check import check_pose
from ..report import documents
from . import convert
from .long_work import Busy
from .qos import SERVICE_QOS
from .side_node import SideNode

#: A path check of at most this many sub-steps (about 0.1 s) is answered on the
#: executor thread; a longer one goes to the long-work pool.
INLINE_SUBSTEPS = 20_000


class Services:
    """The node's services; ``node`` is the WorkspaceNode they serve."""

    def __init__(self, node, callback_group):
        self.node = node
        for srv_type, name, callback in ((SolveIK, "~/solve_ik", self.solve_ik),
                                         (SolveFK, "~/solve_fk", self.solve_fk),
                                         (ComputeCrossSection, "~/compute_cross_section", self.compute_cross_section)):
            node.create_service(srv_type, name, callback, qos_profile=SERVICE_QOS, callback_group=callback_group)
        # ~/check_pose, what controllers call at tens of hertz, on a side node of its
        # own (side_node.py): an answer costs its check, not a main-executor spin.
        self.fast = SideNode(node, "check_pose")
        self.fast.node.create_service(CheckPose, self.fast.name("check_pose"), self.check_pose, qos_profile=SERVICE_QOS)
        # ~/check_path on one too: rclpy converts a request to Python objects on
        # the executor thread that takes it, and 10^5 waypoints take seconds,
        # which solve_ik must not wait for.
        self.paths = SideNode(node, "check_path")
        self.paths.node.create_service(CheckPath, self.paths.name("check_path"), self.check_path,
                                       qos_profile=SERVICE_QOS)

    def destroy(self) -> None:
        self.fast.destroy()
        self.paths.destroy()

    def solve_ik(self, request, response):
        robot = self.node.settings.robot
        response.robot = robot.name
        try:
            position, rotation = convert.pose_from_msg(request.pose)
            solutions = solve_ik(robot, position, rotation, all_solutions=request.all_solutions)
        except InputError as error:
            return self.node.refuse(response, error)
        except Exception as error:  # never let a request take the node down
            return self.node.internal(response, error)
        self.node.count("served")
        response.success = True
        response.solutions = [convert.ik_solution_msg(s, rotation) for s in solutions]
        response.flags = [",".join(s.flags) for s in solutions]
        response.message = f"{len(solutions)} solution(s)" if solutions else "no IK solution reached"
        if request.with_json:
            response.json = documents.dumps(documents.ik_document(robot, position, matrix_to_rpy(rotation),
                                                                  solutions))
        return response

    def check_pose(self, request, response):
        settings = self.node.settings
        try:
            position, rotation = convert.pose_from_msg(request.pose)
            names = convert.condition_names(request.conditions, settings.default_conditions)
            seed = convert.seed_from_msg(request.seed, settings.robot.n_cables) if request.use_seed else None
            result = check_pose(settings.robot, position, rotation, names, seed=seed, table=settings.seeds)
        except InputError as error:
            self.node.count("refused")
            response.reachable, response.condition, response.message = False, "invalid_request", str(error)
            return response
        except Exception as error:
            response.reachable, response.condition = False, "invalid_request"
            response.message = self.node.internal_message(error)
            return response
        self.node.count("served")
        response.reachable = result.reachable
        response.condition = result.condition
        response.message = result.message
        convert.ik_solution_msg(result.solution, rotation, response.solution)
        clearance = result.cable_clearance
        response.cable_clearance = math.nan if clearance is None else clearance["margin"]
        response.clearance_cables = [] if clearance is None else clearance["cables"]
        response.clearance_obstacle = "" if clearance is None else clearance.get("obstacle", "")
        response.smallest_stiffness = math.nan if result.stability is None else result.stability["smallest_eigenvalue"]
        if request.with_json:
            response.json = documents.dumps(documents.check_document(position, matrix_to_rpy(rotation), result))
        return response

    async def check_path(self, request, response):
        """Short paths on the executor thread (a few ms); long ones, and the
        all-solutions FK, on the long-work pool so that fast services keep answering."""
        settings = self.node.settings
        try:
            path_request = convert.path_request_from_msg(request, settings.default_conditions, settings.robot.n_cables)
        except InputError as error:
            return self.node.refuse(response, error)

        def work():
            try:
                result = check_path(settings.robot, path_request, table=settings.seeds)
            except InputError as error:
                return self.node.refuse(response, error)
            self.node.count("served")
            if request.with_json:
                response.json = documents.dumps(documents.path_document(result), compact=True)
            return convert.fill_path_response(response, result)

        try:
            lengths = np.linalg.norm(np.diff(path_request.positions, axis=0), axis=1)
            if lengths.sum() / max(path_request.step, 1e-4) + len(lengths) <= INLINE_SUBSTEPS:
                return work()
            return await self.node.long_work.submit(work, executor=self.paths.executor)
        except Busy as error:
            return self.node.refuse(response, error)
        except Exception as error:
            return self.node.internal(response, error)

    async def solve_fk(self, request, response):
        settings = self.node.settings
        try:
            guess_position = guess_rotation = None
            if request.use_guess:
                guess_position, guess_rotation = convert.pose_from_msg(request.guess, "guess")
            rest = np.asarray(request.rest_length, dtype=float)

            def work():
                try:
                    found = solve_fk(settings.robot, rest, guess_position, guess_rotation,
                                     all_solutions=request.all_solutions)
                except InputError as error:
                    return self.node.refuse(response, error)
                self.node.count("served")
                response.success = True
                response.solutions = [convert.fk_solution_msg(f) for f in found]
                response.message = f"{len(found)} pose(s)" if found else "no pose reached from the guess"
                if request.with_json:
                    response.json = documents.dumps(documents.fk_document(settings.robot, rest, found))
                return response

            if request.all_solutions:
                return await self.node.long_work.submit(work)
            return work()
        except InputError as error:
            return self.node.refuse(response, error)
        except Busy as error:
            return self.node.refuse(response, error)
        except Exception as error:
            return self.node.internal(response, error)

    async def compute_cross_section(self, request, response):
        """On the long-work pool (long_work.py); this coroutine only waits for it."""
        try:
            await self.node.long_work.submit(lambda: self.node.compute_section(request, response))
        except Busy as error:
            return self.node.refuse(response, error)
        except Exception as error:
            return self.node.internal(response, error)
        return response
