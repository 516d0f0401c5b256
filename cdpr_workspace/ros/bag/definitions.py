"""Message definitions as a bag stores them: the ``ros2msg`` schema of a type
(its .msg text and its dependencies') and its RIHS01 type hash, read from the
files the type's package installs."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

from .errors import BagError

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80


def _share_dir(package: str) -> Path:
    """share/<package> under AMENT_PREFIX_PATH, else under this interpreter's
    prefix (the venv, where the ros-jazzy wheels install, with no variable set)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        path = Path(prefix) / "share" / package
        if path.is_dir():
            return path
    raise BagError(f"type: package {package!r} is not installed")


def _split(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/PointCloud2' -> ('sensor_msgs', 'PointCloud2')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"type: {type_name!r} is not of the form package/msg/Type")


def msg_text(type_name: str) -> str:
    package, name = _split(type_name)
    path = _share_dir(package) / "msg" / f"{name}.msg"
    if not path.is_file():
        raise BagError(f"type: no message definition {str(path)!r}")
    return path.read_text()


def _dependencies(package: str, text: str) -> list[str]:
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0]:
            continue
        field_type = re.sub(r"\[.*?\]$", "", line.split()[0])
        field_type = re.sub(r"<=\d+$", "", field_type)
        if len(line.split()) > 2 and "=" in line:  # a constant
            continue
        if field_type in PRIMITIVES:
            continue
        if "/" not in field_type:
            field_type = "std_msgs/Header" if field_type == "Header" else f"{package}/{field_type}"
        dep_package, dep_name = field_type.split("/")[0], field_type.split("/")[-1]
        found.append(f"{dep_package}/msg/{dep_name}")
    return found


def schema_text(type_name: str) -> str:
    """The ``ros2msg`` schema of a type: its .msg text, then each dependency once
    (recursively) after a separator line and ``MSG: pkg/Type``."""
    package, _ = _split(type_name)
    main = msg_text(type_name)
    parts = [main.rstrip("\n")]
    seen = {type_name}
    queue = _dependencies(package, main)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = msg_text(dep)
        dep_package, dep_name = _split(dep)
        parts.append(f"{SEPARATOR}\nMSG: {dep_package}/{dep_name}\n{text.rstrip(chr(10))}")
        queue.extend(_dependencies(dep_package, text))
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type, from the .json its package installs."""
    package, name = _split(type_name)
    path = _share_dir(package) / "msg" / f"{name}.json"
    try:
        hashes = json.loads(path.read_text())["type_hashes"]
    except (OSError, KeyError, ValueError):
        return ""
    return next((h["hash_string"] for h in hashes if h["type_name"] == f"{package}/msg/{name}"), "")
