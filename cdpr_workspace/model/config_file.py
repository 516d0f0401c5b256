"""Reading configuration files strictly: robot files and the node's parameter files.

A typo must not pass silently (``lenght_unit: cm`` once made a robot 100 times
too large), and a small file must not cost gigabytes (a YAML alias bomb).  So:

- a file is read only if it is a regular file of at most MAX_BYTES, in UTF-8;
- duplicate keys are refused; anchors and aliases are allowed (PyYAML writes
  them for shared objects) and cost nothing when loaded (an alias is the same
  Python object, never a copy): what made an alias bomb expensive was printing
  it, and every echo is bounded (reprlib);
- :func:`check_keys` refuses unknown keys, naming the file, the line and the
  nearest known key ("did you mean ...");
- every value echoed in a message is cut to ECHO_CHARS characters (:func:`short`).

Errors are :class:`ConfigError` with the field and the reason, for the command
line and the services to pass through unchanged.
"""

from __future__ import annotations

import difflib
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError

#: Largest configuration file read [bytes].
MAX_BYTES = 1_000_000
#: Longest echo of a value in an error message [characters].
ECHO_CHARS = 80

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class ConfigError(InputError):
    """A configuration that cannot be used; the message names the field."""


_ECHO = reprlib.Repr()
_ECHO.maxlevel, _ECHO.maxlist, _ECHO.maxtuple, _ECHO.maxdict = 3, 6, 6, 4
_ECHO.maxstring = _ECHO.maxother = _ECHO.maxlong = ECHO_CHARS // 2


def short(value: Any) -> str:
    """repr(value) bounded in depth, items and characters (reprlib), so a huge or
    deeply shared value is never expanded for a message."""
    text = _ECHO.repr(value)
    return text if len(text) <= ECHO_CHARS else text[: ECHO_CHARS - 3] + "..."


class Mapping(dict):
    """A YAML mapping that remembers the line of each key (1-based)."""

    lines: dict


class _StrictLoader(_Loader):
    pass


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> Mapping:
    out = Mapping()
    out.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a plain value, got {short(key)}", key_node.start_mark) from None
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {short(key)} (first at line {out.lines[key]})", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)

_DECIMAL = re.compile(r"[-+]?(0|[1-9][0-9_]*)")


def _construct_int(loader: _StrictLoader, node: yaml.ScalarNode) -> int:
    """YAML 1.1 integers in decimal only: ``0x3``, ``010`` (octal 8), ``0b11``
    and ``1:30`` (sexagesimal 90) are refused instead of silently converted."""
    text = loader.construct_scalar(node)
    if not _DECIMAL.fullmatch(text):
        raise yaml.constructor.ConstructorError(
            None, None, f"the number {short(text)} is not written in decimal (hexadecimal, octal, binary and "
            "sexagesimal are refused)", node.start_mark)
    return int(text.replace("_", ""))


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def read_text(path: str | Path, what: str) -> str:
    """The text of a configuration file; ``what`` names it in errors ("robot file")."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise ConfigError(f"{what}: {short(str(path))} does not exist") from None
    except OSError as error:
        raise ConfigError(f"{what}: cannot read {short(str(path))} ({error.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{what}: {short(str(path))} is a directory, expected a YAML file")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{what}: {short(str(path))} is not a regular file (a pipe or a device), "
                          "expected a YAML file")
    if info.st_size > MAX_BYTES:
        raise ConfigError(f"{what}: {short(str(path))} has {info.st_size} bytes, more than the {MAX_BYTES} a "
                          "configuration file may have")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ConfigError(f"{what}: cannot read {short(str(path))} ({error.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{what}: {short(str(path))} is not UTF-8 text (byte {error.start}), expected a YAML "
                          "file") from None


def parse_yaml(text: str, source: str, what: str) -> Any:
    """Parse strictly: no duplicate keys; mappings are :class:`Mapping` (with key lines)."""
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or "invalid YAML"
        raise ConfigError(f"{what}: {short(source)} is not valid YAML{where}: {problem}") from None


def check_keys(mapping: dict, allowed, field: str, source: str, kind: str = "key", what: str = "robot file") -> None:
    """Refuse keys of ``mapping`` not in ``allowed``, with the line and a suggestion.
    ``source``: the file (quoted in the message) or, in angle brackets, where the
    keys came from ("<-p>"); ``what``: the kind of file, named when ``field`` is
    empty."""
    allowed = list(allowed)
    for key in mapping:
        if key in allowed:
            continue
        line = getattr(mapping, "lines", {}).get(key)
        where = (source[1:-1] if source.startswith("<") else short(source)) + (f" line {line}" if line else "")
        close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
        if not close:
            # A key unlike any of ours is not echoed: a file that is not a robot
            # (or parameter) file does not have its content shown.
            raise ConfigError(f"{field or what}: an unknown {kind} in {where}; expected one of "
                              + ", ".join(allowed))
        name = f"{field}.{key}" if field else str(key)
        if len(name) > ECHO_CHARS:
            name = name[: ECHO_CHARS - 3] + "..."
        raise ConfigError(f"{name}: unknown {kind} in {where}; did you mean {close[0]!r}?")
