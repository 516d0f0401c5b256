"""Command line: ``cdpr-workspace ik | fk | check | path | section | atlas |
atlas-query | serve | call | record | bag`` (docs/cli.md).

Results are JSON on stdout, SI units.  Bad arguments or configuration give one
line on stderr naming the field, and exit code 2; never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import InputError, OperationError
from .kinematics.crane import solve_ik
from .model import conditions as cond
from .model.conditions import Limits
from .model.pose import rpy_to_matrix
from .model.robot import load_robot
from .report.documents import check_document, dumps, fk_document, ik_document, path_document

EXIT_USAGE = 2
#: ``call``: the node is not running (or not on this ROS_DOMAIN_ID).
EXIT_NO_NODE = 3
#: Figure formats of ``--plot`` (matplotlib's, by file suffix).
PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")
#: Defaults of the offline ``section`` (``call section`` leaves them to the node).
DEFAULT_ALPHA = 0.05  # m
DEFAULT_MAX_POSES = 500_000


class UsageError(InputError):
    """Bad command-line input; the message names the option."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, as argparse does, but no usage dump
        raise UsageError(message)


def _finite(values: Sequence[float], option: str) -> list[float]:
    for v in values:
        if not math.isfinite(v):
            raise UsageError(f"{option}: got {v!r}, expected finite numbers")
    return list(values)


def _add_robot(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", metavar="FILE", help="robot YAML file (default: built-in MARIONET-CRANE)")
    parser.add_argument("--escape-bound", type=float, metavar="RATIO",
                        help="escape bound: a solution with a rest length above RATIO times its chord has escaped "
                        "(no solution of the workspace); default: the robot file's escape_bound (10); inf: no "
                        "bound at all (docs/method.md, section 4)")


def _load_robot(args):
    """The robot of --robot, with --escape-bound applied."""
    robot = load_robot(args.robot)
    if args.escape_bound is not None:
        robot = robot.with_escape_bound(args.escape_bound, "--escape-bound")
    return robot


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cdpr-workspace",
        description="Inverse kinematics and workspace cross-sections of cable-driven parallel "
        "robots with six sagging cables (SI units: m, N, rad).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_add_ik, _add_fk, _add_check, _add_path, _add_atlas, _add_atlas_query, _add_section, _add_serve,
                _add_call, _add_bag, _add_record):
        add(sub)
    return parser


def _add_ik(sub) -> None:
    """The ``ik`` command: inverse kinematics of one pose."""
    ik = sub.add_parser("ik", help="inverse kinematics of one pose, JSON on stdout")
    ik.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="G [m]")
    ik.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("ROLL", "PITCH", "YAW"),
                    help="platform orientation [rad], R = Rz(yaw) Ry(pitch) Rx(roll)")
    ik.add_argument("--all", action="store_true", help="search for every IK solution")
    _add_robot(ik)


def _add_fk(sub) -> None:
    """The ``fk`` command: forward kinematics."""
    fk = sub.add_parser("fk", help="forward kinematics: the pose from the 6 rest lengths, JSON on stdout")
    fk.add_argument("--rest-length", nargs="+", type=float, required=True, metavar="L",
                    help="rest lengths [m], one per cable")
    fk.add_argument("--guess", nargs=6, type=float, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                    help="a pose near the answer [m, rad] (default: the robot file's section start)")
    fk.add_argument("--all", action="store_true", help="search for every pose (slower)")
    _add_robot(fk)


def _add_check(sub) -> None:
    """The ``check`` command: one pose in the workspace?."""
    chk = sub.add_parser("check", help="is this pose in the workspace (as the node's ~/check_pose)? JSON on stdout")
    chk.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="G [m]")
    chk.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("ROLL", "PITCH", "YAW"),
                     help="platform orientation [rad]")
    chk.add_argument("--conditions", default="", help="optional outside conditions, comma-separated: "
                     + ", ".join(cond.OPTIONAL) + " (singular and no_solution are always on)")
    _add_robot(chk)


def _add_path(sub) -> None:
    """The ``path`` command: a whole path on one branch."""
    path = sub.add_parser("path", help="can the platform follow this path on one IK branch? JSON on stdout")
    path.add_argument("--file", required=True, metavar="PATH.csv|PATH.yaml",
                      help="waypoints: CSV columns x, y, z[, roll, pitch, yaw] (m, rad; header optional) or "
                      "YAML 'waypoints: [{position: [x, y, z], rpy: [r, p, y]}]'")
    path.add_argument("--step", type=float, default=0.01, help="largest sub-step [m] (default 0.01)")
    path.add_argument("--angle-step", type=float, default=0.01, help="largest sub-step [rad] (default 0.01)")
    path.add_argument("--conditions", default="",
                      help="optional outside conditions, comma-separated: " + ", ".join(cond.MARGIN_CODES)
                      + " (singular and no_solution are always on)")
    add_limit_arguments(path)
    path.add_argument("--json", metavar="FILE", help="write the JSON result here instead of stdout")
    path.add_argument("--plot", metavar="FILE.png", help="also draw the margins along the arc length")
    _add_robot(path)


