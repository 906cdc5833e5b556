"""Synthetic skeleton streams with known pointing holds, for tests, benchmarks and the docs' simulations.

A *script* is a list of :class:`Segment` s played one after the other by a
:class:`~deixis.sim.people.SyntheticPerson`: hold a rest posture, move (a smooth blend) to the next
posture, hold a pointing posture. :func:`scripted_stream` samples it at a nominal frame rate with
optional timing jitter, dropped frames, duplicated frames, joint noise and joints missing for a few
frames, and returns the stream together with the true pointing holds (onset, end, arm).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.sim.people import RESTS, SyntheticPerson
from deixis.skeleton.pose import Pose
from deixis.skeleton.stream import SkeletonStream, Track

__all__ = ["Segment", "TrueHold", "pointing_script", "scripted_stream"]


@dataclass(frozen=True)
class Segment:
    """One part of a script: ``kind`` is ``"rest"`` (``posture`` names a rest pose), ``"point"``
    (``target`` is a point, ``arm`` the arm) or ``"move"`` (blend to the next segment's posture)."""

    kind: str
    duration: float
    posture: str = "standing"
    target: tuple[float, float, float] | None = None
    arm: str = "right"
    #: For ``"point"``: the (theta, psi) error in radians of each ray, as
    #: :meth:`~deixis.sim.people.SyntheticPerson.point_at` takes it (None: exact rays).
    errors: Mapping[str, tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("rest", "point", "move"):
            raise InputError(f"segment kind must be rest, point or move, got {self.kind!r}")
        if not self.duration > 0:
            raise InputError(f"segment duration must be positive, got {self.duration!r}")
        if self.kind == "rest" and self.posture not in RESTS:
            raise InputError(f"unknown rest posture {self.posture!r}; expected one of {', '.join(RESTS)}")
        if self.kind == "point" and self.target is None:
            raise InputError("a point segment needs a target")


@dataclass(frozen=True)
class TrueHold:
    """Ground truth: the person holds a pointing posture with ``arm`` from ``onset`` to ``end`` (s)."""

    onset: float
    end: float
    arm: str


def _pose_of(person: SyntheticPerson, seg: Segment) -> Pose:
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
