"""Reading what ``deixis resolve`` takes besides a cloud: a joints JSON and a targets CSV.

Formats
-------
joints JSON
    ``{"right_hand": [x, y, z], "right_elbow": [...], "head": [...], ..., "up": [0, 0, 1]}`` in metres;
    ``up`` is optional (the ``--up`` option wins). Joint names: :class:`deixis.skeleton.Joint`.
targets CSV
    Header ``id,x,y,z`` and optionally ``label``; one row per point target, metres.

Labelled object clouds (``.npz``, PLY, PCD) are perception's output and are read by
:func:`deixis.perception.io.read_object_cloud`.

Both readers go through :mod:`deixis.parsing` (a byte-order mark is fine; nesting, number range and
number syntax are checked) and refuse coordinates beyond :data:`~deixis.geometry.rays.MAX_COORDINATE`,
naming the file, the joint or the row and column.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.parsing import csv_rows, read_json, read_text, strict_float
from deixis.resolve.candidates import Candidates
from deixis.skeleton.pose import Pose

__all__ = ["read_joints_json", "read_targets_csv"]


def _short(value: object, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _xyz(value: Any, where: str) -> list[float]:
    """``[x, y, z]``: three finite numbers (not booleans) within ``MAX_COORDINATE``."""
    numbers = isinstance(value, list) and len(value) == 3
    numbers = numbers and all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in value
    )
    if not numbers:
        raise DataFormatError(f"{where}: expected [x, y, z] numbers, got {_short(value, 60)}")
    xyz = [float("nan") if v is None else float(v) for v in value]
    if not all(np.isfinite(xyz)):
        raise DataFormatError(f"{where}: a NaN, null or infinite coordinate in {_short(value, 60)}")
    if max(abs(v) for v in xyz) > MAX_COORDINATE:
        raise DataFormatError(
            f"{where}: {_short(xyz, 80)} is beyond the ±{MAX_COORDINATE:,.0f} m a position may have"
        )
    return xyz


def read_joints_json(path: str | os.PathLike[str], up: ArrayLike | None = None) -> Pose:
    """A :class:`Pose` from a joints JSON file (see module docstring)."""
    p = Path(path)
    data = read_json(p, what="joints JSON file")
    if not isinstance(data, dict):
        raise DataFormatError(f"{p}: expected a JSON object mapping joint names to [x, y, z]")
    joints: dict[str, list[float]] = {}
    file_up = None
    for name, value in data.items():
        xyz = _xyz(value, f"{p}: {_short(name)}")
        if name == "up":
            file_up = xyz
        else:
            joints[name] = xyz
    try:
        return Pose.from_dict(joints, up=up if up is not None else file_up, source=str(p))
    except InputError as err:
        raise DataFormatError(str(err)) from None


def read_targets_csv(path: str | os.PathLike[str]) -> Candidates:
    """Point targets from a CSV with columns ``id,x,y,z[,label]`` (any case, any order)."""
    p = Path(path)
    records = csv_rows(read_text(p, what="targets CSV file"), source=str(p))
    if not records:
        raise DataFormatError(f"{p}: empty file; expected a header id,x,y,z")
    header = [h.strip().lower() for h in records[0][1]]
    for c, name in enumerate(header):
        if name and name in header[:c]:
            raise DataFormatError(f"{p}: column {c + 1} {_short(name)} appears twice")
    missing = [c for c in ("id", "x", "y", "z") if c not in header]
    if missing:
        raise DataFormatError(
            f"{p}: missing column(s) {', '.join(missing)}; expected header id,x,y,z[,label]"
        )
    col = {c: header.index(c) for c in header}
    ids: list[str] = []
    points: list[list[float]] = []
    labels: list[str | None] = []
    for row, cells in records[1:]:
        if len(cells) < len(header) or any(c.strip() for c in cells[len(header) :]):
            raise DataFormatError(f"{p}: row {row}: expected {len(header)} columns, got {len(cells)}")
        xyz = []
        for axis in ("x", "y", "z"):
            text = cells[col[axis]]
            try:
                xyz.append(strict_float(text))
            except ValueError:
                where = f"{p}: row {row}, column {axis!r}"
                raise DataFormatError(f"{where}: not a number: {_short(text)}") from None
        if not np.all(np.isfinite(xyz)):
            raise DataFormatError(f"{p}: row {row}: coordinates must be finite, got {xyz}")
        if max(abs(v) for v in xyz) > MAX_COORDINATE:
            axis = "xyz"[int(np.argmax(np.abs(xyz)))]
            raise DataFormatError(
                f"{p}: row {row}, column {axis!r}: {max(xyz, key=abs)!r} m is beyond the "
                f"±{MAX_COORDINATE:,.0f} m a position may have"
            )
        target_id = cells[col["id"]].strip()
        if not target_id:
            raise DataFormatError(f"{p}: row {row}, column 'id': empty target id")
        ids.append(target_id)
        points.append(xyz)
        labels.append(cells[col["label"]].strip() or None if "label" in col else None)
    if not ids:
        raise DataFormatError(f"{p}: no targets (only a header)")
    try:
        return Candidates.from_points(ids, np.asarray(points), labels)
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from None
