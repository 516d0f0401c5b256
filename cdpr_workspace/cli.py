"""Command line: ``cdpr-workspace ik | section | serve | call | record``.

Results are JSON on stdout, SI units.  Bad arguments or configuration give one
line on stderr naming the field, and exit code 2; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from .pose import PoseError, rpy_to_matrix
from .robot import ConfigError, load_robot

EXIT_USAGE = 2


class UsageError(ValueError):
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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cdpr-workspace",
        description="Inverse kinematics and workspace cross-sections of cable-driven parallel "
        "robots with six sagging cables (SI units: m, N, rad).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ik = sub.add_parser("ik", help="inverse kinematics of one pose, JSON on stdout")
    ik.add_argument("--position", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"), help="G [m]")
    ik.add_argument("--rpy", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("ROLL", "PITCH", "YAW"),
                    help="platform orientation [rad], R = Rz(yaw) Ry(pitch) Rx(roll)")
    ik.add_argument("--all", action="store_true", help="search for every IK solution")
    _add_robot(ik)
    return parser


def ik_payload(robot, position, rpy, solutions) -> dict:
    """JSON shape of an IK answer, shared by ``ik`` and ``call ik``."""
    return {
        "robot": robot.name if hasattr(robot, "name") else robot,
        "position": list(position),
        "rpy": list(rpy),
        "solutions": [s.as_dict() for s in solutions],
    }


def _run_ik(args) -> int:
    from .ik import solve_ik

    position = _finite(args.position, "--position")
    rpy = _finite(args.rpy, "--rpy")
    robot = load_robot(args.robot)
    solutions = solve_ik(robot, position, rpy_to_matrix(rpy), all_solutions=args.all)
    json.dump(ik_payload(robot, position, rpy, solutions), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


COMMANDS = {"ik": _run_ik}


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except (UsageError, ConfigError, PoseError) as error:
        print(f"cdpr-workspace: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
