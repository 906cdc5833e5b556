"""The "pointing trials" dataset layout on disk: labelled pointing gestures of any source (paper Sec. 6).

A dataset is a folder with three files (``docs/FORMATS.md`` has the same with an example):

``trials.csv``
    One row per sample: ``subject, trial, t, target``, then ``<joint>_x, <joint>_y, <joint>_z`` for
    every joint recorded (canonical names from :class:`deixis.skeleton.Joint`, e.g. ``right_hand_x``),
    and optionally ``arm`` (``right``/``left``, the pointing arm; default ``meta.json``'s ``arm``).
    Endpoint data has one row per trial; frame data has one row per frame of the gesture's hold phase
    (``t`` in seconds, increasing within a trial). ``subject`` and ``trial`` are free text; a trial is
    identified by the pair, and its rows are contiguous. ``target`` names a row of ``targets.csv``.
``targets.csv``
    ``target, x, y, z`` in the same frame and units, and optionally ``radius`` (the target's physical
    size, used to draw it in Figure 5).
``meta.json``
    ``{"format": "deixis.trials", "version": 1, "units": "m", "up": [0, 0, 1], "frame": "...",
    "source": "...", "arm": "right"}``; optionally ``"subjects"``: the subjects the study had (each must
    have trials) and ``"notes"``: free text.

Reading validates and raises :class:`DataFormatError` whose message starts with the file's path and
names the line and column: missing or repeated columns, unknown target ids, unknown joints, cells that
are not plain numbers (:func:`deixis.parsing.strict_float`), coordinates beyond
:data:`~deixis.geometry.rays.MAX_COORDINATE`, NaN joint coordinates (unless ``on_nan="drop"``), a subject
listed in ``meta.json`` without trials, time going backwards. UTF-8 files with a byte-order mark are
read. Writing goes through :func:`deixis.outputs.staged_directory`: the three files appear together or
not at all, so an interruption never leaves a dataset that does not load.

The in-memory types, :class:`TrialsDataset` and :class:`TrialsMeta`, are :mod:`deixis.data.dataset`'s
and are importable from here too.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.data.dataset import FORMAT, RowError, TrialsDataset, TrialsMeta
from deixis.errors import DataFormatError, InputError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.outputs import staged_directory, write_json, write_text
from deixis.parsing import csv_rows, read_json, read_text, strict_float, strict_floats
from deixis.skeleton.joints import Joint

__all__ = [
    "FILES",
    "FORMAT",
    "TRIALS_COLUMNS",
    "TrialsDataset",
    "TrialsMeta",
    "read_trials",
    "write_trials",
]

#: The leading columns of ``trials.csv``.
TRIALS_COLUMNS = ("subject", "trial", "t", "target")
#: The files of a dataset folder.
FILES = ("trials.csv", "targets.csv", "meta.json")
_AXES = ("x", "y", "z")
_NEEDS = "a trials dataset needs trials.csv, targets.csv and meta.json"


def _short(value: object, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


# -- writing ---------------------------------------------------------------------------------------------
def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "nan"
    text = f"{float(x) + 0.0:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _trials_csv(dataset: TrialsDataset) -> str:
    joints = list(dataset.joints)
    has_arm = bool(np.any(dataset.arms != dataset.meta.arm))
    header = [*TRIALS_COLUMNS, *(["arm"] if has_arm else [])]
    header += [f"{j.value}_{a}" for j in joints for a in _AXES]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    stacked = np.concatenate([dataset.joints[j] for j in joints], axis=1)
    for i in range(dataset.n_rows):
        row = [
            str(dataset.subject[i]),
            str(dataset.trial[i]),
            _fmt(float(dataset.t[i])),
            str(dataset.target[i]),
        ]
        if has_arm:
            row.append(str(dataset.arms[i]))
        row.extend(_fmt(float(v)) for v in stacked[i])
        writer.writerow(row)
    return buf.getvalue()


def _targets_csv(dataset: TrialsDataset) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    with_radius = dataset.radius is not None and len(dataset.radius) > 0
    writer.writerow(["target", "x", "y", "z", *(["radius"] if with_radius else [])])
    for key, p in dataset.targets.items():
        extra = []
        if dataset.radius is not None and with_radius:
            r = dataset.radius.get(key)
            extra = [_fmt(r) if r is not None else ""]
        writer.writerow([key, *(_fmt(float(v)) for v in p), *extra])
    return buf.getvalue()


def write_trials(dataset: TrialsDataset, folder: str | os.PathLike[str]) -> Path:
    """Write ``dataset`` as ``trials.csv``, ``targets.csv`` and ``meta.json`` in ``folder``; return it.

    The folder appears (or is replaced) as a whole once the three files are written
    (:func:`deixis.outputs.staged_directory`); an existing folder is replaced only if it holds nothing
    but a dataset's files (or was written by deixis), else :class:`~deixis.errors.OutputError`.
    """
    out = Path(folder)
    with staged_directory(out, names=FILES) as tmp:
        write_text(tmp / "targets.csv", _targets_csv(dataset))
        write_text(tmp / "trials.csv", _trials_csv(dataset))
        write_json(tmp / "meta.json", dataset.meta.to_dict())
    return out


# -- reading ---------------------------------------------------------------------------------------------
class _Csv:
    """A CSV file of the dataset: its header (stripped, no repeats) and its rows, each as wide."""

    def __init__(self, path: Path) -> None:
        if not path.is_file() and not path.exists():
            raise DataFormatError(f"{path}: no such file ({_NEEDS})")
        self.path = path
        records = csv_rows(read_text(path, what="CSV file"), source=str(path))
        if not records:
            raise DataFormatError(f"{path}: empty file")
        self.header = [h.strip() for h in records[0][1]]
        for c, name in enumerate(self.header):
            if name in self.header[:c]:
                raise DataFormatError(f"{path}: column {c + 1} {_short(name)} appears twice")
        self.lines = [line for line, _ in records[1:]]
        self.rows = [cells for _, cells in records[1:]]
        for line, cells in records[1:]:
            if len(cells) != len(self.header):
                raise DataFormatError(
                    f"{path}: line {line}: expected {len(self.header)} fields, got {len(cells)}"
                )

    def need(self, names: Sequence[str]) -> list[int]:
        missing = [c for c in names if c not in self.header]
        if missing:
            plural = "s" if len(missing) > 1 else ""
            raise DataFormatError(f"{self.path}: missing column{plural} {', '.join(map(repr, missing))}")
        return [self.header.index(c) for c in names]

    def text(self, c: int) -> list[str]:
        return [r[c].strip() for r in self.rows]

    def numbers(self, c: int, *, coordinate: bool = False) -> NDArray[np.float64]:
        """Column ``c`` as numbers (empty cells and ``nan`` are NaN); coordinates within the bound."""
        cells = [r[c] if r[c].strip() else "nan" for r in self.rows]
        try:
            values = strict_floats(cells)
        except ValueError:
            for k, v in enumerate(cells):
                try:
                    strict_float(v)
                except ValueError:
                    where = f"{self.path}: line {self.lines[k]}, column {self.header[c]!r}"
                    raise DataFormatError(f"{where}: not a number: {_short(v)}") from None
            raise  # pragma: no cover - strict_floats and strict_float agree
        if coordinate:
            with np.errstate(invalid="ignore"):
                far = np.isinf(values) | (np.abs(values) > MAX_COORDINATE)
            if np.any(far):
                k = int(np.flatnonzero(far)[0])
                raise DataFormatError(
                    f"{self.path}: line {self.lines[k]}, column {self.header[c]!r}: {float(values[k])!r} m "
                    f"is not a position (beyond ±{MAX_COORDINATE:,.0f} m)"
                )
        return values


def _meta_up(value: Any, path: Path) -> tuple[float, float, float]:
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not all(abs(v) <= MAX_COORDINATE for v in value) or not any(value):
        raise DataFormatError(f"{path}: 'up' must be three numbers such as [0, 0, 1], got {_short(value)}")
    return float(value[0]), float(value[1]), float(value[2])


def _meta_texts(data: dict[str, Any], key: str, path: Path) -> tuple[str, ...] | None:
    value = data.get(key)
    if value is None:
        return None
    ok = isinstance(value, list) and all(isinstance(v, str | int) and not isinstance(v, bool) for v in value)
    if not ok:
        raise DataFormatError(f"{path}: {key!r} must be a list of texts, got {_short(value)}")
    return tuple(str(v) for v in value)


def _read_meta(path: Path) -> TrialsMeta:
    if not path.exists():
        raise DataFormatError(f"{path}: no such file ({_NEEDS})")
    data = read_json(path, what="trials meta.json")
    if not isinstance(data, dict):
        raise DataFormatError(f"{path}: expected a JSON object")
    if data.get("format", FORMAT) != FORMAT:
        raise DataFormatError(f'{path}: not a trials dataset (expected "format": "{FORMAT}")')
    texts = {}
    for key, default in (("frame", "world"), ("source", ""), ("units", "m"), ("arm", "right")):
        value = data.get(key, default)
        if not isinstance(value, str):
            raise DataFormatError(f"{path}: {key!r} must be a text, got {_short(value)}")
        texts[key] = value
    try:
        return TrialsMeta(
            up=_meta_up(data["up"], path) if "up" in data else (0.0, 0.0, 1.0),
            frame=texts["frame"],
            source=texts["source"],
            units=texts["units"],
            arm=texts["arm"],
            subjects=_meta_texts(data, "subjects", path),
            notes=_meta_texts(data, "notes", path) or (),
        )
    except InputError as err:
        raise DataFormatError(f"{path}: {err}") from err


def _read_targets(path: Path) -> tuple[dict[str, NDArray[np.float64]], dict[str, float]]:
    table = _Csv(path)
    tc = table.need(["target", "x", "y", "z"])
    ids = table.text(tc[0])
    xyz = np.stack([table.numbers(c, coordinate=True) for c in tc[1:]], axis=1) if ids else np.zeros((0, 3))
    radii = table.numbers(table.header.index("radius")) if "radius" in table.header else None
    targets: dict[str, NDArray[np.float64]] = {}
    radius: dict[str, float] = {}
    for i, key in enumerate(ids):
        line = table.lines[i]
        if not key:
            raise DataFormatError(f"{path}: line {line}: empty target id")
        if key in targets:
            raise DataFormatError(f"{path}: line {line}: target id {_short(key)} appears twice")
        if not np.all(np.isfinite(xyz[i])):
            raise DataFormatError(f"{path}: line {line}: target {_short(key)} has a NaN coordinate")
        targets[key] = xyz[i]
        if radii is not None and not np.isnan(radii[i]):
            if not (np.isfinite(radii[i]) and radii[i] > 0):
                raise DataFormatError(
                    f"{path}: line {line}, column 'radius': must be positive, got {float(radii[i])!r}"
                )
            radius[key] = float(radii[i])
    if not targets:
        raise DataFormatError(f"{path}: no targets")
    return targets, radius


def _joint_columns(table: _Csv) -> dict[Joint, list[int]]:
    known = {*TRIALS_COLUMNS, "arm"}
    out: dict[Joint, list[int]] = {}
    for name in table.header:
        if name in known:
            continue
        stem, _, axis = name.rpartition("_")
        if axis not in _AXES or not stem:
            raise DataFormatError(
                f"{table.path}: column {_short(name)}: expected <joint>_x/_y/_z or one of "
                f"{', '.join(sorted(known))}"
            )
        try:
            joint = Joint(stem)
        except ValueError:
            raise DataFormatError(
                f"{table.path}: column {_short(name)}: unknown joint {_short(stem)}"
            ) from None
        if joint not in out:
            out[joint] = table.need([f"{stem}_{a}" for a in _AXES])
    if not out:
        raise DataFormatError(
            f"{table.path}: no joint columns (expected e.g. right_hand_x, right_hand_y, right_hand_z)"
        )
    return out


def read_trials(
    folder: str | os.PathLike[str], *, on_nan: Literal["error", "drop"] = "error"
) -> TrialsDataset:
    """Read a trials dataset folder (see the module docstring), validating it.

    ``on_nan="drop"`` drops rows with a NaN joint coordinate (tracking lost) instead of failing; a
    trial left without rows then disappears.
    """
    base = Path(folder)
    if not base.is_dir():
        raise DataFormatError(f"{base}: not a folder (expected a trials dataset with {', '.join(FILES)})")
    meta = _read_meta(base / "meta.json")
    targets, radius = _read_targets(base / "targets.csv")
    path = base / "trials.csv"
    table = _Csv(path)
    lead = table.need(TRIALS_COLUMNS)
    joint_cols = _joint_columns(table)
    if not table.rows:
        raise DataFormatError(f"{path}: no rows")
    target = np.array(table.text(lead[3]))
    unknown = ~np.isin(target, list(targets))
    if np.any(unknown):
        k = int(np.flatnonzero(unknown)[0])
        listed = ", ".join(list(targets)[:8]) + ("..." if len(targets) > 8 else "")
        raise DataFormatError(
            f"{path}: line {table.lines[k]}, column 'target': unknown target id {_short(str(target[k]))} "
            f"(not in targets.csv: {listed})"
        )
    t = table.numbers(lead[2])
    joints = {
        j: np.stack([table.numbers(c, coordinate=True) for c in idx], axis=1) for j, idx in joint_cols.items()
    }
    keep = np.ones(len(table.rows), dtype=bool)
    for j, p in joints.items():
        bad = ~np.all(np.isfinite(p), axis=1)
        if np.any(bad):
            if on_nan == "error":
                raise DataFormatError(
                    f"{path}: line {table.lines[int(np.flatnonzero(bad)[0])]}: joint {j.value!r} has a NaN "
                    f"coordinate (read with on_nan='drop' to skip such rows)"
                )
            keep &= ~bad
    if not np.any(keep):
        raise DataFormatError(f"{path}: every row has a NaN joint")
    lines = np.asarray(table.lines)[keep]
    arm = np.array(table.text(table.header.index("arm")))[keep] if "arm" in table.header else None
    try:
        return TrialsDataset(
            np.array(table.text(lead[0]))[keep],
            np.array(table.text(lead[1]))[keep],
            t[keep],
            target[keep],
            {j: p[keep] for j, p in joints.items()},
            targets,
            meta,
            radius or None,
            arm,
        )
    except RowError as err:
        raise DataFormatError(f"{path}: line {lines[err.row]}: {err.reason}") from err
    except InputError as err:
        raise DataFormatError(f"{path}: {err}") from err
