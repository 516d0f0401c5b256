"""The node's parameters: one table, validated once into an immutable snapshot.

A request reads the node's :class:`Settings` once, at its start, and keeps that
snapshot to the end: a live parameter change (``set_parameters``) builds and
validates a new snapshot (loading the new robot file, if it changed) and swaps it
in only when everything is valid, so a section in flight finishes on the robot
and defaults it started with, and a bad value leaves the old ones serving.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass

from ..compiled import threads
from ..errors import InputError
from ..kinematics.seeds import SeedTable
from ..model import conditions as cond
from ..model.config_file import ConfigError as FileError
from ..model.config_file import check_keys, parse_yaml, read_text, short
from ..model.robot import ConfigError, Robot, load_robot
from .convert import RequestError, condition_names


@dataclass(frozen=True)
class Parameter:
    name: str
    default: object
    description: str
    #: Settable at run time; the others are read once at start-up.
    live: bool
    #: The default as docs/ros.md shows it, when the value depends on the machine.
    shown_default: str | None = None

    def row(self) -> str:
        """This parameter's row of the table in docs/ros.md."""
        if self.shown_default is not None:
            default = self.shown_default
        elif isinstance(self.default, bool):
            default = str(self.default).lower()
        elif isinstance(self.default, str):
            default = f"`{self.default}`" if self.default else '`""`'
        elif isinstance(self.default, list):
            default = "`[" + ", ".join(v if v else '""' for v in self.default) + "]`"
        else:
            default = str(self.default)
        return f"| `{self.name}` | {default} | {'yes' if self.live else 'no'} | {self.description} |"


PARAMETERS = (
    Parameter("robot_file", "", "robot YAML file; empty: the built-in MARIONET-CRANE", True),
    Parameter("frame_id", "world", "frame of the published border (REP 103: metres, z up)", True),
    Parameter("default_alpha", 0.05, "grid step [m] of requests that give alpha = 0", True),
    Parameter("default_conditions", ["tension", "ground"],
              "optional outside conditions of requests that name none: " + ", ".join(cond.OPTIONAL), True),
    Parameter("max_poses", 500_000, "pose budget of requests that give max_poses = 0", True),
    Parameter("time_budget", 0.0, "compute budget [s] of requests that give 0; 0: none", True),
    Parameter("section_threads", 1, "threads a cross-section (or an atlas level computed in the node) solves "
              "its poses on; 1 leaves the other cores to check_pose and the fast services; 0: every core", True),
    Parameter("record", False, "record every published border to a bag (`--record DIR` sets it)", False),
    Parameter("bag_directory", "bags", "directory under which each run's bag "
              "`<namespace>_<node>_<timestamp>/` is created", False),
    Parameter("compute_on_start", False, "compute and publish the robot file's cross-section on start", False),
    Parameter("warm_up", True, "run each compiled request path once before serving, so no first request "
              "waits for numba (about 2 s with numba's cache filled by make setup; without it numba compiles "
              "for about 100 s, and the log says so)", False),
    Parameter("atlas_schedulers", [""], "Dask schedulers (`tcp://` or `tls://host:port`) an atlas goal may name; "
              "a Dask cluster runs the code it sends, so none by default, and a goal naming another address is "
              "refused", False),
    Parameter("atlas_max_workers", os.cpu_count() or 1, "most local Dask processes an atlas goal may start",
              False, shown_default="the cores"),
    Parameter("dask_tls_ca_file", "", "Dask TLS: CA certificate file; with dask_tls_cert and dask_tls_key, "
              "every scheduler connection is TLS-encrypted and authenticated; empty: no TLS", False),
    Parameter("dask_tls_cert", "", "Dask TLS: this node's client certificate file", False),
    Parameter("dask_tls_key", "", "Dask TLS: this node's client key file", False),
)


