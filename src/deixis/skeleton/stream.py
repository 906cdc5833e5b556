"""Skeleton streams: timestamped frames of several people's 3D joints, as one array per person.

A :class:`SkeletonStream` is what every reader in :mod:`deixis.skeleton.readers` returns and what the
gesture recogniser (:mod:`deixis.gesture`) consumes. Bulk data stays shaped: each person is a
:class:`Track` whose ``positions`` have shape ``(n_frames, n_joints, 3)`` (metres, in the stream's
sensor frame) with NaN where a joint was not tracked, and ``confidence`` of shape
``(n_frames, n_joints)`` in ``[0, 1]`` (0 where missing). A frame of the stream is one instant; a person
absent from a frame simply has no sample at that time (people leave and come back). Times are seconds
(float64; absolute stamps such as ROS times keep sub-microsecond resolution), at most :data:`MAX_TIME`
in absolute value.

The sensor frame is named (``frame``, e.g. ``openni_depth_frame``) and its up direction is known (``up``,
see :mod:`deixis.geometry` for the conventions), so poses taken from the stream carry it along.

Build streams with :class:`StreamBuilder` (row by row, as readers do) or :meth:`SkeletonStream.from_tracks`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import unit
from deixis.skeleton.joints import Joint, parse_joint
from deixis.skeleton.pose import Pose

__all__ = ["MAX_TIME", "Frame", "SkeletonStream", "StreamBuilder", "Track"]

_DEFAULT_UP = (0.0, 0.0, 1.0)
#: Times larger than this (seconds, in absolute value: about 317 years) are refused. Unix time is
#: 1.7e9 s; a larger stamp is milliseconds or nanoseconds written as seconds, or garbage, and time
#: differences of such numbers would overflow.
MAX_TIME = 1e10
_MAX_TIME_TEXT = f"±{MAX_TIME:.0e} s".replace("e+", "e")


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Track:
    """One person's joints over time.

    Parameters
    ----------
    person : str
        The person's id (a tracker's user or body id, as text).
    time : array-like of shape (n_frames,)
        Seconds, strictly increasing.
    joints : sequence of Joint
        The joints, in the order of ``positions``' second axis (no repeats).
    positions : array-like of shape (n_frames, n_joints, 3)
        Metres, NaN where the joint was not tracked in that frame.
    confidence : array-like of shape (n_frames, n_joints), optional
        In ``[0, 1]``; defaults to 1 where a position is present. Forced to 0 where it is missing.
    """

    person: str
    time: NDArray[np.float64]
    joints: tuple[Joint, ...]
    positions: NDArray[np.float64]
    confidence: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        person = str(self.person)
        t = np.asarray(self.time, dtype=np.float64).reshape(-1)
        joints = tuple(j if isinstance(j, Joint) else parse_joint(str(j)) for j in self.joints)
        if len(set(joints)) != len(joints):
            raise InputError(f"person {person!r}: a joint appears twice in {[j.value for j in joints]}")
        pos = np.asarray(self.positions, dtype=np.float64)
        if pos.shape != (t.shape[0], len(joints), 3):
            raise InputError(
                f"person {person!r}: expected positions of shape (n_frames={t.shape[0]}, "
                f"n_joints={len(joints)}, 3), got {pos.shape}"
            )
        if not np.all(np.isfinite(t)):
            raise InputError(f"person {person!r}: times must be finite numbers")
        if np.any(np.abs(t) > MAX_TIME):
            i = int(np.flatnonzero(np.abs(t) > MAX_TIME)[0])
            raise InputError(
                f"person {person!r}: frame {i} is at {float(t[i])!r} s, beyond the {_MAX_TIME_TEXT} a time "
                "may be"
            )
        if t.shape[0] > 1 and np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise InputError(
                f"person {person!r}: time must increase strictly, but frame {i} is at {float(t[i])!r} s "
                f"after {float(t[i - 1])!r} s"
            )
        pos = np.where(np.isfinite(pos).all(axis=-1, keepdims=True), pos, np.nan)
        present = ~np.isnan(pos[..., 0])
        conf_in = np.asarray(self.confidence, dtype=np.float64)
        if conf_in.size == 0 and conf_in.shape != present.shape:
            conf = present.astype(np.float64)
        else:
            if conf_in.shape != present.shape:
                raise InputError(
                    f"person {person!r}: expected confidence of shape {present.shape}, got {conf_in.shape}"
                )
            conf = np.where(np.isfinite(conf_in), conf_in, 0.0)
            if np.any((conf < 0) | (conf > 1)):
                raise InputError(f"person {person!r}: confidence must lie in [0, 1]")
            conf = np.where(present, conf, 0.0)
        object.__setattr__(self, "person", person)
        object.__setattr__(self, "time", _frozen(t))
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "positions", _frozen(pos))
        object.__setattr__(self, "confidence", _frozen(conf))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def index(self, joint: Joint | str) -> int:
        """Column of ``joint`` in ``positions``; raises :class:`InputError` if this track lacks it."""
        j = joint if isinstance(joint, Joint) else parse_joint(str(joint))
        try:
            return self.joints.index(j)
        except ValueError:
            raise InputError(
                f"person {self.person!r} has no joint {j.value!r} "
                f"(have: {', '.join(x.value for x in self.joints)})"
            ) from None

    def joint(self, joint: Joint | str, min_confidence: float = 0.0) -> NDArray[np.float64]:
        """Positions ``(n_frames, 3)`` of one joint; NaN where missing or below ``min_confidence``."""
        k = self.index(joint)
        p = self.positions[:, k, :].copy()
        if min_confidence > 0:
            p[self.confidence[:, k] < min_confidence] = np.nan
        return p

    def pose(self, i: int, *, up: ArrayLike = _DEFAULT_UP, min_confidence: float = 0.0) -> Pose:
        """Frame ``i`` as a :class:`Pose` (joints missing or below ``min_confidence`` left out)."""
        ok = ~np.isnan(self.positions[i, :, 0]) & (self.confidence[i] >= min_confidence)
        return Pose(
            {self.joints[k]: self.positions[i, k] for k in np.flatnonzero(ok)},
            up=np.asarray(up, dtype=np.float64),
        )

    def between(self, start: float | None, stop: float | None) -> Track:
        """The frames with ``start <= t < stop`` (either bound may be None)."""
        lo = 0 if start is None else int(np.searchsorted(self.time, start, side="left"))
        hi = len(self) if stop is None else int(np.searchsorted(self.time, stop, side="left"))
        return Track(
            self.person, self.time[lo:hi], self.joints, self.positions[lo:hi], self.confidence[lo:hi]
        )

    def take(self, index: ArrayLike) -> Track:
        """The frames at ``index`` (a boolean mask or integer indices, kept in time order)."""
        idx = np.asarray(index)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        idx = np.unique(idx.astype(np.int64))
        return Track(self.person, self.time[idx], self.joints, self.positions[idx], self.confidence[idx])


@dataclass(frozen=True)
class Frame:
    """One instant of a stream: ``time`` (s) and the :class:`Pose` of every person present."""

    time: float
    people: Mapping[str, Pose]


@dataclass(frozen=True)
class SkeletonStream:
    """Skeletons of several people over time, in one sensor frame.

    Parameters
    ----------
    tracks : sequence of Track
        One per person (ids unique).
    frame : str
        Name of the sensor frame the positions are in (e.g. ``openni_depth_frame``, ``depth_camera``).
    up : array-like of shape (3,)
        That frame's up direction (see :mod:`deixis.geometry`).
    source : str
        Where the stream came from (a file path), used in error messages.
    sensor_z : array-like of shape (3,)
        The sensor's optical axis in ``frame`` (only the paper's literal hand frame uses it).
    """

    tracks: tuple[Track, ...]
    frame: str = "world"
    up: NDArray[np.float64] = field(default_factory=lambda: np.array(_DEFAULT_UP))
    source: str = "stream"
    sensor_z: NDArray[np.float64] = field(default_factory=lambda: np.array((0.0, 0.0, 1.0)))

    def __post_init__(self) -> None:
        tracks = tuple(self.tracks)
        ids = Counter(t.person for t in tracks)
        if len(ids) != len(tracks):
            dup = next(i for i, count in ids.items() if count > 1)
            raise InputError(f"{self.source}: person {dup!r} has two tracks")
        up = unit(self.up, "up vector")
        if up.shape != (3,):
            raise InputError(f"{self.source}: expected up of shape (3,), got {up.shape}")
        object.__setattr__(self, "tracks", tracks)
        object.__setattr__(self, "up", _frozen(up))
        object.__setattr__(self, "sensor_z", _frozen(unit(self.sensor_z, "sensor z axis")))

    @classmethod
    def from_tracks(
        cls,
        tracks: Sequence[Track] | Mapping[str, Track],
        *,
        frame: str = "world",
        up: ArrayLike = _DEFAULT_UP,
        source: str = "stream",
    ) -> SkeletonStream:
        """A stream from tracks (a sequence, or a mapping whose keys are ignored)."""
        seq = tuple(tracks.values()) if isinstance(tracks, Mapping) else tuple(tracks)
        return cls(seq, frame=frame, up=np.asarray(up, dtype=np.float64), source=source)

    # -- access ------------------------------------------------------------------------------------
    @property
    def people(self) -> tuple[str, ...]:
        """Person ids, in track order."""
        return tuple(t.person for t in self.tracks)

    def track(self, person: str) -> Track:
        """The track of ``person``."""
        for t in self.tracks:
            if t.person == str(person):
                return t
        raise InputError(f"{self.source}: no person {person!r} (have: {', '.join(self.people) or 'none'})")

    @property
    def times(self) -> NDArray[np.float64]:
        """Sorted unique times of all frames ``(n_frames,)``."""
        if not self.tracks:
            return np.zeros(0)
        return np.unique(np.concatenate([t.time for t in self.tracks]))

    @property
    def start(self) -> float:
        """Time of the first frame (s); NaN for an empty stream."""
        ts = [float(t.time[0]) for t in self.tracks if len(t)]
        return min(ts) if ts else float("nan")

    @property
    def end(self) -> float:
        """Time of the last frame (s); NaN for an empty stream."""
        ts = [float(t.time[-1]) for t in self.tracks if len(t)]
        return max(ts) if ts else float("nan")

    @property
    def duration(self) -> float:
        """``end - start`` (s); 0 for an empty stream."""
        return 0.0 if not self.n_samples else self.end - self.start

    @property
    def n_samples(self) -> int:
        """Person-frames in the stream (sum of the tracks' lengths)."""
        return sum(len(t) for t in self.tracks)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def between(self, start: float | None = None, stop: float | None = None) -> SkeletonStream:
        """The part of the stream with ``start <= t < stop``; people without frames there are dropped."""
        tracks = tuple(t for t in (tr.between(start, stop) for tr in self.tracks) if len(t))
        return SkeletonStream(
            tracks, frame=self.frame, up=self.up, source=self.source, sensor_z=self.sensor_z
        )

    def __getitem__(self, key: slice) -> SkeletonStream:
        """``stream[t0:t1]`` is :meth:`between` (times in seconds, no step)."""
        if not isinstance(key, slice) or key.step is not None:
            raise InputError("slice a stream by time: stream[t0:t1] (seconds, no step)")
        return self.between(key.start, key.stop)

    def poses(self, *, min_confidence: float = 0.0) -> Iterator[tuple[float, str, Pose]]:
        """Every person-frame as ``(time, person, Pose)``, in time order (persons by track order)."""
        entries = sorted(
            ((float(tr.time[i]), k, i) for k, tr in enumerate(self.tracks) for i in range(len(tr))),
        )
        for t, k, i in entries:
            tr = self.tracks[k]
            pose = tr.pose(i, up=self.up, min_confidence=min_confidence)
            pose = Pose(pose.joints, up=self.up, sensor_z=self.sensor_z)
            yield t, tr.person, pose

    def frames(self, *, min_confidence: float = 0.0) -> Iterator[Frame]:
        """Frame by frame: each instant with the pose of everyone present."""
        current: dict[str, Pose] = {}
        now: float | None = None
        for t, person, pose in self.poses(min_confidence=min_confidence):
            if now is not None and t != now:
                yield Frame(now, current)
                current = {}
            now = t
            current[person] = pose
        if now is not None:
            yield Frame(now, current)

    def map_positions(
        self, fn: Any, *, frame: str | None = None, up: ArrayLike | None = None
    ) -> SkeletonStream:
        """A stream with ``fn(positions (..., 3)) -> (..., 3)`` applied to every track (e.g. a transform)."""
        tracks = tuple(
            Track(t.person, t.time, t.joints, np.asarray(fn(t.positions), dtype=np.float64), t.confidence)
            for t in self.tracks
        )
        return SkeletonStream(
            tracks,
            frame=self.frame if frame is None else frame,
            up=self.up if up is None else np.asarray(up, dtype=np.float64),
            source=self.source,
            sensor_z=self.sensor_z,
        )

    def transformed(
        self, rotation: ArrayLike, translation: ArrayLike = (0.0, 0.0, 0.0), *, frame: str
    ) -> SkeletonStream:
        """The stream under ``p -> rotation @ p + translation`` into ``frame`` (up rotates too)."""
        rot = np.asarray(rotation, dtype=np.float64)
        tr = np.asarray(translation, dtype=np.float64)
        if rot.shape != (3, 3) or tr.shape != (3,):
            raise InputError(f"expected a (3, 3) rotation and (3,) translation, got {rot.shape}, {tr.shape}")
        out = self.map_positions(lambda p: p @ rot.T + tr, frame=frame, up=rot @ self.up)
        return SkeletonStream(
            out.tracks, frame=frame, up=rot @ self.up, source=self.source, sensor_z=rot @ self.sensor_z
        )

    def describe(self) -> dict[str, Any]:
        """A short JSON-able summary: people, frames, duration, joints, frame and up."""
        return {
            "source": self.source,
            "frame": self.frame,
            "up": self.up.tolist(),
            "people": list(self.people),
            "frames": len(self),
            "samples": self.n_samples,
            "start": None if not self.n_samples else self.start,
            "duration": self.duration,
            "joints": sorted({j.value for t in self.tracks for j in t.joints}),
        }


class StreamBuilder:
    """Collects ``(time, person, joint, position, confidence)`` samples, then builds a stream.

    Rows of one person must come in non-decreasing time (``check_order=True``): a time that goes back
    raises :class:`InputError` naming the row (readers turn it into a ``DataFormatError`` with the file).
    A repeated timestamp for the same person is a duplicated frame: its joints are merged into the
    frame already there (first value wins) and counted in :attr:`duplicates`.
    """

    def __init__(self, *, check_order: bool = True) -> None:
        self.check_order = check_order
        self._frames: dict[str, list[tuple[float, dict[Joint, tuple[NDArray[np.float64], float]]]]] = {}
        self._joints: dict[str, dict[Joint, None]] = {}
        self.duplicates = 0

    def add(
        self,
        time: float,
        person: str,
        joints: Mapping[Joint, ArrayLike],
        confidence: Mapping[Joint, float] | None = None,
        *,
        where: str = "",
    ) -> None:
        """Add one person-frame: ``joints`` maps Joint to ``(3,)`` positions (NaN = missing).

        ``where`` (e.g. ``"row 12"``) is put in front of ordering errors.
        """
        prefix = f"{where}: " if where else ""
        t = float(time)
        if not np.isfinite(t):
            raise InputError(f"{prefix}time is not a finite number: {time!r}")
        if abs(t) > MAX_TIME:
            raise InputError(f"{prefix}time {t!r} s is beyond the {_MAX_TIME_TEXT} a time may be")
        person = str(person)
        frames = self._frames.setdefault(person, [])
        known = self._joints.setdefault(person, {})
        if frames and t < frames[-1][0]:
            if self.check_order:
                raise InputError(
                    f"{prefix}time goes back for person {person!r}: {t!r} s after {frames[-1][0]!r} s "
                    f"(non-monotonic time)"
                )
            # Unordered input: insert in place (rare, slow path).
            idx = next(i for i, f in enumerate(frames) if f[0] >= t)
            if frames[idx][0] != t:
                frames.insert(idx, (t, {}))
            target = frames[idx][1]
        elif frames and t == frames[-1][0]:
            self.duplicates += 1
            target = frames[-1][1]
        else:
            frames.append((t, {}))
            target = frames[-1][1]
        conf = confidence or {}
        for joint, value in joints.items():
            j = joint if isinstance(joint, Joint) else parse_joint(str(joint))
            c = float(conf.get(j, 1.0))
            p = np.asarray(value, dtype=np.float64)
            if p.shape != (3,):
                raise InputError(f"{prefix}joint {j.value!r}: expected [x, y, z], got shape {p.shape}")
            if j not in target and np.all(np.isfinite(p)):
                target[j] = (p, c)
            known.setdefault(j, None)

    def build(
        self, *, frame: str = "world", up: ArrayLike = _DEFAULT_UP, source: str = "stream"
    ) -> SkeletonStream:
        """The stream of everything added so far."""
        tracks = []
        for person, frames in self._frames.items():
            joints = tuple(self._joints[person])
            n, m = len(frames), len(joints)
            pos = np.full((n, m, 3), np.nan)
            conf = np.zeros((n, m))
            col = {j: k for k, j in enumerate(joints)}
            for i, (_, data) in enumerate(frames):
                for j, (p, c) in data.items():
                    pos[i, col[j]] = p
                    conf[i, col[j]] = c
            times = np.array([f[0] for f in frames], dtype=np.float64)
            tracks.append(Track(person, times, joints, pos, conf))
        return SkeletonStream(tuple(tracks), frame=frame, up=np.asarray(up, dtype=np.float64), source=source)
