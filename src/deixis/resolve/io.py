"""Reading what ``deixis resolve`` takes: a joints JSON, a targets CSV, a labelled object cloud.

Formats
-------
joints JSON
    ``{"right_hand": [x, y, z], "right_elbow": [...], "head": [...], ..., "up": [0, 0, 1]}`` in metres;
    ``up`` is optional (the ``--up`` option wins). Joint names: :class:`deixis.skeleton.Joint`.
targets CSV
    Header ``id,x,y,z`` and optionally ``label``; one row per point target, metres.
object cloud
    ``.npz`` with ``points`` (n, 3) and a per-point object id in ``ids`` (or ``labels``), optionally
    ``names`` (n_objects,) with ``name_ids`` (n_objects,) giving each object a label; or PLY / PCD with
    ``x, y, z`` and a per-point integer ``label`` (or ``object``/``id``) property; ``-1`` (or 0 in PLY
    ``label``, the background convention of many segmenters, when asked) is background.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np

from deixis.errors import DataFormatError, InputError
from deixis.resolve.candidates import Candidates
from deixis.skeleton.pose import Pose

__all__ = ["read_joints_json", "read_object_cloud", "read_targets_csv"]


def read_joints_json(path: str | os.PathLike[str], up: np.ndarray | None = None) -> Pose:
    """A :class:`Pose` from a joints JSON file (see module docstring)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFormatError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataFormatError(f"{p}: not valid JSON ({err})") from err
    if not isinstance(data, dict):
        raise DataFormatError(f"{p}: expected a JSON object mapping joint names to [x, y, z]")
    try:
        return Pose.from_dict(data, up=up, source=str(p))
    except InputError as err:
        raise DataFormatError(str(err)) from None


def read_targets_csv(path: str | os.PathLike[str]) -> Candidates:
    """Point targets from a CSV with columns ``id,x,y,z[,label]``."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise DataFormatError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise DataFormatError(f"{p}: cannot read CSV ({err})") from err
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise DataFormatError(f"{p}: empty file; expected a header id,x,y,z")
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in ("id", "x", "y", "z") if c not in header]
    if missing:
        raise DataFormatError(
            f"{p}: missing column(s) {', '.join(missing)}; expected header id,x,y,z[,label]"
        )
    col = {c: header.index(c) for c in header}
    ids, points, labels = [], [], []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) < len(header):
            raise DataFormatError(f"{p}: row {i}: expected {len(header)} columns, got {len(r)}")
        try:
            xyz = [float(r[col[c]]) for c in ("x", "y", "z")]
        except ValueError:
            bad = next(c for c in ("x", "y", "z") if not _is_float(r[col[c]]))
            raise DataFormatError(f"{p}: row {i}, column {bad!r}: not a number: {r[col[bad]]!r}") from None
        if not np.all(np.isfinite(xyz)):
            raise DataFormatError(f"{p}: row {i}: coordinates must be finite, got {xyz}")
        ids.append(r[col["id"]].strip())
        points.append(xyz)
        labels.append(r[col["label"]].strip() or None if "label" in col else None)
    if not ids:
        raise DataFormatError(f"{p}: no targets (only a header)")
    try:
        return Candidates.from_points(ids, np.asarray(points), labels)
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


_ID_FIELDS = ("label", "object", "id", "ids", "labels", "instance")


def read_object_cloud(path: str | os.PathLike[str], *, background: tuple[str, ...] = ("-1",)) -> Candidates:
    """Point-cloud objects from ``.npz``, ``.ply`` or ``.pcd`` with a per-point object id."""
    p = Path(path)
    if not p.exists():
        raise DataFormatError(f"{p}: no such file")
    suffix = p.suffix.lower()
    names: dict[str, str] = {}
    if suffix == ".npz":
        try:
            with np.load(p, allow_pickle=False) as data:
                if "points" not in data:
                    raise DataFormatError(f"{p}: missing array 'points' (n, 3)")
                points = np.asarray(data["points"], dtype=np.float64)
                key = next((k for k in ("ids", "labels", "label", "object") if k in data), None)
                if key is None:
                    raise DataFormatError(f"{p}: missing per-point object ids ('ids' or 'labels')")
                ids = np.asarray(data[key])
                if "names" in data and "name_ids" in data:
                    names = {str(k): str(v) for k, v in zip(data["name_ids"], data["names"], strict=False)}
        except (OSError, ValueError) as err:
            raise DataFormatError(f"{p}: not a readable .npz ({err})") from err
    elif suffix in (".ply", ".pcd"):
        from deixis.perception.io import read_cloud

        cloud = read_cloud(p)
        points = cloud.points
        key = next((k for k in _ID_FIELDS if k in cloud.fields), None)
        if key is None:
            raise DataFormatError(
                f"{p}: no per-point object id property (expected one of {', '.join(_ID_FIELDS)})"
            )
        ids = np.asarray(cloud.fields[key])
    else:
        raise DataFormatError(f"{p}: unknown cloud format {suffix!r}; expected .npz, .ply or .pcd")
    if points.ndim != 2 or points.shape[1] != 3:
        raise DataFormatError(f"{p}: expected points of shape (n, 3), got {points.shape}")
    if ids.shape[0] != points.shape[0]:
        raise DataFormatError(f"{p}: {points.shape[0]} points but {ids.shape[0]} object ids")
    if np.issubdtype(ids.dtype, np.floating):
        ids = ids.astype(np.int64)
    try:
        return Candidates.from_labelled_cloud(points, ids, names, ignore=("", *background))
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from None