def parameter_table() -> str:
    """The table of docs/ros.md (scripts/parameter_table.py writes it there)."""
    return "\n".join(["| parameter | default | live | meaning |", "|---|---|---|---|",
                      *(p.row() for p in PARAMETERS)])


LIVE = tuple(p.name for p in PARAMETERS if p.live)


#: A frame id as tf2 takes it, bounded in length.
MAX_FRAME_ID = 256
FRAME_ID = re.compile(r"[A-Za-z0-9_./-]{1,%d}" % MAX_FRAME_ID)
#: Grid steps a node's default_alpha may take [m]: finer than 10 um makes grids
#: no region fits, coarser than 100 m has no border to find.
ALPHA_RANGE = (1e-5, 100.0)


class SettingsError(InputError):
    """A parameter value the node cannot use; the message names the parameter."""


@dataclass(frozen=True)
class Settings:
    """What a request needs from the node's parameters, validated (SI units)."""

    robot: Robot
    robot_file: str
    frame_id: str
    default_alpha: float  # m
    default_conditions: tuple[str, ...]
    max_poses: int
    time_budget: float | None  # s; None: no budget
    section_threads: int  # of numba's pool, at least 1
    #: check_pose's seeds, a function of the robot alone (kinematics.seeds.SeedTable).
    seeds: SeedTable


def settings_from(values: dict, current: Settings | None = None, reload_robot: bool = False) -> Settings:
    """Validate parameter ``values`` (name -> value, the live ones) into Settings.

    The robot file is loaded when it differs from ``current``'s, or when
    ``reload_robot`` (robot_file set again, e.g. after the file was edited).
    """
    robot_file = str(values["robot_file"])
    if current is not None and robot_file == current.robot_file and not reload_robot:
        robot, seeds = current.robot, current.seeds
    else:
        try:
            robot = load_robot(robot_file or None)
        except ConfigError as error:
            raise SettingsError(f"parameter robot_file: {error}") from None
        seeds = SeedTable(robot)
    frame_id = str(values["frame_id"]).strip()
    if not FRAME_ID.fullmatch(frame_id):
        raise SettingsError(f"parameter frame_id: got {short(frame_id)}, expected a frame name such as 'world' "
                            f"(1 to {MAX_FRAME_ID} letters, digits, '_', '/', '.', '-')")
    alpha = float(values["default_alpha"])
    if not (ALPHA_RANGE[0] <= alpha <= ALPHA_RANGE[1]):
        raise SettingsError(f"parameter default_alpha: got {alpha!r}, expected a grid step from "
                            f"{ALPHA_RANGE[0]:g} to {ALPHA_RANGE[1]:g} m")
    max_poses = int(values["max_poses"])
    if max_poses < 1:
        raise SettingsError(f"parameter max_poses: got {max_poses!r}, expected a positive integer")
    budget = float(values["time_budget"])
    if not (budget >= 0 and math.isfinite(budget)):
        raise SettingsError(f"parameter time_budget: got {budget!r}, expected >= 0 (s; 0: no budget)")
    section_threads = values["section_threads"]
    if section_threads == 0:
        section_threads = threads.default_threads()
    why = threads.check(section_threads)
    if why:
        raise SettingsError(f"parameter section_threads: {why} (0: every core)")
    try:
        conditions = condition_names(values["default_conditions"], ())
    except RequestError as error:
        raise SettingsError(f"parameter default_conditions: {error}") from None
    return Settings(robot=robot, robot_file=robot_file, frame_id=frame_id, default_alpha=alpha,
                    default_conditions=conditions, max_poses=max_poses, time_budget=budget or None,
                    section_threads=int(section_threads), seeds=seeds)


