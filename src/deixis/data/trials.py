"""The "pointing trials" dataset layout: labelled pointing gestures of any source (paper Sec. 6).

A dataset is a folder with three files:

``trials.csv``
    One row per sample: ``subject, trial, t, target``, then ``<joint>_x, <joint>_y, <joint>_z`` for
    every joint recorded (canonical names from :class:`deixis.skeleton.Joint`, e.g. ``right_hand_x``),
    and optionally ``arm`` (``right``/``left``, the pointing arm; default ``meta.json``'s ``arm``).
    Endpoint data has one row per trial; frame data has one row per frame of the gesture's hold phase
    (``t`` in seconds, increasing within a trial). ``subject`` and ``trial`` are free text; a trial is
    identified by the pair. ``target`` names a row of ``targets.csv``.
``targets.csv``
    ``target, x, y, z`` in the same frame and units, and optionally ``radius`` (the target's physical
    size, used to draw it in Figure 5).
``meta.json``
    ``{"format": "deixis.trials", "version": 1, "units": "m", "up": [0, 0, 1], "frame": "...",
    "source": "...", "arm": "right"}``; optionally ``"subjects"``: the subjects the study had (each must
    have trials) and ``"notes"``: free text.

Reading validates and raises :class:`DataFormatError` whose message starts with the file's path and
names the row or column: missing columns, unknown target ids, unknown joints, NaN joint coordinates
(unless ``on_nan="drop"``), a subject listed in ``meta.json`` without trials, time going backwards.
Writing is atomic per file (temporary file in the folder, then ``os.replace``).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.geometry.rays import RaySpec, as_points, unit
from deixis.skeleton.joints import ARMS, Joint, arm_joint
from deixis.skeleton.pose import Pose

__all__ = [
    "FORMAT",
    "TRIALS_COLUMNS",
    "TrialsDataset",
    "TrialsMeta",
    "read_trials",
    "write_trials",
]

FORMAT = "deixis.trials"
#: The leading columns of ``trials.csv``.
TRIALS_COLUMNS = ("subject", "trial", "t", "target")
_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class TrialsMeta:
    """``meta.json``: units (always metres inside deixis), ``up``, frame name, source, arm, notes."""

    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    frame: str = "world"
    source: str = ""
    units: str = "m"
    arm: str = "right"
    subjects: tuple[str, ...] | None = None
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.units != "m":
            raise InputError(f"units must be 'm' (metres), got {self.units!r}")
        if self.arm not in ARMS:
            raise InputError(f"arm must be 'right' or 'left', got {self.arm!r}")
        up = unit(self.up, "up vector")
        if up.shape != (3,):
            raise InputError(f"expected up of shape (3,), got {up.shape}")
        object.__setattr__(self, "up", tuple(float(v) for v in up))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "format": FORMAT,
            "version": 1,
            "units": self.units,
            "up": list(self.up),
            "frame": self.frame,
            "source": self.source,
            "arm": self.arm,
        }
        if self.subjects is not None:
            out["subjects"] = list(self.subjects)
        if self.notes:
            out["notes"] = list(self.notes)
        return out


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class TrialsDataset:
    """Labelled pointing samples: per-row subject, trial, time, target and joint positions.

    Parameters
    ----------
    subject, trial, target : array-like of str, shape (n_rows,)
    t : array-like of shape (n_rows,)
        Seconds (the endpoint's time for endpoint data).
    joints : mapping of Joint to array-like of shape (n_rows, 3)
        Metres, in the dataset's frame.
    targets : mapping of str to array-like of shape (3,)
        Target positions by id.
    radius : mapping of str to float, optional
        Target sizes (metres) by id, where known.
    arm : array-like of str, shape (n_rows,), optional
        Pointing arm per row (default ``meta.arm``).
    meta : TrialsMeta

    Rows of one trial must be contiguous. Construction validates everything and raises
    :class:`InputError` with the row and joint named; :func:`read_trials` turns that into a
    :class:`DataFormatError` naming the file.
    """

    subject: NDArray[np.str_]
    trial: NDArray[np.str_]
    t: NDArray[np.float64]
    target: NDArray[np.str_]
    joints: Mapping[Joint, NDArray[np.float64]]
    targets: Mapping[str, NDArray[np.float64]]
    meta: TrialsMeta = field(default_factory=TrialsMeta)
    radius: Mapping[str, float] | None = None
    arm: NDArray[np.str_] | None = None

    def __post_init__(self) -> None:
        subject = np.asarray(self.subject).astype(str)
        n = subject.shape[0] if subject.ndim == 1 else -1
        if n < 0:
            raise InputError(f"expected subject of shape (n_rows,), got {subject.shape}")
        if n == 0:
            raise InputError("the dataset has no rows")
        trial = np.asarray(self.trial).astype(str)
        target = np.asarray(self.target).astype(str)
        try:
            t = np.asarray(self.t, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise InputError(f"t must be numbers ({err})") from None
        for name, arr in (("trial", trial), ("target", target), ("t", t)):
            if arr.shape != (n,):
                raise InputError(f"expected {name} of shape ({n},), got {arr.shape}")
        for name, arr in (("subject", subject), ("trial", trial), ("target", target)):
            blank = np.char.strip(arr.astype(str)) == ""
            if np.any(blank):
                raise InputError(f"row {int(np.flatnonzero(blank)[0])}: empty {name}")
        if not np.all(np.isfinite(t)):
            raise InputError(f"row {int(np.flatnonzero(~np.isfinite(t))[0])}: t is not a finite number")
        tgts: dict[str, NDArray[np.float64]] = {}
        for key, value in self.targets.items():
            p = as_points(value, f"target {key!r}")
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise InputError(f"target {key!r}: expected 3 finite coordinates, got {value!r}")
            tgts[str(key)] = _readonly(p)
        if not tgts:
            raise InputError("the dataset has no targets")
        unknown = ~np.isin(target, list(tgts))
        if np.any(unknown):
            row = int(np.flatnonzero(unknown)[0])
            raise InputError(
                f"row {row}: unknown target id {str(target[row])!r} (targets: {', '.join(sorted(tgts)[:10])}"
                f"{'...' if len(tgts) > 10 else ''})"
            )
        joints: dict[Joint, NDArray[np.float64]] = {}
        for key, value in self.joints.items():
            joint = key if isinstance(key, Joint) else Joint(str(key))
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (n, 3):
                raise InputError(f"joint {joint.value!r}: expected shape ({n}, 3), got {arr.shape}")
            bad = ~np.all(np.isfinite(arr), axis=1)
            if np.any(bad):
                raise InputError(
                    f"row {int(np.flatnonzero(bad)[0])}: joint {joint.value!r} is NaN or infinite"
                )
            joints[joint] = _readonly(arr)
        if not joints:
            raise InputError("the dataset has no joint columns")
        if self.arm is None:
            arm = np.full(n, self.meta.arm)
        else:
            arm = np.asarray(self.arm).astype(str)
            if arm.shape != (n,):
                raise InputError(f"expected arm of shape ({n},), got {arm.shape}")
            bad_arm = ~np.isin(arm, ARMS)
            if np.any(bad_arm):
                row = int(np.flatnonzero(bad_arm)[0])
                raise InputError(f"row {row}: arm must be 'right' or 'left', got {str(arm[row])!r}")
        # Trials must be contiguous, time increasing within each.
        tkey = np.char.add(np.char.add(subject, "\x1f"), trial)
        change = np.concatenate([[True], tkey[1:] != tkey[:-1]])
        starts = np.flatnonzero(change)
        if len(set(tkey[starts].tolist())) != starts.size:
            seen: set[str] = set()
            for s in starts:
                if tkey[s] in seen:
                    sub, tri = str(tkey[s]).split("\x1f")
                    raise InputError(
                        f"row {int(s)}: rows of subject {sub!r} trial {tri!r} are not contiguous"
                    )
                seen.add(str(tkey[s]))
        same = ~change[1:]
        back = same & (np.diff(t) <= 0)
        if np.any(back):
            row = int(np.flatnonzero(back)[0]) + 1
            raise InputError(f"row {row}: t does not increase within trial {str(trial[row])!r}")
        mixed = same & (target[1:] != target[:-1])
        if np.any(mixed):
            row = int(np.flatnonzero(mixed)[0]) + 1
            raise InputError(f"row {row}: trial {str(trial[row])!r} changes target within the trial")
        if self.meta.subjects is not None:
            have = set(subject.tolist())
            missing = [s for s in self.meta.subjects if s not in have]
            if missing:
                raise InputError(f"subject {missing[0]!r} has no trials")
            extra = sorted(have - set(self.meta.subjects))
            if extra:
                raise InputError(f"subject {extra[0]!r} has trials but is not listed in meta subjects")
        radius = None
        if self.radius is not None:
            radius = {}
            for k, r in self.radius.items():
                if str(k) not in tgts:
                    raise InputError(f"radius given for unknown target {k!r}")
                if not (np.isfinite(r) and r > 0):
                    raise InputError(f"target {k!r}: radius must be a positive number, got {r!r}")
                radius[str(k)] = float(r)
        object.__setattr__(self, "subject", _readonly(subject))
        object.__setattr__(self, "trial", _readonly(trial))
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "target", _readonly(target))
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "targets", tgts)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "arm", _readonly(arm))

    # -- shape -----------------------------------------------------------------------------------
    @property
    def n_rows(self) -> int:
        return int(self.subject.shape[0])

    @property
    def arms(self) -> NDArray[np.str_]:
        """The pointing arm of every row, shape ``(n_rows,)``."""
        assert self.arm is not None  # filled in by __post_init__
        return self.arm

    @property
    def up(self) -> NDArray[np.float64]:
        return np.asarray(self.meta.up, dtype=np.float64)

    @property
    def subjects(self) -> list[str]:
        """Subject ids in order of first appearance."""
        _, first = np.unique(self.subject, return_index=True)
        return [str(self.subject[i]) for i in np.sort(first)]

    @property
    def target_ids(self) -> list[str]:
        """Target ids in ``targets.csv`` order."""
        return list(self.targets)

    @property
    def target_points(self) -> NDArray[np.float64]:
        """Target positions ``(n_targets, 3)`` in :attr:`target_ids` order."""
        return np.stack([self.targets[k] for k in self.targets])

    def target_index(self) -> NDArray[np.int64]:
        """Per row, the index of its target in :attr:`target_ids`, shape ``(n_rows,)``."""
        lookup = {k: i for i, k in enumerate(self.targets)}
        return np.array([lookup[str(t)] for t in self.target], dtype=np.int64)

    def target_positions(self) -> NDArray[np.float64]:
        """Per row, its target's position ``(n_rows, 3)``."""
        return self.target_points[self.target_index()]

    def trial_starts(self) -> NDArray[np.int64]:
        """First row of every trial, shape ``(n_trials,)``."""
        key = np.char.add(np.char.add(self.subject, "\x1f"), self.trial)
        return np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]])).astype(np.int64)

    @property
    def n_trials(self) -> int:
        return int(self.trial_starts().size)

    @property
    def is_endpoints(self) -> bool:
        """One row per trial."""
        return self.n_trials == self.n_rows

    # -- joints and rays ---------------------------------------------------------------------------
    def joint(self, name: str | Joint, arm: str | None = None) -> NDArray[np.float64]:
        """Positions ``(n_rows, 3)`` of joint ``name`` (``hand`` = the row's pointing arm's hand).

        With ``arm=None`` an unsided name resolves per row by the ``arm`` column.
        """
        if isinstance(name, Joint):
            joints = {name}
        elif arm is not None:
            joints = {arm_joint(name, arm)}
        else:
            joints = {arm_joint(name, a) for a in set(self.arms.tolist())}
        missing = [j.value for j in joints if j not in self.joints]
        if missing:
            raise InputError(
                f"joint {missing[0]!r} is not in the dataset "
                f"(have: {', '.join(j.value for j in self.joints)})"
            )
        if len(joints) == 1:
            return self.joints[next(iter(joints))]
        out = np.empty((self.n_rows, 3))
        for a in set(self.arms.tolist()):
            rows = self.arms == a
            out[rows] = self.joints[arm_joint(str(name), a)][rows]
        return out

    def has_ray(self, spec: str | RaySpec) -> bool:
        """Whether both joints of ray ``spec`` are recorded for every row's arm."""
        rs = RaySpec.parse(spec)
        try:
            self.joint(rs.from_joint)
            self.joint(rs.to_joint)
        except InputError:
            return False
        return True

    def ray_arrays(
        self, spec: str | RaySpec
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Rays of every row: ``(origins (n_rows, 3), unit directions (n_rows, 3), valid (n_rows,))``.

        ``valid`` is False where the two joints coincide (direction then NaN).
        """
        rs = RaySpec.parse(spec)
        start = self.joint(rs.from_joint)
        origin = self.joint(rs.to_joint)
        d = origin - start
        norm = np.linalg.norm(d, axis=1)
        valid = norm >= 1e-3
        with np.errstate(invalid="ignore", divide="ignore"):
            direction = np.where(valid[:, None], d / np.where(valid, norm, 1.0)[:, None], np.nan)
        return origin, direction, valid

    def pose(self, row: int) -> Pose:
        """The :class:`Pose` of one row."""
        if not 0 <= row < self.n_rows:
            raise InputError(f"row {row} out of range (0..{self.n_rows - 1})")
        return Pose({j: p[row] for j, p in self.joints.items()}, up=self.up)

    # -- selections ---------------------------------------------------------------------------------
    def select(self, rows: ArrayLike) -> TrialsDataset:
        """The rows ``rows`` (a boolean mask or indices), keeping every target."""
        idx = np.asarray(rows)
        if idx.dtype == bool:
            if idx.shape != (self.n_rows,):
                raise InputError(f"expected a mask of shape ({self.n_rows},), got {idx.shape}")
            idx = np.flatnonzero(idx)
        if idx.size == 0:
            raise InputError("the selection has no rows")
        subjects = None
        if self.meta.subjects is not None:
            chosen = set(self.subject[idx].tolist())
            subjects = tuple(s for s in self.meta.subjects if s in chosen)
        meta = TrialsMeta(
            up=self.meta.up,
            frame=self.meta.frame,
            source=self.meta.source,
            units=self.meta.units,
            arm=self.meta.arm,
            subjects=subjects,
            notes=self.meta.notes,
        )
        return TrialsDataset(
            self.subject[idx],
            self.trial[idx],
            self.t[idx],
            self.target[idx],
            {j: p[idx] for j, p in self.joints.items()},
            self.targets,
            meta,
            self.radius,
            self.arms[idx],
        )

    def endpoints(self, how: Literal["mean", "last", "median"] = "mean") -> TrialsDataset:
        """One row per trial: the ``mean`` (or ``median``) posture of its rows, or its ``last`` row.

        Averaging the hold frames of a gesture is what a recogniser that waits for a steady arm
        (paper Sec. 3.2) would report; ``t`` becomes the trial's last time.
        """
        if how not in ("mean", "last", "median"):
            raise InputError(f"unknown aggregation {how!r}; expected 'mean', 'median' or 'last'")
        if self.is_endpoints:
            return self
        starts = self.trial_starts()
        ends = np.concatenate([starts[1:], [self.n_rows]]) - 1
        if how == "last":
            return self.select(ends)
        joints = {}
        for j, p in self.joints.items():
            if how == "mean":
                joints[j] = np.add.reduceat(p, starts, axis=0) / (ends - starts + 1)[:, None]
            else:
                joints[j] = np.stack(
                    [np.median(p[a : b + 1], axis=0) for a, b in zip(starts, ends, strict=True)]
                )
        return TrialsDataset(
            self.subject[starts],
            self.trial[starts],
            self.t[ends],
            self.target[starts],
            joints,
            self.targets,
            self.meta,
            self.radius,
            self.arms[starts],
        )


# -- files ---------------------------------------------------------------------------------------------
def _atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        Path(tmp).chmod(0o644)  # mkstemp makes 0600 files; datasets are meant to be shared
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _fmt(x: float) -> str:
    if not np.isfinite(x):
        return "nan"
    text = f"{float(x) + 0.0:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def write_trials(dataset: TrialsDataset, folder: str | os.PathLike[str]) -> Path:
    """Write ``dataset`` as ``trials.csv``, ``targets.csv`` and ``meta.json`` in ``folder``.

    Each file is written atomically; returns the folder's path.
    """
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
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
    tbuf = io.StringIO()
    twriter = csv.writer(tbuf, lineterminator="\n")
    with_radius = dataset.radius is not None and len(dataset.radius) > 0
    twriter.writerow(["target", "x", "y", "z", *(["radius"] if with_radius else [])])
    for key, p in dataset.targets.items():
        extra = []
        if with_radius:
            assert dataset.radius is not None
            r = dataset.radius.get(key)
            extra = [_fmt(r) if r is not None else ""]
        twriter.writerow([key, *(_fmt(float(v)) for v in p), *extra])
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write_text(out / "targets.csv", tbuf.getvalue())
    _atomic_write_text(out / "trials.csv", buf.getvalue())
    _atomic_write_text(out / "meta.json", json.dumps(dataset.meta.to_dict(), indent=2) + "\n")
    return out


def _read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise DataFormatError(
            f"{path}: no such file (a trials dataset needs trials.csv, targets.csv, meta.json)"
        ) from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise DataFormatError(f"{path}: cannot read CSV ({err})") from err
    if not rows:
        raise DataFormatError(f"{path}: empty file")
    return [h.strip() for h in rows[0]], [r for r in rows[1:] if any(c.strip() for c in r)]


def _need(header: Sequence[str], names: Sequence[str], path: Path) -> list[int]:
    missing = [c for c in names if c not in header]
    if missing:
        raise DataFormatError(
            f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}"
        )
    return [list(header).index(c) for c in names]


def _numbers(values: list[str], path: Path, row: int, columns: Sequence[str]) -> list[float]:
    out = []
    for v, c in zip(values, columns, strict=True):
        try:
            out.append(float(v))
        except ValueError:
            raise DataFormatError(f"{path}: row {row}, column {c!r}: not a number: {v!r}") from None
    return out


def _read_meta(path: Path) -> TrialsMeta:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFormatError(
            f"{path}: no such file (a trials dataset needs trials.csv, targets.csv, meta.json)"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataFormatError(f"{path}: not readable JSON ({err})") from err
    if not isinstance(data, dict):
        raise DataFormatError(f"{path}: expected a JSON object")
    if data.get("format", FORMAT) != FORMAT:
        raise DataFormatError(f'{path}: not a trials dataset (expected "format": "{FORMAT}")')
    try:
        subjects = data.get("subjects")
        return TrialsMeta(
            up=tuple(float(v) for v in data.get("up", (0.0, 0.0, 1.0))),  # type: ignore[arg-type]
            frame=str(data.get("frame", "world")),
            source=str(data.get("source", "")),
            units=str(data.get("units", "m")),
            arm=str(data.get("arm", "right")),
            subjects=tuple(str(s) for s in subjects) if subjects is not None else None,
            notes=tuple(str(s) for s in data.get("notes", ())),
        )
    except (TypeError, ValueError) as err:
        raise DataFormatError(f"{path}: {err}") from err


def read_trials(
    folder: str | os.PathLike[str], *, on_nan: Literal["error", "drop"] = "error"
) -> TrialsDataset:
    """Read a trials dataset folder (see the module docstring), validating it.

    ``on_nan="drop"`` drops rows with a NaN joint coordinate (tracking lost) instead of failing; a
    trial left without rows then disappears.
    """
    base = Path(folder)
    if not base.is_dir():
        raise DataFormatError(
            f"{base}: not a folder (expected a trials dataset with trials.csv, targets.csv, meta.json)"
        )
    meta = _read_meta(base / "meta.json")
    tpath = base / "targets.csv"
    theader, trows = _read_rows(tpath)
    tc = _need(theader, ["target", "x", "y", "z"], tpath)
    rc = theader.index("radius") if "radius" in theader else None
    targets: dict[str, NDArray[np.float64]] = {}
    radius: dict[str, float] = {}
    for i, r in enumerate(trows, start=2):
        if len(r) < len(theader):
            raise DataFormatError(f"{tpath}: row {i}: expected {len(theader)} fields, got {len(r)}")
        key = r[tc[0]].strip()
        if not key:
            raise DataFormatError(f"{tpath}: row {i}: empty target id")
        if key in targets:
            raise DataFormatError(f"{tpath}: row {i}: target id {key!r} appears twice")
        xyz = _numbers([r[c] for c in tc[1:]], tpath, i, ["x", "y", "z"])
        if not np.all(np.isfinite(xyz)):
            raise DataFormatError(f"{tpath}: row {i}: target {key!r} has a NaN coordinate")
        targets[key] = np.asarray(xyz)
        if rc is not None and r[rc].strip():
            (rad,) = _numbers([r[rc]], tpath, i, ["radius"])
            if not (np.isfinite(rad) and rad > 0):
                raise DataFormatError(f"{tpath}: row {i}, column 'radius': must be positive, got {r[rc]!r}")
            radius[key] = rad
    if not targets:
        raise DataFormatError(f"{tpath}: no targets")

    path = base / "trials.csv"
    header, rows = _read_rows(path)
    lead = _need(header, TRIALS_COLUMNS, path)
    arm_col = header.index("arm") if "arm" in header else None
    joint_cols: dict[Joint, list[int]] = {}
    known = {*TRIALS_COLUMNS, "arm"}
    for name in header:
        if name in known:
            continue
        stem, _, axis = name.rpartition("_")
        if axis not in _AXES or not stem:
            raise DataFormatError(
                f"{path}: column {name!r}: expected <joint>_x/_y/_z or one of {', '.join(known)}"
            )
        try:
            joint = Joint(stem)
        except ValueError:
            raise DataFormatError(f"{path}: column {name!r}: unknown joint {stem!r}") from None
        if joint in joint_cols:
            continue
        joint_cols[joint] = _need(header, [f"{stem}_{a}" for a in _AXES], path)
    if not joint_cols:
        raise DataFormatError(
            f"{path}: no joint columns (expected e.g. right_hand_x, right_hand_y, right_hand_z)"
        )
    if not rows:
        raise DataFormatError(f"{path}: no rows")
    n = len(rows)
    width = len(header)
    for i, r in enumerate(rows, start=2):
        if len(r) != width:
            raise DataFormatError(f"{path}: row {i}: expected {width} fields, got {len(r)}")
    cols = list(zip(*rows, strict=True))
    subject = np.array([s.strip() for s in cols[lead[0]]])
    trial = np.array([s.strip() for s in cols[lead[1]]])
    target = np.array([s.strip() for s in cols[lead[3]]])
    unknown = ~np.isin(target, list(targets))
    if np.any(unknown):
        row = int(np.flatnonzero(unknown)[0])
        raise DataFormatError(
            f"{path}: row {row + 2}, column 'target': unknown target id {str(target[row])!r} "
            f"(not in {tpath.name}: {', '.join(list(targets)[:8])}{'...' if len(targets) > 8 else ''})"
        )

    def numeric(ci: int, cname: str) -> NDArray[np.float64]:
        try:
            return np.asarray(cols[ci], dtype=np.float64)
        except ValueError:
            for k, v in enumerate(cols[ci]):
                try:
                    float(v)
                except ValueError:
                    raise DataFormatError(
                        f"{path}: row {k + 2}, column {cname!r}: not a number: {v!r}"
                    ) from None
            raise

    t = numeric(lead[2], "t")
    joints = {j: np.stack([numeric(c, header[c]) for c in idx], axis=1) for j, idx in joint_cols.items()}
    keep = np.ones(n, dtype=bool)
    for j, p in joints.items():
        bad = ~np.all(np.isfinite(p), axis=1)
        if np.any(bad):
            if on_nan == "error":
                row = int(np.flatnonzero(bad)[0])
                raise DataFormatError(
                    f"{path}: row {row + 2}: joint {j.value!r} has a NaN or infinite coordinate "
                    f"(read with on_nan='drop' to skip such rows)"
                )
            keep &= ~bad
    arm = np.array([s.strip() for s in cols[arm_col]]) if arm_col is not None else None
    if not np.all(keep):
        if not np.any(keep):
            raise DataFormatError(f"{path}: every row has a NaN joint")
        subject, trial, target, t = subject[keep], trial[keep], target[keep], t[keep]
        joints = {j: p[keep] for j, p in joints.items()}
        arm = arm[keep] if arm is not None else None
    try:
        return TrialsDataset(subject, trial, t, target, joints, targets, meta, radius or None, arm)
    except InputError as err:
        text = str(err)
        if text.startswith("row "):
            num, _, rest = text[4:].partition(":")
            if num.isdigit() and np.all(keep):
                text = f"row {int(num) + 2}:{rest}"
        raise DataFormatError(f"{path}: {text}") from err
