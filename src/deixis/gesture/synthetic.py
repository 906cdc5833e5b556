"""Synthetic skeleton streams with known pointing holds, for tests, benchmarks and the docs' simulations.

A *script* is a list of :class:`Segment` s played one after the other by a
:class:`~deixis.sim.people.SyntheticPerson`: hold a rest posture, move (a smooth blend) to the next
posture, hold a pointing posture (or any given pose). :func:`scripted_stream` samples it at a nominal
frame rate with optional timing jitter, dropped frames, duplicated frames, joint noise and joints
missing for a few frames, and returns the stream together with the true pointing holds (onset, end,
arm). :func:`add_tracker_noise` adds what a depth-camera tracker does to the joints
(:class:`TrackerNoise`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.sim.people import RESTS, SyntheticPerson
from deixis.skeleton.pose import Pose
from deixis.skeleton.stream import SkeletonStream, Track

__all__ = ["Segment", "TrackerNoise", "TrueHold", "add_tracker_noise", "pointing_script", "scripted_stream"]


@dataclass(frozen=True)
class Segment:
    """One part of a script: a ``"rest"``, a ``"point"`` or a ``"move"`` of ``duration`` seconds.

    A rest holds the rest pose ``posture``; a point points at ``target`` with ``arm``; a move blends to
    the next segment's posture.

    ``pose`` gives the posture of a rest or point segment directly (then ``posture`` is not used, and
    a point segment's ``target`` is only recorded).
    """

    kind: str
    duration: float
    posture: str = "standing"
    target: tuple[float, float, float] | None = None
    arm: str = "right"
    #: For ``"point"``: the (theta, psi) error in radians of each ray, as
    #: :meth:`~deixis.sim.people.SyntheticPerson.point_at` takes it (None: exact rays).
    errors: Mapping[str, tuple[float, float]] | None = None
    pose: Pose | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in ("rest", "point", "move"):
            raise InputError(f"segment kind must be rest, point or move, got {self.kind!r}")
        if not self.duration > 0:
            raise InputError(f"segment duration must be positive, got {self.duration!r}")
        if self.kind == "rest" and self.pose is None and self.posture not in RESTS:
            raise InputError(f"unknown rest posture {self.posture!r}; expected one of {', '.join(RESTS)}")
        if self.kind == "point" and self.target is None and self.pose is None:
            raise InputError("a point segment needs a target")


@dataclass(frozen=True)
class TrueHold:
    """Ground truth: the person holds a pointing posture with ``arm`` from ``onset`` to ``end`` (s)."""

    onset: float
    end: float
    arm: str


def _pose_of(person: SyntheticPerson, seg: Segment) -> Pose:
    if seg.pose is not None:
        return seg.pose
    if seg.kind == "point":
        return person.point_at(np.asarray(seg.target, dtype=np.float64), arm=seg.arm, errors=seg.errors)
    return person.rest_pose(seg.posture)


def scripted_stream(
    script: Sequence[Segment],
    *,
    person: SyntheticPerson | None = None,
    person_id: str = "1",
    rate: float = 30.0,
    start: float = 0.0,
    timing_jitter: float = 0.0,
    drop: float = 0.0,
    duplicate: float = 0.0,
    noise: float = 0.0,
    missing: float = 0.0,
    rng: np.random.Generator | int | None = None,
) -> tuple[SkeletonStream, list[TrueHold]]:
    """Sample ``script`` into a stream, with the true pointing holds.

    Parameters
    ----------
    script : sequence of Segment
        Played in order; a ``move`` blends from the previous posture to the next one (smoothstep).
    person : SyntheticPerson, optional
        Who plays it (default: standing at the origin facing +x, 1.75 m).
    rate : float
        Nominal frames per second.
    timing_jitter : float
        Standard deviation of each frame's time stamp, as a share of the frame period (kept ordered).
    drop, duplicate : float
        Probability that a frame is dropped, or sent twice (same data, next stamp).
    noise : float
        Standard deviation (m) of independent Gaussian noise on every joint coordinate.
    missing : float
        Probability per frame that the pointing arm's elbow and hand are missing for 1-3 frames.
    rng : Generator, int or None
        Randomness.
    """
    gen = np.random.default_rng(rng)
    if not script:
        raise InputError("empty script")
    if not rate > 0:
        raise InputError(f"rate must be positive, got {rate!r}")
    who = person or SyntheticPerson()
    postures = [_pose_of(who, seg) if seg.kind != "move" else None for seg in script]
    # Resolve moves: blend from the previous still posture to the next one.
    bounds = np.concatenate([[0.0], np.cumsum([s.duration for s in script])])
    joints = sorted(
        set.intersection(*(set(p.joints) for p in postures if p is not None)), key=lambda j: j.value
    )

    def still(k: int) -> NDArray[np.float64]:
        pose = postures[k]
        assert pose is not None
        return np.stack([pose.joints[j] for j in joints])

    holds: list[TrueHold] = []
    for k, seg in enumerate(script):
        if seg.kind == "point":
            holds.append(TrueHold(start + bounds[k], start + bounds[k + 1], seg.arm))

    period = 1.0 / rate
    n = int(np.floor(bounds[-1] / period)) + 1
    t_nominal = np.arange(n) * period
    frames = np.empty((n, len(joints), 3))
    for i, tt in enumerate(t_nominal):
        k = min(int(np.searchsorted(bounds, tt, side="right") - 1), len(script) - 1)
        seg = script[k]
        if seg.kind != "move":
            frames[i] = still(k)
            continue
        prev = next((m for m in range(k - 1, -1, -1) if postures[m] is not None), None)
        nxt = next((m for m in range(k + 1, len(script)) if postures[m] is not None), None)
        if prev is None or nxt is None:
            raise InputError("a move segment needs a posture before and after it")
        s = (tt - bounds[k]) / seg.duration
        s = s * s * (3 - 2 * s)
        frames[i] = (1 - s) * still(prev) + s * still(nxt)

    times = start + t_nominal
    if timing_jitter > 0:
        times = times + gen.normal(0.0, timing_jitter * period, size=n)
        times = np.maximum.accumulate(times)
        times = times + np.arange(n) * 1e-6  # keep strictly increasing
    keep = gen.uniform(size=n) >= drop
    keep[0] = True
    idx = np.flatnonzero(keep)
    out_t: list[float] = []
    out_p: list[NDArray[np.float64]] = []
    for i in idx.tolist():
        out_t.append(float(times[i]))
        out_p.append(frames[i])
        if duplicate > 0 and gen.uniform() < duplicate:
            nxt_t = times[i + 1] if i + 1 < n else times[i] + period
            out_t.append(float(0.5 * (times[i] + nxt_t)))
            out_p.append(frames[i])
    pos = np.stack(out_p).copy()
    if noise > 0:
        pos = pos + gen.normal(0.0, noise, size=pos.shape)
    if missing > 0:
        arm_cols = [k for k, j in enumerate(joints) if j.value.endswith(("elbow", "hand", "wrist"))]
        i = 0
        while i < pos.shape[0]:
            if gen.uniform() < missing:
                length = int(gen.integers(1, 4))
                pos[i : i + length, arm_cols] = np.nan
                i += length
            i += 1
    track = Track(person_id, np.asarray(out_t), tuple(joints), pos)
    return SkeletonStream((track,), frame="world", up=np.array([0.0, 0.0, 1.0]), source="synthetic"), holds


def pointing_script(
    target: ArrayLike = (2.0, 0.5, 0.8),
    *,
    rest: str = "standing",
    arm: str = "right",
    before: float = 1.5,
    move: float = 0.6,
    hold: float = 1.2,
    after: float = 1.0,
) -> list[Segment]:
    """Rest, raise the arm, point and hold, lower the arm, rest: one gesture."""
    tgt = tuple(float(v) for v in np.asarray(target, dtype=np.float64))
    return [
        Segment("rest", before, posture=rest),
        Segment("move", move),
        Segment("point", hold, target=(tgt[0], tgt[1], tgt[2]), arm=arm),
        Segment("move", move),
        Segment("rest", after, posture=rest),
    ]


#: Joints a depth tracker places worst: hidden under the hands and the thighs when seated.
_WEAK = ("left_hip", "right_hip", "pelvis", "left_knee", "right_knee")


@dataclass(frozen=True)
class TrackerNoise:
    """What a depth-camera skeleton tracker does to the joints (metres, seconds).

    ``lateral`` and ``depth`` are the standard deviations across and along the camera's line of sight
    (depth-lifted 2D landmarks are worse in depth: about 5 and 12 mm measured on the still frames of
    the real RGB-D sequence), correlated over ``correlation_time`` (jitter is smooth, not white), and
    ``weak`` times larger at the hips and knees. Each joint in a frame jumps away from the camera by
    ``outlier_size`` with probability ``outliers`` (a depth window on the background); an arm's
    elbow, wrist and hand are missing for 1-3 frames with probability ``missing`` per frame; the
    whole person is lost ``dropouts`` times a minute for ``dropout_length`` seconds.
    """

    lateral: float = 0.005
    depth: float = 0.012
    correlation_time: float = 0.15
    weak: float = 2.0
    outliers: float = 0.003
    outlier_size: tuple[float, float] = (0.05, 0.15)
    missing: float = 0.02
    dropouts: float = 0.5
    dropout_length: tuple[float, float] = (0.2, 0.8)

    def __post_init__(self) -> None:
        for name in ("lateral", "depth", "correlation_time", "weak", "dropouts"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"tracker noise {name} must be a number >= 0, got {v!r}")
        for name in ("outliers", "missing"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise InputError(f"tracker noise {name} is a probability in [0, 1], got {v!r}")
        for name in ("outlier_size", "dropout_length"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi < np.inf:
                raise InputError(
                    f"tracker noise {name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}"
                )

    @classmethod
    def draw(cls, rng: np.random.Generator | int | None = None) -> TrackerNoise:
        """A tracker drawn from the ranges seen on depth trackers: 3-8 mm lateral, 8-20 mm in depth."""
        gen = np.random.default_rng(rng)
        return cls(
            lateral=float(gen.uniform(0.003, 0.008)),
            depth=float(gen.uniform(0.008, 0.02)),
            correlation_time=float(gen.uniform(0.05, 0.25)),
            outliers=float(gen.uniform(0.0, 0.006)),
            missing=float(gen.uniform(0.0, 0.04)),
        )


def add_tracker_noise(
    stream: SkeletonStream,
    *,
    camera: ArrayLike = (0.0, 0.0, 1.0),
    noise: TrackerNoise | None = None,
    rng: np.random.Generator | int | None = None,
) -> SkeletonStream:
    """``stream`` as a depth tracker at ``camera`` (a point in the stream's frame) would give it.

    See :class:`TrackerNoise`. The noise of each joint coordinate is a first-order autoregressive
    process over the frames' actual time steps, so it keeps its correlation time at any frame rate.
    """
    cfg = noise or TrackerNoise()
    gen = np.random.default_rng(rng)
    cam = np.asarray(camera, dtype=np.float64)
    tracks = []
    for tr in stream.tracks:
        n, m = tr.positions.shape[:2]
        if n == 0:
            tracks.append(tr)
            continue
        pos = tr.positions.copy()
        sight = pos - cam
        sight = sight / np.maximum(np.linalg.norm(sight, axis=-1, keepdims=True), 1e-9)
        scale = np.array([cfg.weak if j.value in _WEAK else 1.0 for j in tr.joints])[:, None]
        dt = np.diff(tr.time, prepend=tr.time[0])
        rho = np.exp(-dt / max(cfg.correlation_time, 1e-6))
        e = np.zeros((m, 3))
        err = np.empty((n, m, 3))
        for i in range(n):
            e = (
                rho[i] * e + np.sqrt(1.0 - rho[i] ** 2) * gen.normal(size=(m, 3))
                if i
                else gen.normal(size=(m, 3))
            )
            err[i] = e
        along = np.sum(err * sight, axis=-1, keepdims=True)
        across = err - along * sight
        pos = pos + scale * (cfg.lateral * across + cfg.depth * along * sight)
        if cfg.outliers > 0:
            hit = gen.uniform(size=(n, m)) < cfg.outliers
            size = gen.uniform(*cfg.outlier_size, size=(n, m, 1))
            pos = np.where(hit[..., None], pos + size * sight, pos)
        if cfg.missing > 0:
            for side in ("left", "right"):
                cols = [
                    k
                    for k, j in enumerate(tr.joints)
                    if j.value in (f"{side}_elbow", f"{side}_wrist", f"{side}_hand")
                ]
                i = 0
                while i < n:
                    if gen.uniform() < cfg.missing:
                        length = int(gen.integers(1, 4))
                        pos[i : i + length, cols] = np.nan
                        i += length
                    i += 1
        keep = np.ones(n, dtype=bool)
        if cfg.dropouts > 0:
            minutes = float(tr.time[-1] - tr.time[0]) / 60.0
            for _ in range(int(gen.poisson(cfg.dropouts * minutes))):
                t0 = gen.uniform(tr.time[0], tr.time[-1])
                keep &= ~((tr.time >= t0) & (tr.time < t0 + gen.uniform(*cfg.dropout_length)))
            keep[0] = True
        tracks.append(Track(tr.person, tr.time[keep], tr.joints, pos[keep]))
    return dataclasses.replace(stream, tracks=tuple(tracks))
