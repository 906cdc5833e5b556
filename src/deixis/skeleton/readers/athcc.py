"""The ATHCC pointing dataset's files (real VR motion capture, 13 people x 27 targets x 5 repetitions).

Layout (``DATASET-README.md`` of the dataset): ``endpoints/{collections,targets,participants}.csv``
and ``raw_data/<pid>/collection_<cid>.csv`` (50 Hz trajectories; columns spelled ``indexfinger``,
``upperarm`` there, ``indexFinger``, ``upperArm`` in the endpoints; matched case-insensitively here).
:func:`read_athcc` gives one raw trajectory as a :class:`~deixis.skeleton.stream.SkeletonStream` (one
person, the participant id; frame ``athcc``, up ``(0, 0, 1)``; times from 0, the repetition's first
sample, to the button press that ends it). :func:`read_endpoints` gives the end postures
:mod:`deixis.data.convert` turns into a trials dataset.

Frame: Unity's is left-handed with x right, y up, z forward. We convert every position to a right-handed
REP-103 frame, x forward, y left, z up: ``(x, y, z)_ros = (z, -x, y)_unity``. This is a reflection of the
x axis followed by a rotation; it keeps the person's right on their right.

Markers -> joints: ``indexFinger`` -> ``right_index_tip``, ``hand`` -> ``right_hand`` (a marker on the
back of the hand), ``forearm`` -> ``right_forearm``, ``upperArm`` -> ``right_upper_arm``,
``rightShoulder``/``leftShoulder`` -> the shoulders (markers, not joint centres), ``hmd`` -> ``head``
(the headset sits in front of the eyes, a few centimetres ahead of a tracker's head joint). There is no
elbow marker: the elbow is estimated on the hand -> forearm-marker line, ``forearmMarkerDist`` beyond
the forearm marker (``participants.csv``: "distance from the forearm marker to the elbow").

Reading is strict: every cell a plain number (:func:`deixis.parsing.strict_float`), ids whole numbers,
rows as wide as the header, coordinates within :data:`~deixis.geometry.rays.MAX_COORDINATE`; a bad file
raises :class:`~deixis.errors.DataFormatError` naming the file, row and column.

Data slips noticed and left as they are: participant 12's ``upperarmMarkerDist`` is 1.151 m and
``rightShoulderMarkerDist.X`` 0.355 m (probably 0.151 and 0.035); neither is used here.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.parsing import csv_rows, read_text, strict_float
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers._common import short
from deixis.skeleton.stream import MAX_TIME, SkeletonStream, Track

__all__ = [
    "FRAME",
    "MARKERS",
    "AthccEndpoints",
    "AthccParticipant",
    "AthccTrajectory",
    "athcc_stream",
    "elbow_from_forearm",
    "read_athcc",
    "read_endpoints",
    "read_participants",
    "read_targets",
    "read_trajectory",
    "trajectory_ids",
    "unity_to_ros",
]

FRAME = "athcc"
#: A participant's measurement (height, forearm length...) beyond this many metres is refused.
MAX_BODY_LENGTH = 10.0
UP = np.array([0.0, 0.0, 1.0])
_NAME = re.compile(r"^collection_(\d+)\.csv$", re.ASCII)
_WHOLE = re.compile(r"\s*[+-]?\d{1,18}\s*", re.ASCII)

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


@dataclass(frozen=True)
class AthccEndpoints:
    """``endpoints/collections.csv``: one end posture per repetition, REP-103 frame.

    ``pid``, ``cid`` and ``time`` (s) have shape ``(n,)``, every joint ``(n, 3)`` (the elbow NaN for a
    participant missing from ``participants.csv``), ``targets`` ``(n, 3)``.
    """

    pid: NDArray[np.int64]
    cid: NDArray[np.int64]
    time: NDArray[np.float64]
    joints: dict[Joint, NDArray[np.float64]]
    targets: NDArray[np.float64]


# -- CSV cells ----------------------------------------------------------------------------------------
class _Table:
    """A CSV file: its header (stripped) and its data rows with their line numbers.

    Each row is checked to be as wide as the header.
    """

    def __init__(self, path: Path, *, need_rows: bool = True) -> None:
        self.path = path
        if not path.exists():
            raise DataFormatError(f"{path}: no such file (is this an ATHCC dataset folder?)")
        records = csv_rows(read_text(path, what="ATHCC CSV file"), source=str(path))
        if not records:
            raise DataFormatError(f"{path}: empty file (is this an ATHCC dataset folder?)")
        self.header = [h.strip() for h in records[0][1]]
        self.lower = [h.lower() for h in self.header]
        seen: set[str] = set()
        for c, name in enumerate(self.lower):
            if name in seen:
                raise DataFormatError(f"{path}: column {c + 1} {short(self.header[c])} appears twice")
            seen.add(name)
        self.rows = records[1:]
        if need_rows and not self.rows:
            raise DataFormatError(f"{path}: no data rows, only a header")
        for line, cells in self.rows:
            if len(cells) != len(self.header):
                raise DataFormatError(
                    f"{path}: line {line}: expected {len(self.header)} fields as in the header, "
                    f"got {len(cells)}"
                )

    def column(self, name: str) -> int:
        try:
            return self.lower.index(name.lower())
        except ValueError:
            raise DataFormatError(f"{self.path}: missing column {name!r}") from None

    def where(self, line: int, c: int) -> str:
        return f"{self.path}: line {line}, column {c + 1} {short(self.header[c])}"

    def number(self, line: int, cells: Sequence[str], c: int) -> float:
        """A finite number (no NaN or infinity: the dataset has none)."""
        try:
            value = strict_float(cells[c])
        except ValueError:
            raise DataFormatError(f"{self.where(line, c)}: not a number: {short(cells[c])}") from None
        if not np.isfinite(value):
            raise DataFormatError(f"{self.where(line, c)}: not a finite number: {short(cells[c])}")
        return value

    def coordinate(self, line: int, cells: Sequence[str], c: int) -> float:
        """A finite number within ``MAX_COORDINATE`` (metres)."""
        value = self.number(line, cells, c)
        if abs(value) > MAX_COORDINATE:
            raise DataFormatError(
                f"{self.where(line, c)}: {value!r} m is beyond the ±{MAX_COORDINATE:,.0f} m a position "
                "may have"
            )
        return value

    def length(self, line: int, cells: Sequence[str], c: int) -> float:
        """A body measurement: a finite number of metres in [0, 10]."""
        value = self.number(line, cells, c)
        if not 0.0 <= value <= MAX_BODY_LENGTH:
            raise DataFormatError(f"{self.where(line, c)}: {value!r} m is not a body measurement (0 to 10 m)")
        return value

    def whole(self, line: int, cells: Sequence[str], c: int) -> int:
        text = cells[c]
        if _WHOLE.fullmatch(text) is None:
            raise DataFormatError(f"{self.where(line, c)}: not a whole number: {short(text)}")
        return int(text)

    def numbers(self) -> NDArray[np.float64]:
        """Every cell of every row as a finite number, ``(n_rows, n_columns)``."""
        table = np.empty((len(self.rows), len(self.header)))
        for r, (line, cells) in enumerate(self.rows):
            table[r] = [self.number(line, cells, c) for c in range(len(cells))]
        return table

    def check_coordinates(self, table: NDArray[np.float64], columns: Sequence[int]) -> None:
        """Every row of ``table`` (this file's numbers) within ``MAX_COORDINATE`` in ``columns``."""
        if not columns or not table.size:
            return
        block = np.abs(table[:, list(columns)])
        if np.any(block > MAX_COORDINATE):
            r, k = (int(v) for v in np.argwhere(block > MAX_COORDINATE)[0])
            raise DataFormatError(
                f"{self.where(self.rows[r][0], columns[k])}: {float(table[r, columns[k]])!r} m is beyond the "
                f"±{MAX_COORDINATE:,.0f} m a position may have"
            )


def _marker_columns(table: _Table) -> dict[Joint, list[int]]:
    out = {}
    for marker, joint in MARKERS.items():
        try:
            out[joint] = [table.lower.index(f"{marker}.{axis}") for axis in ("x", "y", "z")]
        except ValueError:
            raise DataFormatError(f"{table.path}: missing columns {marker}.X/.Y/.Z") from None
    return out


def _markers_to_joints(
    table: _Table, values: NDArray[np.float64], participant: AthccParticipant | None
) -> dict[Joint, NDArray[np.float64]]:
    columns = _marker_columns(table)
    table.check_coordinates(values, [c for cols in columns.values() for c in cols])
    joints = {joint: unity_to_ros(values[:, idx]) for joint, idx in columns.items()}
    if participant is not None:
        joints[Joint.RIGHT_ELBOW] = elbow_from_forearm(
            joints[Joint.RIGHT_HAND], joints[Joint.RIGHT_FOREARM], participant.forearm_marker_dist
        )
    return joints


# -- the files ----------------------------------------------------------------------------------------
def read_participants(root: str | os.PathLike[str]) -> dict[int, AthccParticipant]:
    """``endpoints/participants.csv`` (or ``raw_data/participants.csv``) by participant id."""
    base = Path(root)
    path = base / "endpoints" / "participants.csv"
    if not path.exists():
        path = base / "raw_data" / "participants.csv"
    table = _Table(path)
    pid_col = table.column("pid" if "pid" in table.lower else "id")
    finger = "indexFingerLength" if "indexfingerlength" in table.lower else "fingerLength"
    names = ("height", "forearmLength", "forearmMarkerDist", finger, "upperarmLength")
    cols = {k: table.column(k) for k in names}
    hand_col = table.column("handedness")
    out = {}
    for line, cells in table.rows:
        pid = table.whole(line, cells, pid_col)
        if pid in out:
            raise DataFormatError(f"{table.where(line, pid_col)}: participant {pid} appears twice")
        v = {k: table.length(line, cells, c) for k, c in cols.items()}
        out[pid] = AthccParticipant(
            pid=pid,
            handedness=cells[hand_col].strip(),
            height=v["height"],
            forearm_length=v["forearmLength"],
            forearm_marker_dist=v["forearmMarkerDist"],
            index_finger_length=v[finger],
            upper_arm_length=v["upperarmLength"],
        )
    return out


def read_targets(root: str | os.PathLike[str]) -> dict[tuple[int, int], NDArray[np.float64]]:
    """``endpoints/targets.csv``: (pid, cid) -> target position (REP-103 frame)."""
    table = _Table(Path(root) / "endpoints" / "targets.csv")
    c = [table.column(k) for k in ("pid", "cid", "target.X", "target.Y", "target.Z")]
    out = {}
    for line, cells in table.rows:
        key = (table.whole(line, cells, c[0]), table.whole(line, cells, c[1]))
        if key in out:
            raise DataFormatError(f"{table.path}: line {line}: pid {key[0]}, cid {key[1]} appears twice")
        out[key] = unity_to_ros([table.coordinate(line, cells, c[k]) for k in (2, 3, 4)])
    return out


def elbow_from_forearm(
    hand: ArrayLike, forearm_marker: ArrayLike, marker_to_elbow: float | NDArray[np.float64]
) -> NDArray[np.float64]:
    """Elbow estimate: ``marker_to_elbow`` metres beyond the forearm marker on the hand -> marker line.

    NaN where the two markers coincide (no line) or ``marker_to_elbow`` is NaN.
    """
    h = np.asarray(hand, dtype=np.float64)
    f = np.asarray(forearm_marker, dtype=np.float64)
    d = f - h
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float64] = f + marker_to_elbow * d / norm
    return out