def _add_atlas(sub) -> None:
    """The ``atlas`` command: the 3D atlas."""
    atl = sub.add_parser("atlas", help="the 3D workspace: cross-sections over altitude and orientation, on Dask")
    atl.add_argument("--z", nargs=3, type=float, required=True, metavar=("Z_MIN", "Z_MAX", "DZ"),
                     help="altitudes of G [m]: Z_MIN, Z_MIN + DZ, ... up to Z_MAX")
    atl.add_argument("--alpha", type=float, default=0.02, help="grid step of each level [m] (default 0.02)")
    atl.add_argument("--rpy", nargs=3, type=float, action="append", metavar=("ROLL", "PITCH", "YAW"),
                     help="a platform orientation [rad]; repeat for a set (default: the robot file's "
                          "cross_section rpy)")
    atl.add_argument("--yaw-range", nargs=3, metavar=("YAW_MIN", "YAW_MAX", "COUNT"),
                     help="COUNT yaws from YAW_MIN to YAW_MAX [rad] (roll = pitch = 0), added to --rpy")
    atl.add_argument("--conditions", default="", help="optional outside conditions, comma-separated: "
                     + ", ".join(cond.OPTIONAL))
    add_limit_arguments(atl)
    atl.add_argument("--scan-spacing", type=float, help="spacing of the seed scan [m] (default max(0.25, 5 alpha))")
    atl.add_argument("--no-refine", action="store_true", help="skip seeding from the neighbouring levels")
    atl.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                     help="processes of the embedded Dask cluster (default: the cores); 0: serial, in this process")
    atl.add_argument("--scheduler", metavar="ADDRESS", help="use the Dask cluster at tcp://host:port instead")
    atl.add_argument("--output", required=True, metavar="ATLAS.h5", help="the atlas file (HDF5, docs/atlas_format.md)")
    atl.add_argument("--json", metavar="FILE", help="also write the summary JSON here ('-': stdout)")
    atl.add_argument("--mesh", metavar="FILE.ply|FILE.stl", help="also write the envelope mesh (first orientation)")
    atl.add_argument("--plot", metavar="FILE.png", help="also write a figure (area against z, stacked levels)")
    atl.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_robot(atl)


def _add_atlas_query(sub) -> None:
    """The ``atlas-query`` command: a query of an atlas file."""
    aq = sub.add_parser("atlas-query", help="is a pose inside an atlas's nearest level? or that level's polygons; "
                        "JSON on stdout")
    aq.add_argument("--file", required=True, metavar="ATLAS.h5")
    what = aq.add_mutually_exclusive_group(required=True)
    what.add_argument("--position", nargs=3, type=float, metavar=("X", "Y", "Z"), help="G [m]: inside or not")
    what.add_argument("--z", type=float, help="altitude [m]: the cross-section of the nearest level")
    aq.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("ROLL", "PITCH", "YAW"),
                    help="platform orientation [rad]")


def _add_section(sub) -> None:
    """The ``section`` command: a cross-section."""
    sec = sub.add_parser("section", help="border of a horizontal cross-section of the workspace")
    add_section_arguments(sec)
    _add_robot(sec)
    sec.add_argument("--json", metavar="FILE", help="write the JSON result here instead of stdout")
    sec.add_argument("--csv", metavar="FILE", help="also write the border poses and their IK solutions as CSV")
    sec.add_argument("--plot", metavar="FILE.png", help="also write a figure of the border")
    sec.add_argument("--certify", action="store_true",
                     help="also certify every in border pose and polygon vertex (Kantorovich's theorem in ball "
                     "arithmetic: h, r0, r1 per pose in the JSON) and the section's cells (a Krawczyk test over "
                     "each cell: certified_area, undecided_area in the JSON); docs/method.md, section 7")
    sec.add_argument("--certify-depth", type=int, default=None, metavar="N",
                     help="bisect undecided cells at most N times (0 to 8; default: down to cells of 6.25 mm)")
    sec.add_argument("--certify-budget", type=int, default=None, metavar="N",
                     help="at most N cell tests (about 3 to 6 ms each on one core), spent level by level: the "
                     "cells left are undecided (default: no limit)")
    sec.add_argument("--workers", type=int, default=None, metavar="N",
                     help="processes that certify the cells (default: one per core)")
    sec.add_argument("--threads", type=int, default=1, metavar="N",
                     help="threads that solve the poses (default 1; 0: every core). The result does not depend "
                     "on it. One thread needs no numba when `make setup` compiled the kernels ahead of time: "
                     "the command starts sooner by the time numba takes to load, more than a second thread "
                     "saves on a section of less than a few seconds (docs/performance.md)")
    sec.add_argument("--dpi", type=int, default=150, help="resolution of --plot (default 150; 20 to 1200)")
    sec.add_argument("--extent", choices=("workspace", "robot"), default="workspace",
                     help="--plot spans the workspace's border (default; the winches in an inset) or the robot")


