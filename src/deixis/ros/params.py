"""ROS 2 parameters files (``--params-file``) for the deixis node (beyond the paper).

The format is ROS 2's (what ``ros2 run ... --ros-args --params-file`` and launch files read)::

    deixis:                      # the node's name; /deixis, /robot1/deixis, /**, /**/deixis, /robot1/* too
      ros__parameters:
        target_frame: base_link
        trigger: final
        hold_time: 0.4
        up: [0.0, 0.0, 1.0]

Every section whose key matches the node's full name (``/`` + namespace + name; ``*`` matches one
name, ``**`` any number of them, a key without a leading ``/`` is taken from the root) applies, in the
order of the file, later values replacing earlier ones; nested mappings under ``ros__parameters`` are
parameter names joined by ``.``. The parameters are the command's options under their own names
(``--hold-time`` is ``hold_time``, ``--mirrored/--no-mirrored`` is ``mirrored``), each checked for its
type. Booleans also take the words ROS 2's parser takes (``yes``, ``on``, ``True``...).

A file that is not such a document ends in one :class:`~deixis.errors.DataFormatError` that starts
with the path and names the key: YAML errors with their line and column, duplicate keys, unknown
parameters (with the names that exist), wrong types, non-finite numbers, a file with no section for
this node (with the sections it has).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from deixis.errors import DataFormatError
from deixis.parsing import read_text

__all__ = ["MAX_PARAMS_BYTES", "Kind", "Param", "read_params_file"]

#: A parameters file larger than this is refused (1 MiB: deixis has a few dozen parameters).
MAX_PARAMS_BYTES = 1 << 20
Kind = Literal["bool", "int", "float", "str", "path", "vector"]


@dataclass(frozen=True)
class Param:
    """A parameter's kind and an optional ``check`` of its converted value.

    ``check`` raises ``ValueError`` (:class:`~deixis.errors.InputError` is one) with the reason.
    """

    kind: Kind
    check: Callable[[Any], object] | None = None


_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
_EXPECTED = {
    "bool": "true or false",
    "int": "a whole number",
    "float": "a number",
    "str": "a string",
    "path": "a file path (a string)",
    "vector": "three numbers, as [x, y, z] or 'x,y,z'",
}


def _pattern(key: str) -> re.Pattern[str]:
    """A node-name key of a parameters file as a regular expression over full node names."""
    parts = ("/" + key.lstrip("/")).split("/")[1:]
    regex = ""
    for part in parts:
        if part == "**":
            regex += "(?:/[^/]+)*"
        else:
            regex += "/" + "[^/]+".join(re.escape(p) for p in part.split("*"))
    return re.compile(regex)


_MAX_NESTING = 8  # parameter namespaces (a.b.c) deeper than this are refused
_MAX_PARAMETERS = 1000  # and more parameters than this in one section (YAML aliases can multiply them)


def _flatten(params: Mapping[Any, Any], where: str, source: Path) -> dict[str, tuple[str, Any]]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": ("<where>.a.b", 1)}``, bounded in depth and size."""
    out: dict[str, tuple[str, Any]] = {}
    stack: list[tuple[Mapping[Any, Any], str, str, int]] = [(params, where, "", 0)]
    while stack:
        mapping, at, prefix, depth = stack.pop()
        for key, value in mapping.items():
            if not isinstance(key, str):
                raise DataFormatError(f"{source}: {at}: parameter name {key!r} is not a string")
            if isinstance(value, Mapping):
                if depth + 1 >= _MAX_NESTING:
                    raise DataFormatError(
                        f"{source}: {at}.{key}: parameters nested deeper than {_MAX_NESTING}"
                    )
                stack.append((value, f"{at}.{key}", f"{prefix}{key}.", depth + 1))
            else:
                out[f"{prefix}{key}"] = (f"{at}.{key}", value)
            if len(out) + len(stack) > _MAX_PARAMETERS:
                raise DataFormatError(f"{source}: {where}: more than {_MAX_PARAMETERS} parameters")
    return out