def trajectory_ids(root: str | os.PathLike[str]) -> list[tuple[int, int]]:
    """All (pid, cid) with a raw trajectory file, sorted."""
    base = Path(root) / "raw_data"
    if not base.is_dir():
        raise DataFormatError(f"{base}: no raw_data folder (is this an ATHCC dataset folder?)")
    ids = []
    for pdir in base.iterdir():
        if pdir.is_dir() and pdir.name.isascii() and pdir.name.isdigit():
            for f in pdir.glob("collection_*.csv"):
                m = _NAME.match(f.name)
                if m is not None:
                    ids.append((int(pdir.name), int(m.group(1))))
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
    table = _Table(base / "raw_data" / str(pid) / f"collection_{cid}.csv")
    values = table.numbers()
    tc = table.column("time")
    t = values[:, tc]
    if np.any(np.abs(t) > MAX_TIME):
        r = int(np.flatnonzero(np.abs(t) > MAX_TIME)[0])
        raise DataFormatError(f"{table.where(table.rows[r][0], tc)}: time {float(t[r])!r} s is out of range")
    if np.any(np.diff(t) <= 0):
        r = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise DataFormatError(f"{table.path}: line {table.rows[r][0]}: time does not increase")
    if (pid, cid) not in tgts:
        raise DataFormatError(f"{table.path}: no target for pid {pid}, cid {cid} in endpoints/targets.csv")
    joints = _markers_to_joints(table, values, parts.get(pid))
    return AthccTrajectory(pid, cid, t - t[0], joints, tgts[(pid, cid)])


