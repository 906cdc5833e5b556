"""Labelled pointing samples in memory: :class:`TrialsDataset` and its :class:`TrialsMeta` (paper Sec. 6).

The files they are read from and written to (``trials.csv``, ``targets.csv``, ``meta.json``) are
:mod:`deixis.data.trials`'s. Construction validates every rule of the layout, each in one small check
below, and raises :class:`RowError` (an :class:`~deixis.errors.InputError`) naming the row (0-based)
when a row breaks one, :class:`~deixis.errors.InputError` otherwise; :func:`deixis.data.trials.read_trials`
turns either into a :class:`~deixis.errors.DataFormatError` naming the file and its line.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import MAX_COORDINATE, RaySpec, as_points, unit
from deixis.skeleton.joints import ARMS, Joint, arm_joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.stream import MAX_TIME

__all__ = ["FORMAT", "RowError", "TrialsDataset", "TrialsMeta"]

FORMAT = "deixis.trials"


class RowError(InputError):
    """A rule broken by one row: ``row`` is its 0-based index, ``reason`` the rest of the message."""

    def __init__(self, row: int, reason: str) -> None:
        super().__init__(f"row {row}: {reason}")
        self.row = row
        self.reason = reason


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
        """The content of ``meta.json``."""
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


# -- the checks, one rule each ---------------------------------------------------------------------------
def _labels(values: ArrayLike, name: str, n: int | None = None) -> NDArray[np.str_]:
    """Per-row text of shape ``(n,)``, none of it blank."""
    arr = np.asarray(values).astype(str)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        raise InputError(f"expected {name} of shape ({'n_rows' if n is None else n},), got {arr.shape}")
    blank = np.char.strip(arr) == ""
    if np.any(blank):
        raise RowError(int(np.flatnonzero(blank)[0]), f"empty {name}")
    return arr


def _times(values: ArrayLike, n: int) -> NDArray[np.float64]:
    """Per-row seconds of shape ``(n,)``, finite and within ``MAX_TIME``."""
    try:
        t = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"t must be numbers ({err})") from None
    if t.shape != (n,):
        raise InputError(f"expected t of shape ({n},), got {t.shape}")
    bad = ~np.isfinite(t) | (np.abs(np.nan_to_num(t)) > MAX_TIME)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise RowError(row, f"t is not a finite number of seconds within ±{MAX_TIME:g}: {float(t[row])!r}")
    return t


def _position(value: ArrayLike, what: str) -> NDArray[np.float64]:
    p = as_points(value, what)
    if p.shape != (3,) or not np.all(np.isfinite(p)) or np.any(np.abs(p) > MAX_COORDINATE):
        raise InputError(f"{what}: expected 3 finite coordinates within ±{MAX_COORDINATE:g} m, got {value!r}")
    return p


def _target_points(targets: Mapping[str, ArrayLike]) -> dict[str, NDArray[np.float64]]:
    """Target id -> position (3,), at least one."""
    out = {str(key): _readonly(_position(value, f"target {key!r}")) for key, value in targets.items()}
    if not out:
        raise InputError("the dataset has no targets")
    return out


def _check_known_targets(target: NDArray[np.str_], targets: Mapping[str, Any]) -> None:
    """Every row's target is one of ``targets``."""
    unknown = ~np.isin(target, list(targets))
    if np.any(unknown):
        row = int(np.flatnonzero(unknown)[0])
        listed = ", ".join(sorted(targets)[:10]) + ("..." if len(targets) > 10 else "")
        raise RowError(row, f"unknown target id {str(target[row])!r} (targets: {listed})")


def _joint_arrays(joints: Mapping[Any, ArrayLike], n: int) -> dict[Joint, NDArray[np.float64]]:
    """Joint -> positions ``(n, 3)``, finite and within ``MAX_COORDINATE``; at least one joint."""
    out: dict[Joint, NDArray[np.float64]] = {}
    for key, value in joints.items():
        joint = key if isinstance(key, Joint) else Joint(str(key))
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (n, 3):
            raise InputError(f"joint {joint.value!r}: expected shape ({n}, 3), got {arr.shape}")
        bad = ~np.all(np.isfinite(arr), axis=1)
        if np.any(bad):
            raise RowError(int(np.flatnonzero(bad)[0]), f"joint {joint.value!r} is NaN or infinite")
        far = np.any(np.abs(arr) > MAX_COORDINATE, axis=1)
        if np.any(far):
            raise RowError(
                int(np.flatnonzero(far)[0]), f"joint {joint.value!r} is beyond ±{MAX_COORDINATE:g} m"
            )
        out[joint] = _readonly(arr)
    if not out:
        raise InputError("the dataset has no joint columns")
    return out


def _arms(arm: ArrayLike | None, default: str, n: int) -> NDArray[np.str_]:
    """The pointing arm per row: ``right`` or ``left`` (``default`` when not given)."""
    if arm is None:
        return np.full(n, default)
    arr = np.asarray(arm).astype(str)
    if arr.shape != (n,):
        raise InputError(f"expected arm of shape ({n},), got {arr.shape}")
    bad = ~np.isin(arr, ARMS)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise RowError(row, f"arm must be 'right' or 'left', got {str(arr[row])!r}")
    return arr


