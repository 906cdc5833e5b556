"""Helpers shared by the skeleton readers: numbers checked where they enter, rows grouped into tracks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.skeleton.joints import Joint
from deixis.skeleton.stream import MAX_TIME, Track

__all__ = ["check_values", "parse_up", "short", "tracks_from_rows"]

_MAX_TIME_TEXT = f"±{MAX_TIME:.0e} s".replace("e+", "e")


def short(value: object, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters: error messages quote the input, not all of it."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def parse_up(values: Sequence[object], where: str) -> tuple[float, float, float]:
    """Three finite numbers (not booleans), not all zero, each within ``MAX_COORDINATE``: an up vector.

    ``where`` (e.g. ``"path: '# up:'"``) starts the :class:`DataFormatError`.
    """
    ok = len(values) == 3 and all(
        isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= MAX_COORDINATE for v in values
    )
    if not ok or not any(values):  # abs(nan) <= x is False, so NaN is refused too
        raise DataFormatError(
            f"{where}: expected three numbers such as 0, 0, 1 (not all zero), got {short(values)}"
        )
    x, y, z = (float(v) for v in values)  # type: ignore[arg-type]
    return x, y, z


def check_values(
    times: NDArray[np.float64],
    positions: NDArray[np.float64],
    joints: Sequence[Joint],
    *,
    source: str,
    rows: Sequence[int] | NDArray[np.int64],
    what: str = "row",
) -> None:
    """Refuse times and coordinates beyond their bounds, naming ``source``, the ``what`` number and the joint.

    The bounds are :data:`~deixis.skeleton.stream.MAX_TIME` and :data:`~deixis.geometry.rays.MAX_COORDINATE`.

    ``positions`` has shape ``(n_rows, n_joints, 3)``; NaN (not tracked) is allowed, infinity is not.
    """
    t = np.asarray(times, dtype=np.float64)
    bad_t = ~np.isfinite(t) | (np.abs(np.where(np.isfinite(t), t, 0.0)) > MAX_TIME)
    if np.any(bad_t):
        i = int(np.flatnonzero(bad_t)[0])
        raise DataFormatError(
            f"{source}: {what} {rows[i]}: time {float(t[i])!r} is not a number of seconds within "
            f"{_MAX_TIME_TEXT}"
        )
    pos = np.asarray(positions, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        bad = np.isinf(pos) | (np.abs(np.nan_to_num(pos, nan=0.0, posinf=0.0, neginf=0.0)) > MAX_COORDINATE)
    if np.any(bad):
        r, k, a = (int(v) for v in np.argwhere(bad)[0])
        raise DataFormatError(
            f"{source}: {what} {rows[r]}: joint {joints[k].value!r}: {'xyz'[a]} = {float(pos[r, k, a])!r} "
            f"m is beyond the ±{MAX_COORDINATE:,.0f} m a position may have"
        )


def tracks_from_rows(
    times: NDArray[np.float64],
    persons: Sequence[str],
    joints: Sequence[Joint],
    positions: NDArray[np.float64],
    confidence: NDArray[np.float64],
    *,
    source: str,
    rows: Sequence[int] | None = None,
    what: str = "row",
) -> tuple[list[Track], int]:
    """Group person-frames into one :class:`Track` per person (in order of first appearance).

    ``positions`` has shape ``(n_rows, n_joints, 3)`` (NaN = missing) and ``confidence``
    ``(n_rows, n_joints)``. Times and coordinates are checked with :func:`check_values`. Time must not go
    back within a person (a :class:`DataFormatError` names ``source`` and the ``what`` number from
    ``rows``); rows repeating a person's timestamp are duplicated frames, merged into the first (its
    values win). Returns the tracks and the number of merged duplicates. Linear in the number of rows,
    however many people there are.
    """
    t = np.asarray(times, dtype=np.float64)
    row_no = np.asarray(rows if rows is not None else np.arange(1, t.shape[0] + 1))
    check_values(t, positions, joints, source=source, rows=row_no, what=what)
    groups: dict[str, list[int]] = {}
    for i, person in enumerate(persons):
        groups.setdefault(str(person), []).append(i)
    tracks: list[Track] = []
    duplicates = 0
    for person, members in groups.items():
        idx = np.asarray(members, dtype=np.int64)
        tp = t[idx]
        dt = np.diff(tp)
        if np.any(dt < 0):
            k = int(np.flatnonzero(dt < 0)[0]) + 1
            raise DataFormatError(
                f"{source}: {what} {row_no[idx[k]]}: time goes back for person {short(person)} "
                f"({float(tp[k])!r} s after {float(tp[k - 1])!r} s); expected non-decreasing time"
            )
        pos = positions[idx].copy()
        conf = confidence[idx].copy()
        dup = np.flatnonzero(dt == 0) + 1
        if dup.size:
            duplicates += int(dup.size)
            keep = np.ones(idx.shape[0], dtype=bool)
            keep[dup] = False
            # Index of the first row of each run of equal times.
            first = np.maximum.accumulate(np.where(keep, np.arange(idx.shape[0]), 0))
            for k in dup.tolist():
                f = int(first[k])
                fill = np.isnan(pos[f, :, 0]) & ~np.isnan(pos[k, :, 0])
                pos[f, fill] = pos[k, fill]
                conf[f, fill] = conf[k, fill]
            tp, pos, conf = tp[keep], pos[keep], conf[keep]
        present = ~np.isnan(pos[..., 0])
        used: NDArray[np.bool_] = np.asarray(present.any(axis=0))
        js = tuple(j for j, u in zip(joints, list(used), strict=True) if u)
        tracks.append(Track(person, tp, js, pos[:, used], np.where(present, conf, 0.0)[:, used]))
    return tracks, duplicates