def _add_serve(sub) -> None:
    """The ``serve`` command: the node."""
    serve = sub.add_parser("serve", help="run the ROS 2 node until SIGINT/SIGTERM; ROS arguments "
                           "(namespace, remaps, -p, --params-file, --log-level) after --ros-args")
    serve.add_argument("--params", metavar="FILE", help="ROS parameter file (node: ros__parameters: layout)")
    serve.add_argument("--record", metavar="DIR", help="record every published border to a bag under DIR")


def _add_call(sub) -> None:
    """The ``call`` command: a running node's services."""
    call = sub.add_parser("call", help="call a running node's service, JSON on stdout")
    kinds = call.add_subparsers(dest="kind", required=True, parser_class=_Parser)
    for kind, text in (("ik", "inverse kinematics"), ("section", "cross-section"), ("check", "reachability"),
                       ("path", "whole-path reachability (~/check_path)"), ("fk", "forward kinematics (~/solve_fk)")):
        k = kinds.add_parser(kind, help=text)
        if kind == "section":
            add_section_arguments(k)
        elif kind == "path":
            k.add_argument("--file", required=True, metavar="PATH.csv|PATH.yaml", help="waypoints, as for path")
            k.add_argument("--step", type=float, default=0.0, help="largest sub-step [m] (0: the node's 0.01)")
            k.add_argument("--angle-step", type=float, default=0.0, help="largest sub-step [rad] (0: 0.01)")
            k.add_argument("--conditions", default="", help="optional outside conditions, comma-separated "
                           "(default: the node's default_conditions)")
            add_limit_arguments(k)
        elif kind == "fk":
            k.add_argument("--rest-length", nargs="+", type=float, required=True, metavar="L",
                           help="rest lengths [m], one per cable")
            k.add_argument("--guess", nargs=6, type=float, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                           help="a pose near the answer [m, rad] (default: the robot file's section start)")
            k.add_argument("--all", action="store_true", help="search for every pose (slower)")
        else:
            k.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="G [m]")
            k.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("ROLL", "PITCH", "YAW"),
                           help="platform orientation [rad]")
        if kind == "ik":
            k.add_argument("--all", action="store_true", help="search for every IK solution")
        if kind == "check":
            k.add_argument("--conditions", default="", help="optional outside conditions, comma-separated "
                           "(default: the node's default_conditions)")
        k.add_argument("--node", default="/cdpr_workspace",
                       help="node's full name, namespace included (default /cdpr_workspace)")
        if kind == "section":
            k.add_argument("--quiet", action="store_true", help="no progress on stderr")
            k.add_argument("--escape-bound", type=float, metavar="RATIO", help="escape bound's rest-length ratio "
                           "(default: the node's robot file's; inf: no bound)")
            k.add_argument("--certify", action="store_true",
                           help="certify every in border pose (the request's certify; docs/method.md, section 7)")
            k.add_argument("--certify-depth", type=int, default=None, metavar="N",
                           help="with --certify, also certify the section's cells, undecided ones bisected N "
                           "times (the request's certify_cells and certify_depth; slow: minutes at 5 cm)")
        k.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the answer")


def _add_bag(sub) -> None:
    """The ``bag`` command: bag tools."""
    bag = sub.add_parser("bag", help="bag tools")
    bag_tools = bag.add_subparsers(dest="tool", required=True, parser_class=_Parser)
    rec_tool = bag_tools.add_parser("recover", help="rebuild a finished, readable bag from what a killed "
                                    "recording left (the old file is kept as .orig)")
    rec_tool.add_argument("directory", metavar="DIR", help="bag directory")


