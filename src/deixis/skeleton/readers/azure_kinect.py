"""Azure Kinect Body Tracking JSON, as written by Microsoft's offline processor sample.

The offline processor (``Azure-Kinect-Samples/body-tracking-samples/offline_processor``) writes one
JSON object::

    {"k4abt_sdk_version": "1.1.2", "source_file": "rec.mkv",
     "joint_names": ["PELVIS", "SPINE_NAVEL", ...],            # the 32 k4abt joints, in index order
     "bone_list": [["SPINE_CHEST", "SPINE_NAVEL"], ...],
     "frames": [{"frame_id": 0, "timestamp_usec": 233, "num_bodies": 1,
                 "bodies": [{"body_id": 1,
                             "joint_positions": [[x, y, z], ...],        # millimetres
                             "joint_orientations": [[w, x, y, z], ...]}]}]}

Positions are in the depth camera's frame: x right, y down, z forward, millimetres (converted to
metres here). That camera is tilted 6° down from the device housing, so for a level device up is
``(0, -cos 6°, -sin 6°)``, the default; pass ``up`` for a device mounted otherwise (e.g. from its IMU).
Joint sides are the person's own. Orientations are not needed for pointing and are not read. Forks of
the sample that add per-joint confidence levels (``joint_confidence_levels`` or ``confidence_levels``:
the SDK's 0 none, 1 low, 2 medium, 3 high) are understood: confidence = level / 3.
``joint_names`` is used when present (so a different SDK joint order still reads right), else the
SDK's own order (:data:`deixis.skeleton.trackers.TRACKERS` ``["azure_kinect"]``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.parsing import read_json
from deixis.skeleton.readers._common import short, tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker

__all__ = ["FRAME", "read_azure_kinect"]

FRAME = "azure_kinect_depth_camera"
_CONF_KEYS = ("joint_confidence_levels", "confidence_levels", "joint_confidences")


def _numbers(value: Any, shape: tuple[int, ...], where: str, label: str) -> NDArray[np.float64]:
    """``value`` as float64 of ``shape``: nested lists of numbers (no booleans, strings or objects)."""
    rows = value if isinstance(value, list) else None
    if rows is None or len(rows) != shape[0]:
        got = f"{len(rows)}" if rows is not None else short(value)
        raise DataFormatError(f"{where}: expected {shape[0]} {label}, got {got}")
    flat: list[Any] = rows
    if len(shape) == 2:
        bad_row = next((v for v in rows if not (isinstance(v, list) and len(v) == shape[1])), None)
        if bad_row is not None:
            raise DataFormatError(f"{where}: expected {shape[0]} {label}, one is {short(bad_row)}")
        flat = [x for v in rows for x in v]
    bad = next((x for x in flat if isinstance(x, bool) or not isinstance(x, int | float)), None)
    if bad is not None:
        raise DataFormatError(f"{where}: expected {shape[0]} {label}, got the non-number {short(bad)}")
    return np.asarray(flat, dtype=np.float64).reshape(shape)


def _joints(data: dict[str, Any], tmap: TrackerMap, p: Path) -> list[Any]:
    names = data.get("joint_names")
    if names is None:
        names = list(tmap.names)
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise DataFormatError(f"{p}: 'joint_names' must be a list of strings")
    joints = []
    for k, name in enumerate(names):
        joint = tmap.get(name)
        if joint is None:
            raise DataFormatError(f"{p}: joint_names[{k}]: unknown Azure Kinect joint {short(name)}")
        joints.append(joint)
    if len(set(joints)) != len(joints):
        raise DataFormatError(f"{p}: 'joint_names' repeats a joint")
    return joints


def read_azure_kinect(path: str | os.PathLike[str], *, up: ArrayLike | None = None) -> SkeletonStream:
    """Read an offline processor JSON file into a stream (person ids are the ``body_id`` s).

    ``up`` is the depth camera frame's up direction (default: level device, see the module docstring).
    Times are ``timestamp_usec`` in seconds.
    """
    p = Path(path)
    tmap = get_tracker("azure_kinect")
    data = read_json(p, what="Azure Kinect body tracking JSON file")
    if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
        raise DataFormatError(
            f"{p}: not an Azure Kinect body tracking file (expected an object with 'frames')"
        )
    joints = _joints(data, tmap, p)
    n_j = len(joints)
    times: list[float] = []
    persons: list[str] = []
    positions: list[Any] = []
    confidences: list[Any] = []
    rows: list[int] = []
    last_t = -math.inf
    for f, frame in enumerate(data["frames"]):
        where = f"{p}: frames[{f}]"
        if not isinstance(frame, dict):
            raise DataFormatError(f"{where}: expected an object")
        t_us = frame.get("timestamp_usec")
        if isinstance(t_us, bool) or not isinstance(t_us, int | float) or not math.isfinite(t_us):
            raise DataFormatError(f"{where}: 'timestamp_usec' must be a number, got {short(t_us)}")
        t = float(t_us) * 1e-6
        if t < last_t:
            raise DataFormatError(
                f"{where}: time goes back ({short(t_us)} us after {last_t * 1e6:.0f} us); "
                "expected non-decreasing time"
            )
        last_t = t
        bodies = frame.get("bodies", [])
        if not isinstance(bodies, list):
            raise DataFormatError(f"{where}: 'bodies' must be a list")
        for b, body in enumerate(bodies):
            bw = f"{where}.bodies[{b}]"
            if not isinstance(body, dict) or "joint_positions" not in body:
                raise DataFormatError(f"{bw}: expected an object with 'joint_positions'")
            pos = _numbers(
                body["joint_positions"], (n_j, 3), bw, "joint positions [x, y, z] (as joint_names)"
            )
            conf = np.ones(n_j)
            for key in _CONF_KEYS:
                if key in body:
                    level = _numbers(body[key], (n_j,), bw, f"'{key}' levels between 0 and 3")
                    if not np.all((level >= 0) & (level <= 3)):
                        raise DataFormatError(f"{bw}: '{key}' must be {n_j} levels between 0 and 3")
                    conf = level / 3.0
                    break
            tracked = conf > 0
            if not np.all(np.isfinite(pos[tracked])):
                k = int(np.flatnonzero(tracked & ~np.all(np.isfinite(pos), axis=1))[0])
                raise DataFormatError(f"{bw}: joint {joints[k].value!r}: position is NaN or infinite")
            pos = np.where(tracked[:, None], pos * tmap.units, np.nan)
            body_id = body.get("body_id", b)
            if isinstance(body_id, bool) or not isinstance(body_id, int | str):
                raise DataFormatError(
                    f"{bw}: 'body_id' must be a whole number or a text, got {short(body_id)}"
                )
            times.append(t)
            persons.append(str(body_id))
            positions.append(pos)
            confidences.append(conf)
            rows.append(f)
    pos_arr = np.stack(positions) if positions else np.zeros((0, n_j, 3))
    conf_arr = np.stack(confidences) if confidences else np.zeros((0, n_j))
    tracks, _ = tracks_from_rows(
        np.asarray(times), persons, joints, pos_arr, conf_arr, source=str(p), rows=rows, what="frame index"
    )
    try:
        return SkeletonStream(
            tuple(tracks),
            frame=FRAME,
            up=np.asarray(up if up is not None else tmap.up, dtype=np.float64),
            source=str(p),
        )
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from err
