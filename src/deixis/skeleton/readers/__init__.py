"""Skeleton recordings in, :class:`~deixis.skeleton.stream.SkeletonStream` out: one module per format.

========  ==========================================================  ===========================
format    what                                                        module
========  ==========================================================  ===========================
csv       deixis' skeleton CSV (reads and writes)                     :mod:`.csv`
jsonl     deixis' skeleton JSON lines (reads and writes)              :mod:`.jsonl`
rosbag    ROS 1 ``.bag``, ROS 2 bags (sqlite3 ``.db3``, MCAP) with     :mod:`.rosbag`
          skeletons as ``tf2_msgs/TFMessage`` frames (openni_tracker)
azure     Azure Kinect Body Tracking JSON (the offline processor's)   :mod:`.azure_kinect`
athcc     an ATHCC raw trajectory ``raw_data/<pid>/collection_<cid>``  :mod:`.athcc`
========  ==========================================================  ===========================

:func:`read_skeleton` picks the format from the extension and, where that is ambiguous (``.csv``,
``.json``), from the content. The formats are documented in ``docs/FORMATS.md``.
"""

from __future__ import annotations

import importlib
import inspect
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from deixis.errors import DataFormatError, InputError
from deixis.parsing import loads_json
from deixis.skeleton.stream import SkeletonStream

__all__ = ["FORMATS", "detect_format", "read_skeleton", "write_skeleton"]

FORMATS = ("csv", "jsonl", "rosbag", "azure", "athcc")

#: format -> (module, reader function); imported on use, so rosbags loads only for bags.
_READERS = {
    "csv": ("deixis.skeleton.readers.csv", "read_csv"),
    "jsonl": ("deixis.skeleton.readers.jsonl", "read_jsonl"),
    "rosbag": ("deixis.skeleton.readers.rosbag", "read_rosbag"),
    "azure": ("deixis.skeleton.readers.azure_kinect", "read_azure_kinect"),
    "athcc": ("deixis.skeleton.readers.athcc", "read_athcc"),
}


def _first_data_line(path: Path, limit: int = 1 << 20) -> str:
    """The first line that is neither blank nor a ``#`` comment (its first ``limit`` characters)."""
    try:
        with path.open(encoding="utf-8-sig", errors="replace") as fh:
            while line := fh.readline(limit):
                s = line.strip()
                if s and not s.startswith("#"):
                    return s
    except OSError as err:
        raise DataFormatError(f"{path}: cannot read ({err.strerror or err})") from err
    return ""


def detect_format(path: str | os.PathLike[str]) -> str:
    """The format name (one of :data:`FORMATS`) of the recording at ``path``."""
    p = Path(path)
    if not p.exists():
        raise DataFormatError(f"{p}: no such file or directory")
    if p.is_dir():
        if (p / "metadata.yaml").exists():
            return "rosbag"
        raise DataFormatError(
            f"{p}: a directory that is not a ROS 2 bag (no metadata.yaml); pass a recording file"
        )
    suffix = p.suffix.lower()
    if suffix in (".bag", ".db3", ".mcap"):
        return "rosbag"
    if suffix in (".jsonl", ".ndjson"):
        return "jsonl"
    if suffix == ".json":
        first = _first_data_line(p)
        try:
            obj = loads_json(first, source=str(p))
        except DataFormatError:  # not one JSON object per line: the Azure Kinect file's layout
            obj = None
        if isinstance(obj, dict) and obj.get("format") == "deixis.skeleton":
            return "jsonl"
        return "azure"
    if suffix == ".csv":
        first = _first_data_line(p).lower()
        if "indexfinger.x" in first and "hand.x" in first:
            return "athcc"
        return "csv"
    raise DataFormatError(
        f"{p}: cannot tell the skeleton format from the extension {suffix!r}; pass format= one of "
        f"{', '.join(FORMATS)}"
    )


def read_skeleton(path: str | os.PathLike[str], format: str | None = None, **options: Any) -> SkeletonStream:
    """Read a skeleton recording in any supported format.

    Parameters
    ----------
    path : path
        The recording (a ROS 2 bag may be its directory).
    format : str, optional
        One of :data:`FORMATS`; detected with :func:`detect_format` when None.
    **options
        Passed to the format's reader (e.g. ``up=``, ``tracker=``, ``mirrored=``, ``topic=``); options
        a reader does not take are an :class:`InputError`.
    """
    fmt = detect_format(path) if format is None else str(format).strip().lower()
    fmt = {"azure_kinect": "azure", "bag": "rosbag", "mcap": "rosbag", "ndjson": "jsonl"}.get(fmt, fmt)
    if fmt not in _READERS:
        raise InputError(f"unknown skeleton format {format!r}; expected one of {', '.join(FORMATS)}")
    module_name, function = _READERS[fmt]
    reader: Callable[..., SkeletonStream] = getattr(importlib.import_module(module_name), function)
    clean = {k: v for k, v in options.items() if v is not None}
    accepted = inspect.signature(reader).parameters
    unknown = sorted(set(clean) - set(accepted))
    if unknown:
        takes = [k for k, v in accepted.items() if v.kind is inspect.Parameter.KEYWORD_ONLY]
        raise InputError(
            f"the {fmt} reader does not take option(s) {', '.join(unknown)}; "
            f"it takes: {', '.join(takes) or 'none'}"
        )
    return reader(path, **clean)


def write_skeleton(stream: SkeletonStream, path: str | os.PathLike[str], format: str | None = None) -> None:
    """Write ``stream`` as deixis CSV or JSON lines (by ``format`` or the extension), atomically."""
    p = Path(path)
    fmt = format or ("jsonl" if p.suffix.lower() in (".jsonl", ".ndjson", ".json") else "csv")
    if fmt == "csv":
        from deixis.skeleton.readers.csv import write_csv

        write_csv(stream, p)
    elif fmt == "jsonl":
        from deixis.skeleton.readers.jsonl import write_jsonl

        write_jsonl(stream, p)
    else:
        raise InputError(f"deixis writes skeletons as csv or jsonl, not {fmt!r}")