def _add_record(sub) -> None:
    """The ``record`` command: recording topics."""
    rec = sub.add_parser("record", help="record topics to a bag (rosbag2 layout, MCAP), until SIGINT/SIGTERM")
    rec.add_argument("--output", "-o", required=True, metavar="DIR", help="bag directory to create")
    rec.add_argument("--duration", type=float, help="stop after this many seconds")
    rec.add_argument("topics", nargs="+", metavar="TOPIC")


def add_limit_arguments(parser: argparse.ArgumentParser) -> None:
    """The limits of the optional conditions (SI units)."""
    parser.add_argument("--max-tension", type=float,
                        help="tension limit of every cable [N] (default: each cable's own, the robot file's)")
    parser.add_argument("--min-tension", type=float, help="minimal tension [N] for min_tension")
    parser.add_argument("--min-rest-length", type=float, help="lower rest-length bound [m] for rest_length")
    parser.add_argument("--max-rest-length", type=float, help="upper rest-length bound [m] for rest_length")


def limits_of(args) -> Limits:
    """The limits options, checked by Limits (errors name the options)."""
    with _options_named():
        return Limits(max_tension=args.max_tension, min_tension=args.min_tension,
                      min_rest_length=args.min_rest_length, max_rest_length=args.max_rest_length)


@contextlib.contextmanager
def _options_named(renamed: dict | None = None):
    """The core's checks of a request, with the command line's names: an
    InputError "max_tension: ..." becomes the UsageError "--max-tension: ..."
    (``renamed``: fields whose option has another name)."""
    try:
        yield
    except InputError as error:
        field, _, reason = str(error).partition(": ")
        option = (renamed or {}).get(field, "--" + field.replace("_", "-"))
        raise UsageError(f"{option}: {reason}") from None