def cluster_policy(values: dict):
    """The atlas's Dask policy (atlas.ClusterPolicy) from the read-only
    parameters; SettingsError naming the parameter."""
    from ..atlas.levels import AtlasError, ClusterPolicy

    workers = values["atlas_max_workers"]
    if not (isinstance(workers, int) and 0 <= workers <= 256):
        raise SettingsError(f"parameter atlas_max_workers: got {workers!r}, expected 0 to 256 processes")
    names = ("dask_tls_ca_file", "dask_tls_cert", "dask_tls_key")
    files = [str(values[n]) for n in names]
    if any(files) and not all(files):
        missing = ", ".join(n for n, f in zip(names, files) if not f)
        raise SettingsError(f"parameter {missing}: empty, expected all three Dask TLS files or none")
    for name, path in zip(names, files):
        if path and not os.path.isfile(path):
            raise SettingsError(f"parameter {name}: {path[:200]!r} is not a readable file")
    try:
        return ClusterPolicy(allowed=tuple(a for a in values["atlas_schedulers"] if str(a).strip()),
                             max_workers=workers, tls=tuple(files) if all(files) else None,
                             source="parameter atlas_schedulers")
    except AtlasError as error:
        raise SettingsError(str(error)) from None


#: Parameters every ROS 2 node has.
STANDARD = ("use_sim_time", "start_type_description_service")


def _node_name(ros_arguments: list[str], default: str) -> str:
    for k, arg in enumerate(ros_arguments[:-1]):
        source, _, target = ros_arguments[k + 1].partition(":=")
        # "__node:=name", or "node:__node:=name" (a rule for one node)
        if arg in ("-r", "--remap") and source.split(":")[-1] == "__node":
            return target
    return default


def _ours(key: str, node_name: str) -> bool:
    """Whether a params-file node key applies to this node (rcl's wildcards included)."""
    last = str(key).rstrip("/").split("/")[-1]
    return last in ("*", "**", node_name)


def check_parameter_files(params_file: str | None, ros_arguments: list[str], default_name: str) -> list[str]:
    """Refuse, before the node starts, a parameter this node does not have in a
    params file (its own entries) or a ``-p`` argument: rclpy would ignore it and
    ``robot_fle:`` would silently serve the built-in robot.  Files are read
    strictly (size, UTF-8, duplicate keys), with the line and a suggestion.
    Returns warnings: a params file with no entry for this node (after ``-r
    __node:=winch_ws`` its ``cdpr_workspace:`` key applies to nothing)."""
    known = [p.name for p in PARAMETERS] + list(STANDARD)
    node_name = _node_name(ros_arguments, default_name)
    warnings = []
    files = ([params_file] if params_file else []) + [
        ros_arguments[k + 1] for k, arg in enumerate(ros_arguments[:-1]) if arg == "--params-file"]
    for path in files:
        try:
            data = parse_yaml(read_text(path, "--params-file"), path, "--params-file")
            if not isinstance(data, dict):
                raise SettingsError(f"--params-file: {path!r} is not a YAML mapping of node names")
            if data and not any(_ours(key, node_name) for key in data):
                warnings.append(f"--params-file: {short(path)} has no entry for the node {node_name!r} (keys: "
                                f"{short(', '.join(map(str, data)))}): none of its parameters apply; name the "
                                f"node's key {node_name!r}, '/**/{node_name}' or '/**'")
            for key, entry in data.items():
                if not _ours(key, node_name):
                    continue
                if not isinstance(entry, dict) or not isinstance(entry.get("ros__parameters"), dict):
                    raise SettingsError(f"--params-file: {path!r}: {key!r} must hold a ros__parameters mapping")
                check_keys(entry["ros__parameters"], known, f"{key}.ros__parameters", path, kind="parameter")
        except FileError as error:
            raise SettingsError(str(error)) from None
    for k, arg in enumerate(ros_arguments[:-1]):
        if arg in ("-p", "--param"):
            name = ros_arguments[k + 1].split(":=", 1)[0]
            try:
                check_keys({name: None}, known, "", "<-p>", kind="parameter")
            except FileError as error:
                raise SettingsError(str(error)) from None
    return warnings
