"""deixis' skeleton CSV: one row per person per frame (the format is written out in ``docs/FORMATS.md``).

::

    # deixis.skeleton csv v1
    # frame: openni_depth_frame
    # up: 0,0,1
    t,person,head_x,head_y,head_z,right_hand_x,right_hand_y,right_hand_z,right_hand_conf
    0.000,1,0.12,0.30,1.61,0.35,-0.20,1.20,0.9
    0.033,1,0.12,0.30,1.61,,,,

``t`` is seconds (``time`` and ``timestamp`` are accepted too), ``person`` an id (optional: one person
``"0"`` when absent), then ``<joint>_x, <joint>_y, <joint>_z`` in metres and an optional
``<joint>_conf`` in ``[0, 1]`` for any joint. Joint names are deixis' (:class:`~deixis.skeleton.Joint`)
or, with ``tracker=``, a tracker's own (``HandRight_x`` with ``tracker="kinect_v2"``). Empty cells mean
"not tracked". Lines starting with ``#`` are comments; ``# frame: NAME`` and ``# up: X,Y,Z`` set the
stream's sensor frame and up direction (default ``world`` and ``0,0,1``).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers._common import atomic_text, tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker

__all__ = ["read_csv", "write_csv"]

MAGIC = "deixis.skeleton csv v1"
_TIME = ("t", "time", "timestamp")
_AXES = {"x": 0, "y": 1, "z": 2}


def _parse_up(text: str, path: Path) -> tuple[float, float, float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        vals = []
    if len(vals) != 3 or not np.all(np.isfinite(vals)) or np.linalg.norm(vals) == 0:
        raise DataFormatError(f"{path}: '# up:' must be three numbers like 0,0,1, got {text!r}")
    return vals[0], vals[1], vals[2]


def read_csv(
    path: str | os.PathLike[str],
    *,
    tracker: str | TrackerMap | None = None,
    mirrored: bool | None = None,
    up: ArrayLike | None = None,
    frame: str | None = None,
) -> SkeletonStream:
    """Read a skeleton CSV (see the module docstring) into a :class:`SkeletonStream`.

    Parameters
    ----------
    path : path
        The file.
    tracker : str or TrackerMap, optional
        Interpret joint names with this tracker's map (default: deixis' names).
    mirrored : bool, optional
        Swap left and right (see :mod:`deixis.skeleton.trackers`); default: the tracker's.
    up, frame : optional
        Override the file's ``# up:`` / ``# frame:``.
    """
    p = Path(path)
    tmap = get_tracker(tracker if tracker is not None else "deixis")
    meta: dict[str, str] = {}
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            lines = [(i, line) for i, line in enumerate(fh, start=1)]
    except FileNotFoundError:
        raise DataFormatError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{p}: cannot read ({err})") from err
    data_lines: list[tuple[int, str]] = []
    for i, line in lines:
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped[1:].strip()
            if ":" in body:
                key, value = body.split(":", 1)
                meta[key.strip().lower()] = value.strip()
            continue
        data_lines.append((i, line))
    if not data_lines:
        raise DataFormatError(f"{p}: no header row (expected 't,person,<joint>_x,<joint>_y,<joint>_z,...')")
    try:
        parsed = list(csv.reader([ln for _, ln in data_lines]))
    except csv.Error as err:
        raise DataFormatError(f"{p}: malformed CSV ({err})") from err
    header = [h.strip() for h in parsed[0]]
    header_line = data_lines[0][0]
    lower = [h.lower() for h in header]
    t_col = next((lower.index(n) for n in _TIME if n in lower), None)
    if t_col is None:
        raise DataFormatError(
            f"{p}: line {header_line}: no time column (expected 't' first, got {header[:3]})"
        )
    person_col = lower.index("person") if "person" in lower else None
    # joint -> [col_x, col_y, col_z, col_conf or -1]
    cols: dict[Joint, list[int]] = {}
    for c, name in enumerate(header):
        if c in (t_col, person_col):
            continue
        base, sep, axis = name.rpartition("_")
        axis = axis.lower()
        if not sep or axis not in (*_AXES, "conf"):
            raise DataFormatError(
                f"{p}: column {c + 1} {name!r}: expected '<joint>_x', '<joint>_y', '<joint>_z' or "
                f"'<joint>_conf'"
            )
        joint = tmap.get(base, mirrored=mirrored)
        if joint is None:
            raise DataFormatError(
                f"{p}: column {c + 1} {name!r}: unknown joint {base!r}"
                + ("" if tracker is None else f" for tracker {tmap.name}")
                + f" (known: {', '.join(tmap.names[:12])}, ...)"
            )
        slot = cols.setdefault(joint, [-1, -1, -1, -1])
        k = 3 if axis == "conf" else _AXES[axis]
        if slot[k] >= 0:
            raise DataFormatError(f"{p}: column {c + 1} {name!r}: joint {joint.value!r} given twice")
        slot[k] = c
    for joint, slot in cols.items():
        if min(slot[:3]) < 0:
            raise DataFormatError(f"{p}: joint {joint.value!r} needs all of _x, _y and _z columns")
    joints = list(cols)
    rows = parsed[1:]
    row_lines = [ln for ln, _ in data_lines[1:]]
    n, m = len(rows), len(joints)
    times = np.empty(n)
    persons: list[str] = []
    pos = np.full((n, m, 3), np.nan)
    conf = np.ones((n, m))
    width = len(header)

    def num(text: str, r: int, c: int) -> float:
        s = text.strip()
        if not s or s.lower() == "nan":
            return float("nan")
        try:
            return float(s)
        except ValueError:
            raise DataFormatError(
                f"{p}: line {row_lines[r]}, column {c + 1} {header[c]!r}: not a number: {text!r}"
            ) from None

    for r, row in enumerate(rows):
        if len(row) != width:
            raise DataFormatError(
                f"{p}: line {row_lines[r]}: expected {width} fields as in the header, got {len(row)}"
            )
        times[r] = num(row[t_col], r, t_col)
        if not np.isfinite(times[r]):
            raise DataFormatError(f"{p}: line {row_lines[r]}: missing or invalid time {row[t_col]!r}")
        persons.append(row[person_col].strip() if person_col is not None else "0")
        for k, joint in enumerate(joints):
            cx, cy, cz, cc = cols[joint]
            xyz = (num(row[cx], r, cx), num(row[cy], r, cy), num(row[cz], r, cz))
            finite = np.isfinite(xyz)
            if finite.any() and not finite.all():
                raise DataFormatError(
                    f"{p}: line {row_lines[r]}: joint {joint.value!r} has some but not all of x, y, z"
                )
            pos[r, k] = xyz
            if cc >= 0:
                c_val = num(row[cc], r, cc)
                if np.isfinite(c_val) and not 0.0 <= c_val <= 1.0:
                    raise DataFormatError(
                        f"{p}: line {row_lines[r]}, column {cc + 1} {header[cc]!r}: confidence must be "
                        f"in [0, 1], got {c_val}"
                    )
                conf[r, k] = c_val if np.isfinite(c_val) else 1.0
    tracks, _ = tracks_from_rows(
        times, persons, joints, pos, conf, source=str(p), rows=row_lines, what="line"
    )
    file_up = _parse_up(meta["up"], p) if "up" in meta else (0.0, 0.0, 1.0)
    try:
        return SkeletonStream(
            tuple(tracks),
            frame=frame or meta.get("frame", "world"),
            up=np.asarray(up if up is not None else file_up, dtype=np.float64),
            source=str(p),
        )
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from err


def write_csv(
    stream: SkeletonStream, path: str | os.PathLike[str], *, confidence: bool | None = None
) -> None:
    """Write ``stream`` as deixis skeleton CSV, atomically (a temporary file renamed into place).

    ``confidence`` writes ``<joint>_conf`` columns; by default only when some confidence is below 1.
    Values are written with full float precision, so reading gives back the same numbers.
    """
    joint_set = {j for t in stream.tracks for j in t.joints}
    joints = [j for j in Joint if j in joint_set]
    if confidence is None:
        confidence = any(
            np.any(t.confidence[~np.isnan(t.positions[..., 0])] < 1.0) for t in stream.tracks if len(t)
        )
    header = ["t", "person"]
    for j in joints:
        header += [f"{j.value}_x", f"{j.value}_y", f"{j.value}_z"]
        if confidence:
            header.append(f"{j.value}_conf")
    entries = sorted((float(t.time[i]), k, i) for k, t in enumerate(stream.tracks) for i in range(len(t)))
    with atomic_text(path) as fh:
        fh.write(f"# {MAGIC}\n# frame: {stream.frame}\n# up: {','.join(repr(float(v)) for v in stream.up)}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        col = [{j: c for c, j in enumerate(t.joints)} for t in stream.tracks]
        for t_val, k, i in entries:
            track = stream.tracks[k]
            row = [repr(t_val), track.person]
            for j in joints:
                c = col[k].get(j)
                if c is None or np.isnan(track.positions[i, c, 0]):
                    row += ["", "", ""] + ([""] if confidence else [])
                    continue
                row += [repr(float(v)) for v in track.positions[i, c]]
                if confidence:
                    row.append(repr(float(track.confidence[i, c])))
            w.writerow(row)