def add_section_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of a cross-section request, shared by ``section`` and ``call section``."""
    parser.add_argument("--z", type=float, help="altitude of G [m] (default: the robot file's)")
    parser.add_argument("--alpha", type=float, help=f"grid step [m] (default {DEFAULT_ALPHA}; call: the node's "
                        "default_alpha)")
    parser.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"),
                        help="start pose inside the workspace [m] (default: the robot file's)")
    parser.add_argument("--rpy", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"),
                        help="platform orientation [rad] (default: the robot file's)")
    parser.add_argument("--conditions", default="",
                        help="optional outside conditions, comma-separated: " + ", ".join(cond.OPTIONAL)
                        + " (singular and no_solution are always on)")
    add_limit_arguments(parser)
    parser.add_argument("--max-poses", type=int, help=f"pose budget (default {DEFAULT_MAX_POSES}; call: the "
                        "node's max_poses)")
    parser.add_argument("--time-budget", type=float, help="compute budget [s] (default: none; call: the node's "
                        "time_budget)")
    parser.add_argument("--region", nargs=4, type=float, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                        help="bounding region [m] (default: the winches' bounding box)")
    parser.add_argument("--polygon-tolerance", type=float,
                        help="tolerance [m] of the polygonal border's vertices (default 0.001); 0: no polygons")


def section_request(args, robot):
    """Build a validated request from parsed options (SI units)."""
    if not robot.has_section and (args.z is None or args.start is None):
        missing = " and ".join(o for o, v in (("--z", args.z), ("--start", args.start)) if v is None)
        raise UsageError(f"{missing}: the robot file {robot.source!r} has no cross_section (altitude, start) "
                         f"to default to; give {missing} or add cross_section to the file")
    z = robot.section_altitude if args.z is None else args.z
    start = robot.start_xy if args.start is None else tuple(args.start)
    rpy = robot.section_rpy if args.rpy is None else tuple(args.rpy)
    _finite(rpy, "--rpy")
    from .section.border import SectionRequest  # numba's compiler only for the commands that propagate
    from .section.polygons import TOLERANCE as POLYGON_TOLERANCE

    return SectionRequest(
        altitude=float(z),
        alpha=float(DEFAULT_ALPHA if args.alpha is None else args.alpha),
        start=(float(start[0]), float(start[1])),
        rotation=rpy_to_matrix(rpy),
        conditions=tuple(cond.parse_names(args.conditions)),
        limits=limits_of(args),
        max_poses=DEFAULT_MAX_POSES if args.max_poses is None else args.max_poses,
        region=tuple(args.region) if args.region else None,
        time_budget=args.time_budget,
        polygon_tolerance=_polygon_tolerance(POLYGON_TOLERANCE if args.polygon_tolerance is None
                                             else args.polygon_tolerance),
        threads=_threads(args.threads),
    )


def _threads(value: int) -> int | None:
    if value < 0:
        raise UsageError(f"--threads: got {value!r}, expected a thread count, or 0 for every core")
    return value or None


def _polygon_tolerance(value: float) -> float | None:
    _finite([value], "--polygon-tolerance")
    if value < 0:
        raise UsageError(f"--polygon-tolerance: got {value!r}, expected a positive length (m) or 0 for none")
    return value if value > 0 else None


def _run_ik(args) -> int:
    position = _finite(args.position, "--position")
    rpy = _finite(args.rpy, "--rpy")
    robot = _load_robot(args)
    solutions = solve_ik(robot, position, rpy_to_matrix(rpy), all_solutions=args.all)
    print(dumps(ik_document(robot, position, rpy, solutions)))
    if not solutions:
        print(f"cdpr-workspace: no IK solution found at position {position} m, rpy {rpy} rad "
              "(\"solutions\": [])", file=sys.stderr)
    return 0


def _run_check(args) -> int:
    from .kinematics.seeds import SeedTable
    from .reach.pose_check import check_pose

    position = _finite(args.position, "--position")
    rpy = _finite(args.rpy, "--rpy")
    robot = _load_robot(args)
    # The node's seeds (a function of the robot alone): the same answer as ~/check_pose.
    check = check_pose(robot, position, rpy_to_matrix(rpy), cond.parse_names(args.conditions), table=SeedTable(robot))
    print(dumps(check_document(position, rpy, check)))
    return 0


def _run_fk(args) -> int:
    from .kinematics.fk import solve_fk

    rest = _finite(args.rest_length, "--rest-length")
    guess = _finite(args.guess, "--guess") if args.guess else None
    robot = _load_robot(args)
    found = solve_fk(robot, rest, None if guess is None else guess[:3],
                     None if guess is None else rpy_to_matrix(guess[3:]), all_solutions=args.all)
    print(dumps(fk_document(robot, rest, found)))
    if not found:
        print(f"cdpr-workspace: no pose found for the rest lengths {rest} m (\"solutions\": [])", file=sys.stderr)
    return 0


def _run_path(args) -> int:
    from .reach.path import PathRequest, check_path, check_substeps, read_path_file

    _check_outputs(args, ("json", "plot"))
    robot = _load_robot(args)
    positions, rpy = read_path_file(args.file)
    limits = limits_of(args)
    request = PathRequest(positions, None if rpy is None else list(rpy), tuple(cond.parse_names(args.conditions)),
                          limits, args.step, args.angle_step)
    from .kinematics.seeds import SeedTable

    # The start from the node's seeds (a function of the robot alone): the same answer as ~/check_path.
    seeds = SeedTable(robot)
    result = check_path(robot, request, table=seeds)
    _emit_json(args.json, dumps(path_document(result), compact=True))
    if args.plot:
        from .report.plotting import plot_path

        dense = check_substeps(robot, request, table=seeds)
        _writing(lambda: plot_path(result, robot, args.plot, substeps=dense), args.plot, "--plot")
    first = result.first_violation
    print(f"cdpr-workspace: {len(positions)} waypoints, {result.stats['substeps']} sub-steps, "
          f"{result.stats['seconds']:.3f} s; " + ("reachable" if first is None else
          f"first violation: {first.condition} at {first.arc_length:.4f} m of {result.stats['arc_length']:.4f} m"),
          file=sys.stderr)
    return 0


def _run_atlas(args) -> int:
    from .atlas.levels import AtlasRequest, atlas, close_client, envelope_mesh, make_client

    _check_outputs(args, ("output", "json", "plot", "mesh"))
    if args.mesh and Path(args.mesh).suffix.lower() not in (".ply", ".stl"):
        raise UsageError(f"--mesh: {args.mesh!r}, expected a .ply or .stl file name")
    if args.workers < 0:
        raise UsageError(f"--workers: got {args.workers}, expected 0 (serial) or more")
    orientations = [tuple(_finite(r, "--rpy")) for r in (args.rpy or [])]
    if args.yaw_range:
        try:
            y0, y1, count = float(args.yaw_range[0]), float(args.yaw_range[1]), int(args.yaw_range[2])
        except ValueError:
            raise UsageError(f"--yaw-range: got {args.yaw_range}, expected YAW_MIN YAW_MAX COUNT (rad, rad, "
                             "an integer)") from None
        if not (1 <= count <= 1000 and math.isfinite(y0) and math.isfinite(y1)):
            raise UsageError(f"--yaw-range: got {args.yaw_range}, expected finite yaws and 1 to 1000 of them")
        orientations += [(0.0, 0.0, float(v)) for v in np.linspace(y0, y1, count)]
    robot = _load_robot(args)
    limits = limits_of(args)
    z_min, z_max, dz = _finite(args.z, "--z")
    request = AtlasRequest(z_min, z_max, dz, alpha=_finite([args.alpha], "--alpha")[0],
                           orientations=tuple(orientations) or (robot.section_rpy,),
                           conditions=tuple(cond.parse_names(args.conditions)), limits=limits,
                           scan_spacing=args.scan_spacing, refine=not args.no_refine)
    request.check(robot)  # before starting any worker
    from tqdm import tqdm

    client = make_client(args.workers, args.scheduler)
    try:
        levels = len(request.altitudes()) * len(request.orientations)
        passes = 2 if request.refine else 1  # each level computed, then refined (atlas.atlas)
        with tqdm(total=levels * passes, unit="step", file=sys.stderr, disable=args.quiet,
                  desc=f"atlas: {levels} levels x {passes} passes") as bar:
            def progress(done, total):
                bar.total = total
                bar.update(done - bar.n)

            result = atlas(robot, request, client=client, progress=progress)
    finally:
        close_client(client)
    from .atlas.file import write_atlas

    _writing(lambda: write_atlas(result, args.output), args.output, "--output")
    summary = result.summary()
    if args.json:
        _emit_json(None if args.json == "-" else args.json, json.dumps(summary, indent=1))
    if args.mesh:
        _writing(lambda: envelope_mesh(result).export(args.mesh), args.mesh, "--mesh")
    if args.plot:
        from .report.plotting import plot_atlas

        _writing(lambda: plot_atlas(result, args.plot), args.plot, "--plot")
    z_range = summary["z_range"][0]
    print(f"cdpr-workspace: {summary['stats']['levels']} levels, {summary['stats']['sections']} cross-sections, "
          f"{summary['stats']['seconds']:.1f} s on {summary['stats']['workers'] or 'no'} workers; volume "
          f"{summary['volume'][0]:.3f} m^3" + (f", z from {z_range[0]:g} to {z_range[1]:g} m" if z_range else
                                                ", no workspace") + f"; {args.output}", file=sys.stderr)
    return 0


def _run_atlas_query(args) -> int:
    from .atlas.file import query, query_section

    rpy = _finite(args.rpy, "--rpy")
    if args.z is not None:
        answer = query_section(args.file, _finite([args.z], "--z")[0], rpy)
    else:
        answer = query(args.file, _finite(args.position, "--position"), rpy)
    json.dump(answer, sys.stdout, indent=2)
    sys.stdout.write("\n")
    if answer["out_of_range"]:
        print(f"cdpr-workspace: out of the atlas's range: {answer['out_of_range']}", file=sys.stderr)
    return 0


def _certify_options(args) -> tuple[int | None, int]:
    """--certify-depth, --certify-budget and --workers, checked (before any work)."""
    from .certify.cells import check_budget, check_depth

    budget = getattr(args, "certify_budget", None)  # (the offline section's only)
    if not args.certify:
        given = next(o for o, v in (("--certify-depth", args.certify_depth), ("--certify-budget", budget),
                                    ("--workers", getattr(args, "workers", None))) if v is not None)
        raise UsageError(f"{given}: only with --certify")
    with _options_named():
        if args.certify_depth is not None:
            check_depth(args.certify_depth)
        check_budget(budget)
    workers = getattr(args, "workers", None)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if not 1 <= workers <= 256:
        raise UsageError(f"--workers: got {workers}, expected 1 to 256 processes")
    return args.certify_depth, workers


def _cut(summary: dict) -> str:
    """"; truncated: why" for a certification summary cut by a budget or a cancel."""
    return f"; truncated: {summary['truncated_reason']}" if summary.get("truncated") else ""


def _run_section(args) -> int:
    _check_outputs(args, ("json", "csv", "plot"))
    if not 20 <= args.dpi <= 1200:
        raise UsageError(f"--dpi: got {args.dpi}, expected 20 to 1200 (dots per inch)")
    depth = workers = None
    if args.certify or any(v is not None for v in (args.certify_depth, args.certify_budget, args.workers)):
        depth, workers = _certify_options(args)
    robot = _load_robot(args)
    request = section_request(args, robot)
    # (numba's compiler only for the commands that propagate)
    from .report.pipeline import cells_unavailable, run_section
    from .section.border import check_request

    with _options_named({"altitude": "--z"}):  # (before any work; cross_section checks it again)
        check_request(robot, request)

    started = time.monotonic()
    bar = None

    def cells_progress(done, total):
        nonlocal bar
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="cell", file=sys.stderr, desc="certify cells", leave=False)
        bar.total = total
        bar.update(done - bar.n)

    # --certify certifies the cells too where they can be; where not (a crane,
    # interference, stability), the border poses alone, saying so, unless
    # --certify-depth asked for the cells (then the refusal says why).  A
    # redundant robot's cells take --certify-depth: at the default 5 cm grid and
    # depth, CoGiRo-size-8's 157 m^2 would take hours.
    cells = bool(args.certify)
    reason = cells_unavailable(robot, request) if cells and args.certify_depth is None else ""
    if not reason and cells and args.certify_depth is None and robot.n_cables > 6:
        reason = (f"the cells of a robot of {robot.n_cables} cables are certified when --certify-depth asks for "
                  "them (many more cells than six cables': docs/method.md, section 11)")
    if reason:
        cells = False
        print(f"cdpr-workspace: {reason}: the border poses are certified, the cells are not", file=sys.stderr)
    try:
        run = run_section(robot, request, certify=args.certify, cells=cells, depth=depth, budget=args.certify_budget,
                          workers=workers or 1, on_section=_print_section, on_certificates=_print_certificates,
                          cells_progress=cells_progress)
    finally:
        if bar is not None:
            bar.close()
    if run.cells is not None:
        _print_cells(run.cells)
    elif run.cells_skipped:
        print(f"cdpr-workspace: {run.cells_skipped}", file=sys.stderr)
    result, certificates, cells = run.section, run.certificates, run.cells
    _emit_json(args.json, dumps(run.document(), compact=True))
    if args.csv:
        from .report.plotting import write_csv

        _writing(lambda: write_csv(result, robot, args.csv), args.csv, "--csv")
    if args.plot:
        from .report.plotting import plot_section

        _writing(lambda: plot_section(result, robot, args.plot, dpi=args.dpi, extent=args.extent,
                                      certificates=certificates, cells=cells), args.plot, "--plot")
    if args.certify:
        print(f"cdpr-workspace: section and certification, {time.monotonic() - started:.1f} s", file=sys.stderr)
    return 0


def _print_section(section) -> None:
    stats = section.stats
    print(f"cdpr-workspace: {stats['border_poses']} border poses, {stats['poses_solved']} poses solved, "
          f"{stats['seconds']:.2f} s" + (f"; truncated: {stats['truncated_reason']}" if stats["truncated"] else ""),
          file=sys.stderr)


def _print_certificates(certificates) -> None:
    s = certificates.summary.as_dict()
    print(f"cdpr-workspace: certified {s['in_poses_certified']} of {s['in_poses']} in border poses and "
          f"{s['vertices_certified']} of {s['vertices']} polygon vertices, {s['seconds']:.1f} s" + _cut(s),
          file=sys.stderr)


def _print_cells(cells) -> None:
    s = cells.summary.as_dict()
    print(f"cdpr-workspace: certified in {s['certified_area']:.4f} m^2, out {s['certified_out_area']:.4f} m^2, "
          f"undecided {s['undecided_area']:.4f} m^2 (depth {s['depth']}, {s['cells_tested']} cells tested, "
          f"{s['steps_certified']} of {s['steps']} steps of one branch), {s['seconds']:.1f} s" + _cut(s),
          file=sys.stderr)


def _check_outputs(args, options) -> None:
    """Every output file is checked before the work, so nothing is computed or
    printed and then refused ('-' is stdout)."""
    for option in options:
        value = getattr(args, option)
        if value and value != "-":
            _checked_path(value, "--" + option)
    plot = getattr(args, "plot", None)
    if plot and Path(plot).suffix.lower().lstrip(".") not in PLOT_FORMATS:
        raise UsageError(f"--plot: {plot!r} has no figure suffix, expected one of "
                         + ", ".join("." + f for f in PLOT_FORMATS))


def _emit_json(path: str | None, payload: str) -> None:
    """The JSON result to the file given, else to stdout."""
    if path:
        _write(path, payload + "\n", "--json")
    else:
        sys.stdout.write(payload + "\n")


def _checked_path(path: str, option: str) -> None:
    target = Path(path)
    parent = target.resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{option}: directory {str(parent)!r} does not exist")
    if target.is_dir():
        raise UsageError(f"{option}: {path!r} is a directory, expected a file name")
    if target.exists() and not target.is_file():
        raise UsageError(f"{option}: {path!r} is not a regular file")
    # Writable now, before any work (opened without truncating; a file made
    # for the test is removed again).
    existed = target.exists()
    try:
        os.close(os.open(target, os.O_WRONLY | os.O_CREAT, 0o644))
    except OSError as error:
        raise UsageError(f"{option}: cannot write {path!r} ({error.strerror or error})") from None
    if not existed:
        target.unlink(missing_ok=True)


def _writing(write, path: str, option: str) -> None:
    try:
        write()
    except OSError as error:
        raise UsageError(f"{option}: cannot write {path!r} ({error.strerror or error})") from None


def _write(path: str, text: str, option: str) -> None:
    _checked_path(path, option)

    def write():
        with open(path, "w") as f:
            f.write(text)

    _writing(write, path, option)


def _run_serve(args) -> int:
    from .ros.node import serve

    return serve(args.params, args.record, args.ros_args)


def _run_call(args) -> int:
    from .ros.client import run

    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise UsageError(f"--timeout: got {args.timeout!r}, expected a positive number of seconds")
    if args.kind in ("ik", "check"):
        _finite(args.position, "--position")
        _finite(args.rpy, "--rpy")
    elif args.kind == "path":
        _finite([args.step, args.angle_step], "--step")
    elif args.kind == "fk":
        _finite(args.rest_length, "--rest-length")
        if args.guess:
            _finite(args.guess, "--guess")
    else:
        for option, values in (("--z", [args.z] if args.z is not None else []), ("--start", args.start or []),
                               ("--rpy", args.rpy or []), ("--alpha", [args.alpha] if args.alpha is not None else [])):
            _finite(values, option)
        if args.max_poses is not None and not 0 < args.max_poses <= 2**32 - 1:
            raise UsageError(f"--max-poses: got {args.max_poses}, expected a positive integer at most {2**32 - 1}")
        if args.certify_depth is not None:
            _certify_options(args)
    return run(args.kind, args)


def _run_record(args) -> int:
    from .ros.recorder import record

    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration: got {args.duration!r}, expected a positive number of seconds")
    return record(args.output, args.topics, args.duration)


def _run_bag(args) -> int:
    from .ros.bag import recover

    done = recover(args.directory)
    print(json.dumps(done.as_dict()))
    if done.complete:
        print(f"cdpr-workspace: {args.directory}: already complete, nothing changed", file=sys.stderr)
    else:
        print(f"cdpr-workspace: recovered {done.messages} messages on {done.topics} topics"
              + (f"; skipped {done.damaged_regions} damaged regions ({done.dropped_bytes} bytes)"
                 if done.damaged_regions else "")
              + (f"; dropped {done.dropped_messages} messages of unknown channels" if done.dropped_messages else "")
              + f"; the original is kept as {done.backup}", file=sys.stderr)
    return 0


COMMANDS = {"atlas": _run_atlas, "atlas-query": _run_atlas_query, "bag": _run_bag, "check": _run_check, "fk": _run_fk,
            "ik": _run_ik,
            "path": _run_path, "section": _run_section, "serve": _run_serve, "call": _run_call,
            "record": _run_record}


#: Input errors of core modules that commands import on demand.
def _is_input_error(error: Exception) -> bool:
    """Errors reported in one line with exit code 2: the user's input, or what
    cannot be carried out here (cdpr_workspace.errors)."""
    return isinstance(error, (InputError, OperationError))


def main(argv: Sequence[str] | None = None) -> int:
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        ros_args: list[str] = []
        if "--ros-args" in argv:  # as launch and ros2 run pass them: for serve only
            k = argv.index("--ros-args")
            argv, ros_args = argv[:k], argv[k:]
        args = build_parser().parse_args(argv)
        if ros_args and args.command != "serve":
            raise UsageError(f"--ros-args: only the serve command takes ROS arguments, not {args.command}")
        args.ros_args = ros_args
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into a reader that stopped (| head): not an error of ours.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as error:
        if not _is_input_error(error):
            raise
        print(f"cdpr-workspace: error: {error}", file=sys.stderr)
        if "cdpr_workspace.ros.client" in sys.modules:
            from .ros.client import NodeNotFound

            if isinstance(error, NodeNotFound):
                return EXIT_NO_NODE
        return EXIT_USAGE


def workspace_node() -> int:
    """The node executable ``lib/cdpr_workspace/workspace_node`` that ``ros2 run`` and
    launch start: ``cdpr-workspace serve`` with the same arguments
    (``[--params F] [--record DIR] [--ros-args ...]``)."""
    return main(["serve", *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