def read_endpoints(root: str | os.PathLike[str]) -> AthccEndpoints:
    """The end postures of ``endpoints/collections.csv`` (see :class:`AthccEndpoints`)."""
    base = Path(root)
    parts = read_participants(base)
    tgts = read_targets(base)
    table = _Table(base / "endpoints" / "collections.csv")
    values = table.numbers()
    ids = {}
    for name in ("pid", "cid"):
        c = table.column(name)
        whole = values[:, c] == np.round(values[:, c])
        if not np.all(whole) or np.any(np.abs(values[:, c]) > 2**31):
            r = int(np.flatnonzero(~whole | (np.abs(values[:, c]) > 2**31))[0])
            raise DataFormatError(
                f"{table.where(table.rows[r][0], c)}: not a whole number: {float(values[r, c])!r}"
            )
        ids[name] = values[:, c].astype(np.int64)
    pid, cid = ids["pid"], ids["cid"]
    time = values[:, table.column("time")]
    joints = _markers_to_joints(table, values, None)
    marker_dist = np.array([parts[int(p)].forearm_marker_dist if int(p) in parts else np.nan for p in pid])
    joints[Joint.RIGHT_ELBOW] = elbow_from_forearm(
        joints[Joint.RIGHT_HAND], joints[Joint.RIGHT_FOREARM], marker_dist[:, None]
    )
    for r, key in enumerate(zip(pid.tolist(), cid.tolist(), strict=True)):
        if key not in tgts:
            raise DataFormatError(
                f"{table.path}: line {table.rows[r][0]}: no target for (pid, cid) {key} in "
                "endpoints/targets.csv"
            )
    targets = np.stack([tgts[(int(p), int(c))] for p, c in zip(pid, cid, strict=True)])
    return AthccEndpoints(pid, cid, time, joints, targets)


