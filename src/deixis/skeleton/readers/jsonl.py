"""deixis' skeleton JSON lines: a header line, then one line per frame (see ``docs/FORMATS.md``).

::

    {"format": "deixis.skeleton", "version": 1, "frame": "openni_depth_frame", "up": [0, 0, 1], "units": "m"}
    {"t": 0.0, "people": {"1": {"head": [0.12, 0.30, 1.61], "right_hand": [0.35, -0.2, 1.2, 0.9]}}}
    {"t": 0.033, "people": {}}

Each frame line has ``t`` (seconds) and ``people``: person id -> joint name -> ``[x, y, z]`` metres or
``[x, y, z, confidence]``; a joint absent (or ``null``) is not tracked. The header is optional (frame
``world``, up ``[0, 0, 1]`` without it). Blank lines are skipped.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError
from deixis.outputs import atomic_file
from deixis.parsing import loads_json, read_text
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers._common import parse_up, short, tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker

__all__ = ["FORMAT", "read_jsonl", "write_jsonl"]

FORMAT = "deixis.skeleton"


def _is_number(v: object) -> TypeGuard[int | float]:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _joint_value(value: object, where: str) -> list[float] | None:
    """``[x, y, z]`` or ``[x, y, z, confidence]`` as floats; None for ``null`` or an all-NaN position."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) not in (3, 4) or not all(_is_number(v) for v in value):
        raise DataFormatError(f"{where}: expected [x, y, z] or [x, y, z, confidence], got {short(value, 60)}")
    out = [float(v) for v in value]
    xyz = out[:3]
    if all(math.isnan(v) for v in xyz):
        return None
    if any(math.isnan(v) for v in xyz):
        raise DataFormatError(f"{where}: some but not all of x, y, z are NaN (write null for 'not tracked')")
    if len(out) == 4 and not 0.0 <= out[3] <= 1.0:
        raise DataFormatError(f"{where}: confidence must be in [0, 1], got {out[3]!r}")
    return out


def read_jsonl(
    path: str | os.PathLike[str],
    *,
    tracker: str | TrackerMap | None = None,
    mirrored: bool | None = None,
    up: ArrayLike | None = None,
    frame: str | None = None,
) -> SkeletonStream:
    """Read skeleton JSON lines (module docstring) into a :class:`SkeletonStream`.

    ``tracker``/``mirrored`` interpret joint names as in :func:`deixis.skeleton.readers.csv.read_csv`;
    ``up`` and ``frame`` override the header's.
    """
    p = Path(path)
    tmap = get_tracker(tracker if tracker is not None else "deixis")
    header: dict[str, Any] = {}
    header_line = 0
    times: list[float] = []
    persons: list[str] = []
    samples: list[dict[Joint, list[float]]] = []
    lines: list[int] = []
    joint_index: dict[Joint, int] = {}
    # JSON strings may hold U+2028 and other characters str.splitlines() breaks at: split at "\n" only.
    for n, line in enumerate(read_text(p, what="skeleton JSON lines file").split("\n"), start=1):
        if not line.strip():
            continue
        obj = loads_json(line, source=f"{p}: line {n}")
        if not isinstance(obj, dict):
            raise DataFormatError(f"{p}: line {n}: expected a JSON object, got {type(obj).__name__}")
        if "format" in obj:
            if obj["format"] != FORMAT:
                raise DataFormatError(
                    f'{p}: line {n}: expected "format": "{FORMAT}", got {short(obj["format"])}'
                )
            if times or header:
                raise DataFormatError(f"{p}: line {n}: a second header, or a header after frames")
            header, header_line = obj, n
            continue
        t = obj.get("t", obj.get("time"))
        if not _is_number(t) or not math.isfinite(t):
            raise DataFormatError(f"{p}: line {n}: 't' must be a finite number of seconds, got {short(t)}")
        people = obj.get("people", {})
        if not isinstance(people, dict):
            raise DataFormatError(f"{p}: line {n}: 'people' must map person ids to joints")
        for person, joints in people.items():
            where = f"{p}: line {n}: person {short(person)}"
            if not isinstance(joints, dict):
                raise DataFormatError(f"{where}: expected joint -> [x, y, z]")
            sample: dict[Joint, list[float]] = {}
            for name, value in joints.items():
                joint = tmap.get(name, mirrored=mirrored)
                if joint is None:
                    raise DataFormatError(f"{where}: unknown joint {short(name)}")
                xyzc = _joint_value(value, f"{where}, joint {short(name)}")
                if xyzc is None:
                    continue
                if joint in sample:
                    raise DataFormatError(f"{where}: joint {joint.value!r} given twice")
                sample[joint] = xyzc
                joint_index.setdefault(joint, len(joint_index))
            times.append(float(t))
            persons.append(str(person))
            samples.append(sample)
            lines.append(n)
    joints_order = list(joint_index)
    pos = np.full((len(samples), len(joints_order), 3), np.nan)
    conf = np.ones((len(samples), len(joints_order)))
    for r, sample in enumerate(samples):
        for joint, value in sample.items():
            k = joint_index[joint]
            pos[r, k] = value[:3]
            if len(value) == 4:
                conf[r, k] = value[3]
    tracks, _ = tracks_from_rows(
        np.asarray(times, dtype=np.float64),
        persons,
        joints_order,
        pos,
        conf,
        source=str(p),
        rows=lines,
        what="line",
    )
    file_up = (0.0, 0.0, 1.0)
    if "up" in header:
        raw_up = header["up"]
        file_up = parse_up(raw_up if isinstance(raw_up, list) else [raw_up], f"{p}: line {header_line}: 'up'")
    file_frame = header.get("frame", "world")
    if not isinstance(file_frame, str):
        raise DataFormatError(f"{p}: line {header_line}: 'frame' must be a text, got {short(file_frame)}")
    try:
        return SkeletonStream(
            tuple(tracks),
            frame=frame or file_frame,
            up=np.asarray(up if up is not None else file_up, dtype=np.float64),
            source=str(p),
        )
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from err


def write_jsonl(stream: SkeletonStream, path: str | os.PathLike[str]) -> None:
    """Write ``stream`` as skeleton JSON lines, atomically; confidences below 1 are kept as a 4th value."""
    header = {"format": FORMAT, "version": 1, "frame": stream.frame, "up": stream.up.tolist(), "units": "m"}
    with atomic_file(path) as fh:
        fh.write(json.dumps(header) + "\n")
        for frame in _frames(stream):
            fh.write(json.dumps(frame, allow_nan=False) + "\n")


def _frames(stream: SkeletonStream) -> list[dict[str, Any]]:
    by_time: dict[float, dict[str, Any]] = {}
    for track in stream.tracks:
        for i in range(len(track)):
            joints: dict[str, list[float]] = {}
            for c, joint in enumerate(track.joints):
                xyz = track.positions[i, c]
                if np.isnan(xyz[0]):
                    continue
                value = [float(v) for v in xyz]
                if track.confidence[i, c] < 1.0:
                    value.append(float(track.confidence[i, c]))
                joints[joint.value] = value
            t = float(track.time[i])
            by_time.setdefault(t, {"t": t, "people": {}})["people"][track.person] = joints
    return [by_time[t] for t in sorted(by_time)]