def _convert(value: Any, kind: Kind, where: str) -> Any:
    def bad() -> DataFormatError:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:60] + "..."
        return DataFormatError(f"{where}: expected {_EXPECTED[kind]}, got {shown}")

    if kind == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value in _TRUE | _FALSE:
            return value in _TRUE
        raise bad()
    if kind == "int":
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise bad()
    if kind == "float":
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:
                raise bad() from None
            if math.isfinite(number):
                return number
        raise bad()
    if kind in ("str", "path"):
        if isinstance(value, str) and value.isprintable():
            return value
        raise bad()
    # vector
    items: Any = value.split(",") if isinstance(value, str) else value
    if not isinstance(items, list) or len(items) != 3:
        raise bad()
    out = []
    for item in items:
        try:
            number = float(item) if not isinstance(item, bool) else math.nan
        except (TypeError, ValueError, OverflowError):
            raise bad() from None
        if not math.isfinite(number):
            raise bad()
        out.append(number)
    return f"{out[0]!r},{out[1]!r},{out[2]!r}"


def read_params_file(
    path: str | os.PathLike[str],
    parameters: Mapping[str, Param],
    *,
    node_name: str = "deixis",
    namespace: str = "/",
) -> dict[str, Any]:
    """The parameters a ROS 2 parameters file sets for node ``namespace/node_name`` (module docstring).

    ``parameters`` names the known parameters, their kinds and checks; the result has the ones the file
    sets, converted (a ``vector`` becomes the text ``"x,y,z"`` the command line takes) and checked.
    """
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    p = Path(path)
    text = read_text(p, what="ROS 2 parameters file", max_bytes=MAX_PARAMS_BYTES)
    try:
        data = YAML(typ="safe", pure=True).load(text)
    except YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise DataFormatError(f"{p}: {where}not a YAML parameters file: {problem}") from None
    except RecursionError:
        raise DataFormatError(f"{p}: YAML nested too deeply") from None
    if not isinstance(data, dict) or not data:
        got = "an empty file" if data is None else f"a {type(data).__name__}"
        raise DataFormatError(
            f"{p}: expected a ROS 2 parameters file (<node name>: ros__parameters: ...), got {got}"
        )
    full = namespace.rstrip("/") + "/" + node_name
    values: dict[str, Any] = {}
    matched = False
    for key, section in data.items():
        if not isinstance(key, str) or not _pattern(key).fullmatch(full):
            continue
        matched = True
        if not isinstance(section, dict) or "ros__parameters" not in section:
            keys = (
                ", ".join(map(repr, list(section)[:5])) if isinstance(section, dict) else repr(section)[:60]
            )
            raise DataFormatError(f"{p}: {key}: expected ros__parameters:, got {keys}")
        extra = [k for k in section if k != "ros__parameters"]
        if extra:
            raise DataFormatError(f"{p}: {key}: unknown key {extra[0]!r}; expected only ros__parameters")
        params = section["ros__parameters"]
        if params is None:
            continue
        if not isinstance(params, dict):
            raise DataFormatError(
                f"{p}: {key}.ros__parameters: expected name: value pairs, got {params!r}"[:300]
            )
        for name, (where, value) in _flatten(params, f"{key}.ros__parameters", p).items():
            spec = parameters.get(name)
            if spec is None:
                known = ", ".join(sorted(parameters))
                raise DataFormatError(f"{p}: {where}: unknown parameter {name!r}; deixis has {known}")
            converted = _convert(value, spec.kind, f"{p}: {where}")
            if spec.check is not None:
                try:
                    spec.check(converted)
                except ValueError as err:
                    raise DataFormatError(f"{p}: {where}: {err}") from None
            values[name] = converted
    if not matched:
        sections = ", ".join(repr(k) for k in list(data)[:8])
        raise DataFormatError(f"{p}: no parameters for node {full!r}; the file has sections {sections}")
    return values