def _trial_keys(subject: NDArray[np.str_], trial: NDArray[np.str_]) -> NDArray[np.str_]:
    return np.char.add(np.char.add(subject, "\x1f"), trial)


def _trial_changes(subject: NDArray[np.str_], trial: NDArray[np.str_]) -> NDArray[np.bool_]:
    """Per row, whether it starts a trial (its subject or trial differs from the row before)."""
    key = _trial_keys(subject, trial)
    return np.concatenate([[True], key[1:] != key[:-1]])


def _check_contiguous(subject: NDArray[np.str_], trial: NDArray[np.str_]) -> None:
    """The rows of one trial (subject and trial id) are contiguous."""
    key = _trial_keys(subject, trial)
    starts = np.flatnonzero(_trial_changes(subject, trial))
    seen: set[str] = set()
    for s in starts.tolist():
        if str(key[s]) in seen:
            raise RowError(
                s, f"rows of subject {str(subject[s])!r} trial {str(trial[s])!r} are not contiguous"
            )
        seen.add(str(key[s]))


def _check_time_increases(t: NDArray[np.float64], trial: NDArray[np.str_], same: NDArray[np.bool_]) -> None:
    """Within a trial, ``t`` increases strictly (``same[i]``: row ``i + 1`` continues row ``i``'s trial)."""
    back = same & (np.diff(t) <= 0)
    if np.any(back):
        row = int(np.flatnonzero(back)[0]) + 1
        raise RowError(row, f"t does not increase within trial {str(trial[row])!r}")


def _check_one_target(target: NDArray[np.str_], trial: NDArray[np.str_], same: NDArray[np.bool_]) -> None:
    """A trial points at one target."""
    mixed = same & (target[1:] != target[:-1])
    if np.any(mixed):
        row = int(np.flatnonzero(mixed)[0]) + 1
        raise RowError(row, f"trial {str(trial[row])!r} changes target within the trial")


def _check_subjects(subject: NDArray[np.str_], listed: Sequence[str] | None) -> None:
    """With ``meta.subjects``: every listed subject has trials, and no other subject has."""
    if listed is None:
        return
    have = set(subject.tolist())
    missing = [s for s in listed if s not in have]
    if missing:
        raise InputError(f"subject {missing[0]!r} has no trials")
    extra = sorted(have - set(listed))
    if extra:
        raise InputError(f"subject {extra[0]!r} has trials but is not listed in meta subjects")


def _radii(radius: Mapping[str, float] | None, targets: Mapping[str, Any]) -> dict[str, float] | None:
    """Target id -> a positive, finite radius, for known targets only."""
    if radius is None:
        return None
    out = {}
    for k, r in radius.items():
        if str(k) not in targets:
            raise InputError(f"radius given for unknown target {k!r}")
        if (
            isinstance(r, bool)
            or not isinstance(r, int | float | np.number)
            or not (np.isfinite(r) and r > 0)
        ):
            raise InputError(f"target {k!r}: radius must be a positive number, got {r!r}")
        out[str(k)] = float(r)
    return out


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

    Rows of one trial must be contiguous, with ``t`` increasing and one target. Construction checks
    every rule and raises :class:`RowError` (an :class:`InputError`) naming the row and joint;
    :func:`~deixis.data.trials.read_trials` turns that into a :class:`DataFormatError` naming the file.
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
        subject = _labels(self.subject, "subject")
        n = subject.shape[0]
        if n == 0:
            raise InputError("the dataset has no rows")
        trial = _labels(self.trial, "trial", n)
        target = _labels(self.target, "target", n)
        t = _times(self.t, n)
        targets = _target_points(self.targets)
        _check_known_targets(target, targets)
        joints = _joint_arrays(self.joints, n)
        arm = _arms(self.arm, self.meta.arm, n)
        _check_contiguous(subject, trial)
        same = ~_trial_changes(subject, trial)[1:]
        _check_time_increases(t, trial, same)
        _check_one_target(target, trial, same)
        _check_subjects(subject, self.meta.subjects)
        radius = _radii(self.radius, targets)
        object.__setattr__(self, "subject", _readonly(subject))
        object.__setattr__(self, "trial", _readonly(trial))
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "target", _readonly(target))
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "arm", _readonly(arm))

    # -- shape -----------------------------------------------------------------------------------
    @property
    def n_rows(self) -> int:
        """The number of rows (samples; a trial has one or more)."""
        return int(self.subject.shape[0])

    @property
    def arms(self) -> NDArray[np.str_]:
        """The pointing arm of every row, shape ``(n_rows,)``."""
        assert self.arm is not None  # filled in by __post_init__
        return self.arm

    @property
    def up(self) -> NDArray[np.float64]:
        """The up direction ``(3,)`` of the dataset's frame, from ``meta.json``."""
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
        return np.flatnonzero(_trial_changes(self.subject, self.trial)).astype(np.int64)

    @property
    def n_trials(self) -> int:
        """The number of trials (see :meth:`trial_starts`)."""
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
