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
import io
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.outputs import atomic_file
from deixis.parsing import csv_rows, read_text, strict_float, strict_floats
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers._common import parse_up, short, tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker

__all__ = ["read_csv", "write_csv"]

MAGIC = "deixis.skeleton csv v1"
_TIME = ("t", "time", "timestamp")
_AXES = {"x": 0, "y": 1, "z": 2}


def _comments(text: str) -> dict[str, str]:
    """The ``# key: value`` comment lines of ``text`` (keys lower case; a later line wins)."""
    meta: dict[str, str] = {}
    for line in io.StringIO(text, newline=""):
        body = line.strip()
        if body.startswith("#") and ":" in body:
            key, value = body[1:].split(":", 1)
            meta[key.strip().lower()] = value.strip()
    return meta


def _is_number(text: str) -> bool:
    try:
        strict_float(text)
    except ValueError:
        return False
    return True


def _parse_up(text: str, path: Path) -> tuple[float, float, float]:
    try:
        values: list[object] = [strict_float(v) for v in text.split(",")]
    except ValueError:
        values = [text]
    return parse_up(values, f"{path}: '# up:'")


def _columns(
    header: list[str], path: Path, line: int, tmap: TrackerMap, tracker: object, mirrored: bool | None
) -> tuple[int, int | None, dict[Joint, list[int]]]:
    """The time column, the person column (or None) and, per joint, its x, y, z and conf columns."""
    lower = [h.lower() for h in header]
    t_col = next((lower.index(n) for n in _TIME if n in lower), None)
    if t_col is None:
        raise DataFormatError(
            f"{path}: line {line}: no time column (expected 't' first, got {short(header[:3])})"
        )
    person_col = lower.index("person") if "person" in lower else None
    cols: dict[Joint, list[int]] = {}  # joint -> [col_x, col_y, col_z, col_conf or -1]
    for c, name in enumerate(header):
        if c in (t_col, person_col):
            continue
        base, sep, axis = name.rpartition("_")
        axis = axis.lower()
        if not sep or axis not in (*_AXES, "conf"):
            raise DataFormatError(
                f"{path}: column {c + 1} {short(name)}: expected '<joint>_x', '<joint>_y', '<joint>_z' or "
                f"'<joint>_conf' (or a second time or person column?)"
            )
        joint = tmap.get(base, mirrored=mirrored)
        if joint is None:
            raise DataFormatError(
                f"{path}: column {c + 1} {short(name)}: unknown joint {short(base)}"
                + ("" if tracker is None else f" for tracker {tmap.name}")
                + f" (known: {', '.join(tmap.names[:12])}, ...)"
            )
        slot = cols.setdefault(joint, [-1, -1, -1, -1])
        k = 3 if axis == "conf" else _AXES[axis]
        if slot[k] >= 0:
            raise DataFormatError(f"{path}: column {c + 1} {short(name)}: joint {joint.value!r} given twice")
        slot[k] = c
    for joint, slot in cols.items():
        if min(slot[:3]) < 0:
            raise DataFormatError(f"{path}: joint {joint.value!r} needs all of _x, _y and _z columns")
    return t_col, person_col, cols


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
        The file (UTF-8, a byte-order mark is fine).
    tracker : str or TrackerMap, optional
        Interpret joint names with this tracker's map (default: deixis' names).
    mirrored : bool, optional
        Swap left and right (see :mod:`deixis.skeleton.trackers`); default: the tracker's.
    up, frame : optional
        Override the file's ``# up:`` / ``# frame:``.
    """
    p = Path(path)
    tmap = get_tracker(tracker if tracker is not None else "deixis")
    text = read_text(p, what="skeleton CSV file")
    meta = _comments(text)
    records = csv_rows(text, source=str(p), comments=True)
    if not records:
        raise DataFormatError(f"{p}: no header row (expected 't,person,<joint>_x,<joint>_y,<joint>_z,...')")
    header_line, raw_header = records[0]
    header = [h.strip() for h in raw_header]
    t_col, person_col, cols = _columns(header, p, header_line, tmap, tracker, mirrored)
    joints = list(cols)
    rows = records[1:]
    row_lines = [ln for ln, _ in rows]
    width = len(header)
    for line, row in rows:
        if len(row) != width:
            raise DataFormatError(
                f"{p}: line {line}: expected {width} fields as in the header, got {len(row)}"
            )

    def column(c: int) -> NDArray[np.float64]:
        """Column ``c`` as numbers, empty cells NaN (vectorised; the slow path only finds a bad cell)."""
        cells = [row[c] if row[c].strip() else "nan" for _, row in rows]
        try:
            return strict_floats(cells)
        except ValueError:
            k = next(k for k, text in enumerate(cells) if not _is_number(text))
            where = f"{p}: line {row_lines[k]}, column {c + 1} {short(header[c])}"
            raise DataFormatError(f"{where}: not a number: {short(cells[k])}") from None

    n, m = len(rows), len(joints)
    times = column(t_col)
    if not np.all(np.isfinite(times)):
        k = int(np.flatnonzero(~np.isfinite(times))[0])
        raise DataFormatError(f"{p}: line {row_lines[k]}: missing or invalid time {short(rows[k][1][t_col])}")
    persons = [row[person_col].strip() for _, row in rows] if person_col is not None else ["0"] * n
    pos = np.full((n, m, 3), np.nan)
    conf = np.ones((n, m))
    for k, joint in enumerate(joints):
        cx, cy, cz, cc = cols[joint]
        xyz = np.stack([column(cx), column(cy), column(cz)], axis=1)
        missing = np.isnan(xyz)
        partial = missing.any(axis=1) & ~missing.all(axis=1)
        if np.any(partial):
            line = row_lines[int(np.flatnonzero(partial)[0])]
            raise DataFormatError(f"{p}: line {line}: joint {joint.value!r} has some but not all of x, y, z")
        pos[:, k] = xyz
        if cc >= 0:
            c_val = column(cc)
            bad = ~np.isnan(c_val) & ~((c_val >= 0.0) & (c_val <= 1.0))
            if np.any(bad):
                r = int(np.flatnonzero(bad)[0])
                raise DataFormatError(
                    f"{p}: line {row_lines[r]}, column {cc + 1} {short(header[cc])}: confidence must be "
                    f"in [0, 1], got {float(c_val[r])}"
                )
            conf[:, k] = np.where(np.isnan(c_val), 1.0, c_val)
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
    """Write ``stream`` as deixis skeleton CSV, atomically (:func:`deixis.outputs.atomic_file`).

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
    with atomic_file(path) as fh:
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