# -- as a skeleton stream ----------------------------------------------------------------------------
def athcc_stream(trajectory: AthccTrajectory, *, source: str = "athcc") -> SkeletonStream:
    """One repetition's trajectory as a one-person stream (person id = participant id)."""
    joints = tuple(trajectory.joints)
    positions = np.stack([trajectory.joints[j] for j in joints], axis=1)
    track = Track(str(trajectory.pid), trajectory.time, joints, positions)
    return SkeletonStream((track,), frame=FRAME, up=UP, source=source)


def read_athcc(
    path: str | os.PathLike[str],
    *,
    participants: dict[int, AthccParticipant] | None = None,
    targets: dict[tuple[int, int], NDArray[np.float64]] | None = None,
) -> SkeletonStream:
    """Read ``<root>/raw_data/<pid>/collection_<cid>.csv`` (the dataset's ``endpoints/`` must be there).

    ``participants`` and ``targets`` (from :func:`read_participants` / :func:`read_targets`) avoid
    re-reading them for every repetition.
    """
    p = Path(path)
    m = _NAME.match(p.name)
    pdir = p.parent.name
    if m is None or not (pdir.isascii() and pdir.isdigit()) or p.parent.parent.name != "raw_data":
        raise DataFormatError(
            f"{p}: not an ATHCC raw trajectory (expected <root>/raw_data/<pid>/collection_<cid>.csv)"
        )
    root = p.parent.parent.parent
    traj = read_trajectory(root, int(pdir), int(m.group(1)), participants=participants, targets=targets)
    return athcc_stream(traj, source=str(p))
