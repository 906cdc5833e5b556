"""Reading the ATHCC pointing dataset (real VR motion capture, 13 people x 27 targets x 5 repetitions).

Layout (``DATASET-README.md`` of the dataset): ``endpoints/{collections,targets,participants}.csv``
and ``raw_data/<pid>/collection_<cid>.csv`` (50 Hz trajectories; columns spelled ``indexfinger``,
``upperarm`` there, ``indexFinger``, ``upperArm`` in the endpoints; matched case-insensitively here).

Frame: Unity's is left-handed with x right, y up, z forward. We convert every position to a right-handed
REP-103 frame, x forward, y left, z up: ``(x, y, z)_ros = (z, -x, y)_unity``. This is a reflection of the
x axis followed by a rotation; it keeps the person's right on their right.

Markers -> joints: ``indexFinger`` -> ``right_index_tip``, ``hand`` -> ``right_hand`` (a marker on the
back of the hand), ``forearm`` -> ``right_forearm``, ``upperArm`` -> ``right_upper_arm``,
``rightShoulder``/``leftShoulder`` -> the shoulders (markers, not joint centres), ``hmd`` -> ``head``
(the headset sits in front of the eyes, a few centimetres ahead of a tracker's head joint). There is no
elbow marker: the elbow is estimated on the hand -> forearm-marker line, ``forearmMarkerDist`` beyond
the forearm marker (``participants.csv``: "distance from the forearm marker to the elbow").

Data slips noticed and left as they are: participant 12's ``upperarmMarkerDist`` is 1.151 m and
``rightShoulderMarkerDist.X`` 0.355 m (probably 0.151 and 0.035); neither is used here.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError
from deixis.skeleton.joints import Joint

__all__ = [
    "MARKERS",
    "AthccParticipant",
    "AthccTrajectory",
    "elbow_from_forearm",
    "read_endpoints",
    "read_participants",
    "read_targets",
    "read_trajectory",
    "trajectory_ids",
    "unity_to_ros",
]

UP = np.array([0.0, 0.0, 1.0])

#: ATHCC marker name (lower case) -> canonical joint.
MARKERS: dict[str, Joint] = {
    "indexfinger": Joint.RIGHT_INDEX_TIP,
    "hand": Joint.RIGHT_HAND,
    "forearm": Joint.RIGHT_FOREARM,
    "upperarm": Joint.RIGHT_UPPER_ARM,
    "rightshoulder": Joint.RIGHT_SHOULDER,
    "hmd": Joint.HEAD,
    "leftshoulder": Joint.LEFT_SHOULDER,
}


def unity_to_ros(points: ArrayLike) -> NDArray[np.float64]:
    """Unity (x right, y up, z forward; left-handed) -> REP 103 (x forward, y left, z up)."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 2], -p[..., 0], p[..., 1]], axis=-1)


@dataclass(frozen=True)
class AthccParticipant:
    """One row of ``participants.csv`` (metres)."""

    pid: int
    handedness: str
    height: float
    forearm_length: float
    forearm_marker_dist: float
    index_finger_length: float
    upper_arm_length: float


