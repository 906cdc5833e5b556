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

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError
from deixis.skeleton.readers._common import tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import get_tracker

__all__ = ["FRAME", "read_azure_kinect"]

FRAME = "azure_kinect_depth_camera"
_CONF_KEYS = ("joint_confidence_levels", "confidence_levels", "joint_confidences")


def read_azure_kinect(path: str | os.PathLike[str], *, up: ArrayLike | None = None) -> SkeletonStream:
    """Read an offline processor JSON file into a stream (person ids are the ``body_id`` s).

    ``up`` is the depth camera frame's up direction (default: level device, see the module docstring).
    Times are ``timestamp_usec`` in seconds.
    """
    p = Path(path)
    tmap = get_tracker("azure_kinect")
    try:
        with p.open(encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise DataFormatError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{p}: cannot read ({err})") from err
    except json.JSONDecodeError as err:
        raise DataFormatError(f"{p}: not valid JSON (line {err.lineno}: {err.msg})") from None
    if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
        raise DataFormatError(
            f"{p}: not an Azure Kinect body tracking file (expected an object with 'frames')"
        )
    names = data.get("joint_names")
    if names is None:
        names = list(tmap.names)
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise DataFormatError(f"{p}: 'joint_names' must be a list of strings")
    joints = []
    for k, name in enumerate(names):
        joint = tmap.get(name)
        if joint is None:
            raise DataFormatError(f"{p}: joint_names[{k}]: unknown Azure Kinect joint {name!r}")
        joints.append(joint)
    if len(set(joints)) != len(joints):
        raise DataFormatError(f"{p}: 'joint_names' repeats a joint")
    n_j = len(joints)
    times: list[float] = []
    persons: list[str] = []
    positions: list[Any] = []
    confidences: list[Any] = []
    rows: list[int] = []
    last_t = -math.inf
    for f, frame in enumerate(data["frames"]):
        where = f"frames[{f}]"
        if not isinstance(frame, dict):
            raise DataFormatError(f"{p}: {where}: expected an object")
        t_us = frame.get("timestamp_usec")
        if isinstance(t_us, bool) or not isinstance(t_us, int | float) or not math.isfinite(t_us):
            raise DataFormatError(f"{p}: {where}: 'timestamp_usec' must be a number, got {t_us!r}")
        t = float(t_us) * 1e-6
        if t < last_t:
            raise DataFormatError(
                f"{p}: {where}: time goes back ({t_us} us after {last_t * 1e6:.0f} us); "
                f"expected non-decreasing time"
            )
        last_t = t
        bodies = frame.get("bodies", [])
        if not isinstance(bodies, list):
            raise DataFormatError(f"{p}: {where}: 'bodies' must be a list")
        for b, body in enumerate(bodies):
            bw = f"{where}.bodies[{b}]"
            if not isinstance(body, dict) or "joint_positions" not in body:
                raise DataFormatError(f"{p}: {bw}: expected an object with 'joint_positions'")
            try:
                pos = np.asarray(body["joint_positions"], dtype=np.float64)
            except (TypeError, ValueError):
                raise DataFormatError(
                    f"{p}: {bw}: 'joint_positions' must be [[x, y, z], ...] numbers"
                ) from None
            if pos.shape != (n_j, 3):
                raise DataFormatError(
                    f"{p}: {bw}: expected {n_j} joint positions of [x, y, z] (as joint_names), "
                    f"got shape {pos.shape}"
                )
            conf = np.ones(n_j)
            for key in _CONF_KEYS:
                if key in body:
                    try:
                        level = np.asarray(body[key], dtype=np.float64).reshape(-1)
                    except (TypeError, ValueError):
                        raise DataFormatError(f"{p}: {bw}: '{key}' must be numbers") from None
                    if level.shape != (n_j,) or np.any((level < 0) | (level > 3)):
                        raise DataFormatError(f"{p}: {bw}: '{key}' must be {n_j} levels between 0 and 3")
                    conf = level / 3.0
                    break
            pos = np.where(conf[:, None] > 0, pos * tmap.units, np.nan)
            times.append(t)
            persons.append(str(body.get("body_id", b)))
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
