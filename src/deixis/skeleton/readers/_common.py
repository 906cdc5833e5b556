"""Helpers shared by the skeleton readers: atomic text output and building tracks from row arrays."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError
from deixis.skeleton.joints import Joint
from deixis.skeleton.stream import Track

__all__ = ["atomic_text", "tracks_from_rows"]


@contextmanager
def atomic_text(path: str | os.PathLike[str]) -> Iterator[TextIO]:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` on success only."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            yield fh
        Path(tmp).replace(target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
    """Group person-frames into one :class:`Track` per person.

    ``positions`` has shape ``(n_rows, n_joints, 3)`` (NaN = missing) and ``confidence``
    ``(n_rows, n_joints)``. Time must not go back within a person (a :class:`DataFormatError` names
    ``source`` and the ``what`` number from ``rows``); rows repeating a person's timestamp are
    duplicated frames, merged into the first (its values win). Returns the tracks and the number of
    merged duplicates.
    """
    t = np.asarray(times, dtype=np.float64)
    row_no = np.asarray(rows if rows is not None else np.arange(1, t.shape[0] + 1))
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataFormatError(f"{source}: {what} {row_no[i]}: time is not a finite number")
    person_arr = np.asarray([str(p) for p in persons], dtype=object)
    order: dict[str, None] = dict.fromkeys(person_arr.tolist())
    tracks: list[Track] = []
    duplicates = 0
    for person in order:
        idx = np.flatnonzero(person_arr == person)
        tp = t[idx]
        dt = np.diff(tp)
        if np.any(dt < 0):
            k = int(np.flatnonzero(dt < 0)[0]) + 1
            raise DataFormatError(
                f"{source}: {what} {row_no[idx[k]]}: time goes back for person {person!r} "
                f"({tp[k]!r} s after {tp[k - 1]!r} s); expected non-decreasing time"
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