@dataclass(frozen=True)
class AthccTrajectory:
    """One repetition: times (s, from 0) and joints ``(n_frames, 3)`` in the REP-103 frame."""

    pid: int
    cid: int
    time: NDArray[np.float64]
    joints: dict[Joint, NDArray[np.float64]]
    target: NDArray[np.float64]


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise DataFormatError(f"{path}: no such file (is this an ATHCC dataset folder?)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise DataFormatError(f"{path}: cannot read CSV ({err})") from err
    if not rows:
        raise DataFormatError(f"{path}: empty file")
    return [h.strip() for h in rows[0]], [r for r in rows[1:] if r]


def _column(header: list[str], name: str, path: Path) -> int:
    lower = [h.lower() for h in header]
    try:
        return lower.index(name.lower())
    except ValueError:
        raise DataFormatError(f"{path}: missing column {name!r}") from None


def _float(value: str, path: Path, row: int, column: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise DataFormatError(f"{path}: row {row}, column {column!r}: not a number: {value!r}") from None


def read_participants(root: str | os.PathLike[str]) -> dict[int, AthccParticipant]:
    """``endpoints/participants.csv`` (or ``raw_data/participants.csv``) by participant id."""
    base = Path(root)
    path = base / "endpoints" / "participants.csv"
    if not path.exists():
        path = base / "raw_data" / "participants.csv"
    header, rows = _read_csv(path)
    pid_col = (
        _column(header, "pid", path) if "pid" in [h.lower() for h in header] else _column(header, "id", path)
    )
    finger = "indexFingerLength" if "indexfingerlength" in [h.lower() for h in header] else "fingerLength"
    cols = {
        k: _column(header, k, path)
        for k in ("handedness", "height", "forearmLength", "forearmMarkerDist", finger, "upperarmLength")
    }
    out = {}
    for i, r in enumerate(rows, start=2):
        try:
            pid = int(r[pid_col])
            out[pid] = AthccParticipant(
                pid=pid,
                handedness=r[cols["handedness"]].strip(),
                height=_float(r[cols["height"]], path, i, "height"),
                forearm_length=_float(r[cols["forearmLength"]], path, i, "forearmLength"),
                forearm_marker_dist=_float(r[cols["forearmMarkerDist"]], path, i, "forearmMarkerDist"),
                index_finger_length=_float(r[cols[finger]], path, i, finger),
                upper_arm_length=_float(r[cols["upperarmLength"]], path, i, "upperarmLength"),
            )
        except (IndexError, ValueError) as err:
            raise DataFormatError(f"{path}: row {i}: malformed ({err})") from err
    return out


def read_targets(root: str | os.PathLike[str]) -> dict[tuple[int, int], NDArray[np.float64]]:
    """``endpoints/targets.csv``: (pid, cid) -> target position (REP-103 frame)."""
    path = Path(root) / "endpoints" / "targets.csv"
    header, rows = _read_csv(path)
    c = [_column(header, k, path) for k in ("pid", "cid", "target.X", "target.Y", "target.Z")]
    out = {}
    for i, r in enumerate(rows, start=2):
        try:
            key = (int(r[c[0]]), int(r[c[1]]))
        except (IndexError, ValueError):
            raise DataFormatError(f"{path}: row {i}: pid/cid are not integers") from None
        xyz = [_float(r[c[k]], path, i, header[c[k]]) for k in (2, 3, 4)]
        out[key] = unity_to_ros(xyz)
    return out


def elbow_from_forearm(
    hand: ArrayLike, forearm_marker: ArrayLike, marker_to_elbow: float
) -> NDArray[np.float64]:
    """Elbow estimate: ``marker_to_elbow`` metres beyond the forearm marker on the hand -> marker line."""
    h = np.asarray(hand, dtype=np.float64)
    f = np.asarray(forearm_marker, dtype=np.float64)
    d = f - h
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float64] = f + marker_to_elbow * d / norm
    return out


def _markers_to_joints(
    header: list[str], values: NDArray[np.float64], path: Path, participant: AthccParticipant | None
) -> dict[Joint, NDArray[np.float64]]:
    lower = [h.lower() for h in header]
    joints: dict[Joint, NDArray[np.float64]] = {}
    for marker, joint in MARKERS.items():
        try:
            idx = [lower.index(f"{marker}.{axis}") for axis in ("x", "y", "z")]
        except ValueError:
            raise DataFormatError(f"{path}: missing columns {marker}.X/.Y/.Z") from None
        joints[joint] = unity_to_ros(values[:, idx])
    if participant is not None:
        joints[Joint.RIGHT_ELBOW] = elbow_from_forearm(
            joints[Joint.RIGHT_HAND], joints[Joint.RIGHT_FOREARM], participant.forearm_marker_dist
        )
    return joints


def _numeric(rows: list[list[str]], path: Path, first_row: int = 2) -> NDArray[np.float64]:
    try:
        return np.asarray(rows, dtype=np.float64)
    except ValueError:
        for i, r in enumerate(rows, start=first_row):
            for j, v in enumerate(r):
                try:
                    float(v)
                except ValueError:
                    raise DataFormatError(f"{path}: row {i}, column {j + 1}: not a number: {v!r}") from None
        raise DataFormatError(f"{path}: rows of unequal length") from None


def trajectory_ids(root: str | os.PathLike[str]) -> list[tuple[int, int]]:
    """All (pid, cid) with a raw trajectory file, sorted."""
    base = Path(root) / "raw_data"
    if not base.is_dir():
        raise DataFormatError(f"{base}: no raw_data folder (is this an ATHCC dataset folder?)")
    ids = []
    for pdir in base.iterdir():
        if pdir.is_dir() and pdir.name.isdigit():
            for f in pdir.glob("collection_*.csv"):
                cid = f.stem.removeprefix("collection_")
                if cid.isdigit():
                    ids.append((int(pdir.name), int(cid)))
    return sorted(ids)


def read_trajectory(
    root: str | os.PathLike[str],
    pid: int,
    cid: int,
    *,
    participants: dict[int, AthccParticipant] | None = None,
    targets: dict[tuple[int, int], NDArray[np.float64]] | None = None,
) -> AthccTrajectory:
    """``raw_data/<pid>/collection_<cid>.csv`` as joints in the REP-103 frame, elbow estimated."""
    base = Path(root)
    parts = participants if participants is not None else read_participants(base)
    tgts = targets if targets is not None else read_targets(base)
    path = base / "raw_data" / str(pid) / f"collection_{cid}.csv"
    header, rows = _read_csv(path)
    values = _numeric(rows, path)
    if values.ndim != 2 or values.shape[1] != len(header):
        raise DataFormatError(f"{path}: expected {len(header)} columns in every row")
    t = values[:, _column(header, "time", path)]
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 3
        raise DataFormatError(f"{path}: row {bad}: time does not increase")
    if (pid, cid) not in tgts:
        raise DataFormatError(f"{path}: no target for pid {pid}, cid {cid} in endpoints/targets.csv")
    joints = _markers_to_joints(header, values, path, parts.get(pid))
    return AthccTrajectory(pid, cid, t - t[0], joints, tgts[(pid, cid)])


def read_endpoints(
    root: str | os.PathLike[str],
) -> tuple[NDArray[np.int64], NDArray[np.int64], dict[Joint, NDArray[np.float64]], NDArray[np.float64]]:
    """The end postures: ``(pid (n,), cid (n,), joints {joint: (n, 3)}, targets (n, 3))``, REP-103 frame."""
    base = Path(root)
    parts = read_participants(base)
    tgts = read_targets(base)
    path = base / "endpoints" / "collections.csv"
    header, rows = _read_csv(path)
    values = _numeric(rows, path)
    pid = values[:, _column(header, "pid", path)].astype(np.int64)
    cid = values[:, _column(header, "cid", path)].astype(np.int64)
    joints = _markers_to_joints(header, values, path, None)
    marker_dist = np.array([parts[int(p)].forearm_marker_dist if int(p) in parts else np.nan for p in pid])
    joints[Joint.RIGHT_ELBOW] = elbow_from_forearm(
        joints[Joint.RIGHT_HAND],
        joints[Joint.RIGHT_FOREARM],
        marker_dist[:, None],  # type: ignore[arg-type]
    )
    missing = [(int(p), int(c)) for p, c in zip(pid, cid, strict=True) if (int(p), int(c)) not in tgts]
    if missing:
        raise DataFormatError(f"{path}: no target for (pid, cid) {missing[0]} in endpoints/targets.csv")
    targets = np.stack([tgts[(int(p), int(c))] for p, c in zip(pid, cid, strict=True)])
    return pid, cid, joints, targets
