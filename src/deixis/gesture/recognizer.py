"""Pointing gesture recognition (paper Sec. 3.2) over skeleton streams, per person and per arm.

The paper's recogniser: after a request, search a window of ``T`` seconds (``window``, 30 s) for a
moment where (1) the forearm makes more than ``phi_g`` (45°) with the vertical axis and (2) the elbow
and hand stay near-constant for ``Delta t_g`` (``hold_time``, 0.5 s). Here it also runs "always on"
over a whole recording (:meth:`GestureRecognizer.detect`) and live, frame by frame
(:class:`OnlineRecognizer`); all three share one state machine, so they give the same gestures.

What "near-constant" means
    A window of at least ``hold_time`` seconds (and ``min_frames`` frames) in which at least
    ``min_good`` (80%) of the frames have both the elbow and the hand within ``hold_radius`` of the
    window's median positions, and at least ``min_good`` of the frames pass the per-frame conditions.
    The window's first and last frames must be good themselves. The gesture's *onset* is the
    window's first frame; it *fires* at the window's last.
    The hold then continues while frames stay within ``extend_radius`` of those medians and pass the
    conditions; failing frames for less than ``max_gap`` seconds are ignored (jitter, a dropped
    joint), a longer failure ends the hold at its last good frame (its *end*).

When a gesture is reported
    It *fires* at the frame its hold reaches ``hold_time`` (the paper's trigger, when a robot should
    act): :meth:`OnlineRecognizer.update_events` reports it then (``final=False``, the pose fused so
    far). It is *final* once its hold has ended and no later hold can continue it (a hold whose
    onset comes at most ``merge_gap`` after the end and that passes the per-frame conditions from
    its first frame): reported again then, fused over the whole hold (``final=True``). With the arm
    dropping that is ``max(max_gap, hold_time)`` to ``merge_gap + hold_time`` after the hold's last
    good frame (0.5-1.0 s with the defaults, up to a frame more at low frame rates). The batch
    recogniser returns the final gestures, and with ``fired=True`` also each one as it fired.

Robustness
    Time is read from the stream, never counted in frames, so dropped frames and varying frame rates
    only thin the window. Duplicated frames are merged by the readers (same stamp) or are simply a
    perfectly still sample (same data, new stamp). Joints missing or below ``min_confidence`` make a
    frame a gap; a gap longer than ``max_gap`` restarts the search, and a hold survives a gap of up
    to ``max(max_gap, merge_gap)`` when the arm is still in place after it (a person leaving the
    view for longer ends the gesture). A hold that breaks and resumes pointing the same way (within
    ``merge_angle``, after at most ``merge_gap`` seconds) is one gesture.

Extra evidence (on by default; ``None`` switches a condition off; :meth:`GestureConfig.paper` gives
the paper's two conditions alone)
    The paper's test was made for a standing user pointing at things around him: a seated person
    resting the hands on the thighs holds the forearms 50-65° from vertical and perfectly still,
    crossed arms and a phone in the hand hold them horizontal, so the paper's test fires on all of
    them; and a person pointing at the floor nearby holds the forearm less than 45° from vertical, so
    it misses them. The per-frame conditions of :mod:`deixis.gesture.conditions` (which names them
    ``forearm``, ``elbow``, ``offset``, ``thigh``, ``drop``; thresholds chosen on simulated people,
    ``docs/GESTURES.md``):

    ``phi_steep`` (25°), with ``straight_elbow_angle`` (135°) and ``min_steep_reach`` (0.45 arm lengths)
        A straight arm raised away from hanging (its hand at least ``min_steep_reach`` from its
        shoulder, horizontally) also counts as raised when its forearm is more than ``phi_steep``
        from vertical: pointing steeply down at the floor. A hanging arm's hand stays within about
        0.35 arm lengths of the shoulder, even with the elbow relaxed.
    ``min_elbow_angle`` (100°)
        The arm is extended at the elbow. Rejects crossed arms, hands on the hips, a hand at the face
        or holding a phone (about 50-100°).
    ``min_hand_offset`` (0.45 arm lengths), ``min_straight_offset`` (0.15) for straight arms
        The hand is away from the body's vertical axis. Rejects hands together in the lap and arms
        crossed in front (about 0.1-0.35, bent arms); a straight arm pointing down in front of the
        body or across it keeps its hand near the axis, hence the lower threshold for it.
    ``min_thigh_distance`` (0.28 arm lengths)
        The hand is not resting on a thigh or a knee (about 0.2, seated). Needs the tracker's hips and
        knees; where they are, it replaces ``max_hand_drop`` for straight arms, so that pointing at
        the floor is not rejected for the hand being low.
    ``max_hand_drop`` (0.55 arm lengths)
        The hand is not far below the shoulder (hands in the lap, hanging arms: 0.6-1). Applies to
        bent arms, and to every arm of a tracker without hips and knees (where it also rejects
        pointing steeply down at the floor).

Fusing the hold
    Each gesture carries one :class:`~deixis.skeleton.pose.Pose` fused from its hold frames (from
    the onset, at most ``fuse_time`` seconds: the paper used the 30 frames = 1 s after the onset).
    The default ``fusion="median"`` takes the joint-wise median: robust to outlier frames, and the
    ray it gives is the ray between the median elbow (or head) and the median hand. ``"mean"`` is the
    joint-wise mean, ``"first"`` and ``"last"`` a single frame (for comparison). ``docs/GESTURES.md``
    measures the choice.
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Collection, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.errors import InputError
from deixis.geometry.rays import Ray, RaySpec
from deixis.gesture.conditions import (
    CONDITIONS,
    arm_features,
    arm_joints,
    body_axis_point,
    condition_checks,
    thigh_segments,
)
from deixis.gesture.config import FUSIONS, Fusion, GestureConfig
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.stream import SkeletonStream, Track

__all__ = ["FUSIONS", "GestureConfig", "GestureRecognizer", "OnlineRecognizer", "PointingGesture"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PointingGesture:
    """One detected pointing gesture.

    Attributes
    ----------
    person, arm : str
        Who pointed, and with which arm (``right`` / ``left``).
    onset, fired, end : float
        Seconds: first frame of the still window, the moment the recogniser decided (``onset`` plus
        at least ``hold_time``), last frame of the hold.
    pose : Pose
        The hold fused into one pose (see the module docstring); what the error model resolves.
    hold_times : ndarray of shape (n_frames,)
        Times of the frames fused into ``pose``.
    forearm_angle : float
        The fused pose's forearm angle from the vertical axis (radians).
    final : bool
        True for the gesture as a whole (its hold has ended and can no longer be continued; ``end``
        is its last good frame, ``pose`` is fused from the whole hold, up to ``fuse_time``). False
        for the gesture *as it fired* (the decision the robot acts on, made when the hold reached
        ``hold_time``): ``end == fired`` and ``pose`` is fused from the hold's frames up to then,
        or for a hold still in progress (:meth:`OnlineRecognizer.holding`).
    """

    person: str
    arm: str
    onset: float
    fired: float
    end: float
    pose: Pose
    hold_times: NDArray[np.float64] = field(repr=False)
    forearm_angle: float = float("nan")
    final: bool = True

    @property
    def duration(self) -> float:
        """``end - onset`` (seconds)."""
        return self.end - self.onset

    @property
    def n_frames(self) -> int:
        """Frames fused into :attr:`pose`."""
        return int(self.hold_times.shape[0])

    def ray(self, spec: str | RaySpec = "elbow-hand") -> Ray:
        """The fused pose's pointing ray ``spec`` for this gesture's arm."""
        return self.pose.ray(spec, self.arm)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (times in seconds, angles in degrees)."""
        try:
            ray: dict[str, list[float]] | None = self.ray().to_dict()
        except InputError:
            ray = None
        return {
            "person": self.person,
            "arm": self.arm,
            "onset": round(self.onset, 6),
            "fired": round(self.fired, 6),
            "end": round(self.end, 6),
            "duration": round(self.duration, 6),
            "frames": self.n_frames,
            "final": self.final,
            "forearm_angle_deg": round(float(np.rad2deg(self.forearm_angle)), 3),
            "ray": ray,
        }


# -- the state machine -------------------------------------------------------------------------------


@dataclass
class _Hold:
    onset: float
    fired: float
    end: float
    ref_elbow: Array
    ref_hand: Array
    times: list[float]
    payloads: list[Any]

    @property
    def direction(self) -> Array:
        d = self.ref_hand - self.ref_elbow
        out: Array = d / max(float(np.linalg.norm(d)), 1e-12)
        return out


#: What an arm's state machine reports: a hold that reached ``hold_time`` ("fired") or one that can
#: no longer grow ("final").
_Event = tuple[Literal["fired", "final"], _Hold]
#: Which gesture to make of a hold (see ``_gesture``).
_View = Literal["final", "fired", "holding"]


class _ArmMachine:
    """Searches one arm of one person for holds; fed one sample at a time, in time order."""

    def __init__(self, config: GestureConfig) -> None:
        self.cfg = config
        self.buf: deque[tuple[float, Array, Array, bool, Any]] = deque()
        self.last_t: float | None = None
        self.hold: _Hold | None = None
        self.last_good = -np.inf
        self.pending: _Hold | None = None

    def _fuse_full(self, hold: _Hold) -> bool:
        return self.cfg.fuse_time is not None and hold.times[-1] - hold.onset >= self.cfg.fuse_time

    def _close(self) -> None:
        """End the current hold; it waits in ``pending`` in case the same pointing resumes."""
        if self.hold is not None:
            self.pending = self.hold
            self.hold = None

    def _emit_if_final(self, out: list[_Event], now: float) -> None:
        """Emit the pending hold once no later hold can continue it (it is then final).

        A hold continues the pending one when its onset lies at most ``merge_gap`` after the pending
        hold's end. An onset is the first sample of a window and must pass the per-frame conditions;
        it is a sample still in the buffer or a future one (later than ``now``). So once ``now`` is
        past ``end + merge_gap`` and no buffered sample up to then passes the conditions, nothing can
        merge any more: typically ``max(max_gap, hold_time)`` after the end when the arm drops (the
        hold's own frames must first leave the ``hold_time`` window), at most
        ``merge_gap + hold_time`` after it.
        """
        p = self.pending
        if p is None or self.hold is not None:
            return
        limit = p.end + self.cfg.merge_gap + 1e-9
        if now > limit and not any(s[3] and s[0] <= limit for s in self.buf):
            out.append(("final", p))
            self.pending = None

    def flush(self) -> list[_Event]:
        out: list[_Event] = []
        if self.hold is not None:
            self.pending = self.hold
            self.hold = None
        if self.pending is not None:
            out.append(("final", self.pending))
            self.pending = None
        self.buf.clear()
        self.last_t = None
        return out

    def _skip(self, t: float) -> None:
        """Account for a stretch without samples before time ``t``.

        Drop the window after ``max_gap``; end a hold after ``max(max_gap, merge_gap)`` (shorter data
        gaps inside a hold are bridged when the next sample is still in place).
        """
        if self.last_t is None:
            return
        dt = t - self.last_t
        if dt > self.cfg.max_gap:
            self.buf.clear()
        if self.hold is not None and dt > max(self.cfg.max_gap, self.cfg.merge_gap):
            self._close()

    def gap(self, t: float) -> list[_Event]:
        """No usable sample at ``t`` (joints missing or unreliable)."""
        out: list[_Event] = []
        self._skip(t)
        if self.hold is None and self.last_t is not None and t - self.last_t > self.cfg.max_gap:
            self.last_t = None
        self._emit_if_final(out, t)
        return out

    def push(self, t: float, elbow: Array, hand: Array, ok: bool, payload: Any) -> list[_Event]:
        """Take one usable sample; return what happened.

        ``("final", hold)`` for a hold that can no longer grow, then ``("fired", hold)`` for a new hold
        that reached ``hold_time`` at this sample.
        """
        cfg = self.cfg
        out: list[_Event] = []
        self._skip(t)
        self.last_t = t
        self.buf.append((t, elbow, hand, ok, payload))
        while len(self.buf) >= 2 and self.buf[1][0] <= t - cfg.hold_time:
            self.buf.popleft()

        if self.hold is not None:
            h = self.hold
            good = (
                ok
                and float(np.linalg.norm(elbow - h.ref_elbow)) <= cfg.extend_radius
                and float(np.linalg.norm(hand - h.ref_hand)) <= cfg.extend_radius
            )
            if good:
                h.end = t
                self.last_good = t
                if not self._fuse_full(h):
                    h.times.append(t)
                    h.payloads.append(payload)
            elif t - self.last_good > cfg.max_gap:
                self._close()
            if self.hold is not None:
                return out

        self._emit_if_final(out, t)
        if len(self.buf) < cfg.min_frames or t - self.buf[0][0] < cfg.hold_time - 1e-9:
            return out
        times = np.fromiter((s[0] for s in self.buf), dtype=np.float64, count=len(self.buf))
        elbows = np.stack([s[1] for s in self.buf])
        hands = np.stack([s[2] for s in self.buf])
        oks = np.fromiter((s[3] for s in self.buf), dtype=bool, count=len(self.buf))
        if oks.mean() < cfg.min_good:
            return out
        med_e = np.median(elbows, axis=0)
        med_h = np.median(hands, axis=0)
        near = (np.linalg.norm(elbows - med_e, axis=1) <= cfg.hold_radius) & (
            np.linalg.norm(hands - med_h, axis=1) <= cfg.hold_radius
        )
        if near.mean() < cfg.min_good:
            return out
        good = near & oks
        if not (good[0] and good[-1]):
            return out  # the window must start (the onset) and end (now) on good frames
        idx = np.flatnonzero(good)
        hold = _Hold(
            onset=float(times[0]),
            fired=t,
            end=float(times[idx[-1]]),
            ref_elbow=med_e,
            ref_hand=med_h,
            times=[],
            payloads=[],
        )
        for i in idx.tolist():
            if cfg.fuse_time is None or times[i] - hold.onset <= cfg.fuse_time:
                hold.times.append(float(times[i]))
                hold.payloads.append(self.buf[i][4])
        self.last_good = hold.end
        p = self.pending
        if (
            p is not None
            and hold.onset - p.end <= cfg.merge_gap
            and float(np.dot(p.direction, hold.direction)) >= np.cos(cfg.merge_angle)
        ):
            # Same pointing, briefly interrupted: continue the earlier gesture.
            p.end = hold.end
            for tt, pl in zip(hold.times, hold.payloads, strict=True):
                if not self._fuse_full(p):
                    p.times.append(tt)
                    p.payloads.append(pl)
            self.pending = None
            self.hold = p
            return out
        if p is not None:
            out.append(("final", p))
            self.pending = None
        self.hold = hold
        out.append(("fired", hold))
        return out


# -- features per sample -------------------------------------------------------------------------------


def _static_ok(features: dict[str, Array], cfg: GestureConfig) -> NDArray[np.bool_]:
    """All per-frame conditions (:func:`deixis.gesture.conditions.condition_checks`) pass."""
    checks = condition_checks(features, cfg)
    out: NDArray[np.bool_] = np.logical_and.reduce([checks[name] for name in CONDITIONS])
    return out


def _joint_arrays(track: Track, min_confidence: float) -> dict[Joint, Array]:
    return {j: track.joint(j, min_confidence) for j in track.joints}


def _arm_inputs(
    joints: dict[Joint, Array], arm: str, n: int, up: Array, cfg: GestureConfig
) -> tuple[Array, Array, NDArray[np.bool_]] | None:
    parts = arm_joints(joints, arm, n)
    if parts is None:
        return None
    elbow, hand, shoulder = parts
    feats = arm_features(elbow, hand, shoulder, body_axis_point(joints, n), up, thigh_segments(joints, n))
    return elbow, hand, _static_ok(feats, cfg)


def _fuse(positions: Array, fusion: Fusion) -> Array:
    """Fuse ``(n_frames, n_joints, 3)`` into ``(n_joints, 3)``.

    Joints present in fewer than half the frames come out NaN (median and mean only).
    """
    present = ~np.isnan(positions[..., 0])
    if fusion == "first":
        out = positions[0]
    elif fusion == "last":
        out = positions[-1]
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out = np.nanmedian(positions, axis=0) if fusion == "median" else np.nanmean(positions, axis=0)
        out = np.where((present.mean(axis=0) >= 0.5)[:, None], out, np.nan)
    result: Array = out
    return result


def _gesture(
    person: str,
    arm: str,
    hold: _Hold,
    joints: Sequence[Joint],
    positions: Array,
    cfg: GestureConfig,
    up: Array,
    sensor_z: Array,
    view: _View = "final",
) -> PointingGesture:
    """The gesture of ``hold``; ``positions`` are its frames ``(n_frames, n_joints, 3)``.

    ``view``: ``"final"`` the whole hold; ``"fired"`` the hold as it fired (its frames up to
    ``fired``, ``end = fired``); ``"holding"`` the hold so far (not final).
    """
    times = np.asarray(hold.times, dtype=np.float64)
    if view == "fired":
        times = times[times <= hold.fired]
        positions = positions[: times.size]
    fused = _fuse(positions, cfg.fusion)
    pose = Pose(
        {j: fused[k] for k, j in enumerate(joints) if not np.isnan(fused[k, 0])}, up=up, sensor_z=sensor_z
    )
    e, h = pose.joints.get(Joint(f"{arm}_elbow")), pose.joints.get(Joint(f"{arm}_hand"))
    if h is None:
        h = pose.joints.get(Joint(f"{arm}_wrist"))
    angle = float("nan")
    if e is not None and h is not None and np.linalg.norm(h - e) > 1e-9:
        f = (h - e) / np.linalg.norm(h - e)
        angle = float(np.arccos(min(1.0, abs(float(f @ up)))))
    return PointingGesture(
        person=person,
        arm=arm,
        onset=hold.onset,
        fired=hold.fired,
        end=hold.fired if view == "fired" else hold.end,
        pose=pose,
        hold_times=times,
        forearm_angle=angle,
        final=view == "final",
    )


class GestureRecognizer:
    """The paper's recogniser over recorded streams (module docstring).

    Parameters
    ----------
    config : GestureConfig, optional
        Thresholds; the defaults add the extra evidence to the paper's two conditions.
    """

    def __init__(self, config: GestureConfig | None = None, **changes: Any) -> None:
        base = config if config is not None else GestureConfig()
        self.config = replace(base, **changes) if changes else base

    def detect_track(
        self, track: Track, *, up: Array, sensor_z: Array | None = None, fired: bool = False
    ) -> list[PointingGesture]:
        """Every gesture of one person's track, both arms, in onset order.

        With ``fired``, each gesture also comes as it was when it fired (``final=False``, just
        before the final one): what :class:`OnlineRecognizer` reports at that moment.
        """
        cfg = self.config
        u = np.asarray(up, dtype=np.float64)
        u = u / np.linalg.norm(u)
        sz = np.array([0.0, 0.0, 1.0]) if sensor_z is None else np.asarray(sensor_z, dtype=np.float64)
        n = len(track)
        joints = _joint_arrays(track, cfg.min_confidence)
        positions = (
            np.stack([joints[j] for j in track.joints], axis=1) if track.joints else np.zeros((n, 0, 3))
        )
        gestures: list[PointingGesture] = []
        for arm in cfg.arms:
            inputs = _arm_inputs(joints, arm, n, u, cfg)
            if inputs is None:
                continue
            elbow, hand, ok = inputs
            valid = ~np.isnan(elbow[:, 0]) & ~np.isnan(hand[:, 0])
            machine = _ArmMachine(cfg)
            events: list[_Event] = []
            t = track.time
            for i in range(n):
                if valid[i]:
                    events += machine.push(float(t[i]), elbow[i], hand[i], bool(ok[i]), i)
                else:
                    events += machine.gap(float(t[i]))
            events += machine.flush()
            for _, hold in (e for e in events if e[0] == "final"):
                pos = positions[np.asarray(hold.payloads, dtype=np.int64)]
                gestures.append(_gesture(track.person, arm, hold, track.joints, pos, cfg, u, sz))
                if fired:
                    gestures.append(_gesture(track.person, arm, hold, track.joints, pos, cfg, u, sz, "fired"))
        gestures.sort(key=lambda g: (g.onset, g.arm, g.final))
        return gestures

    def detect(self, stream: SkeletonStream, *, fired: bool = False) -> list[PointingGesture]:
        """Always on: every gesture of every person over the whole stream, in onset order.

        With ``fired``, each gesture also comes as it was when it fired (``final=False``), just
        before the final one (see :meth:`detect_track`).
        """
        out: list[PointingGesture] = []
        for track in stream.tracks:
            out += self.detect_track(track, up=stream.up, sensor_z=stream.sensor_z, fired=fired)
        out.sort(key=lambda g: (g.onset, g.person, g.arm, g.final))
        return out

    def request(self, stream: SkeletonStream, start: float | None = None) -> PointingGesture | None:
        """The paper's request: the first gesture (by firing time) in ``[start, start + window)``.

        ``start`` defaults to the stream's first frame. Returns None when nobody points in the window.
        """
        t0 = stream.start if start is None else float(start)
        part = stream.between(t0, t0 + self.config.window)
        found = self.detect(part)
        return min(found, key=lambda g: g.fired) if found else None


class OnlineRecognizer:
    """Live recognition: feed frames as they arrive, get each gesture when it fires and when it is final.

    Every gesture is reported twice, by :meth:`update_events` (and :meth:`update_frame_events`):

    * when it **fires**, at the frame its hold reaches ``hold_time`` (the paper's trigger: the
      moment a robot should answer), as a :class:`PointingGesture` with ``final=False``, fused over
      the hold so far, ``end == fired``;
    * when it is **final**, once its hold has ended and no later hold can continue it (see
      :class:`GestureRecognizer`: a hold resuming the same pointing within ``merge_gap`` is the
      same gesture), with ``final=True``, fused over the whole hold. That is typically
      ``max(max_gap, hold_time)`` after the hold's last good frame when the arm drops, and at most
      ``merge_gap + hold_time`` after it.

    :meth:`update` and :meth:`update_frame` return only the final gestures (the same gestures, with
    the same onsets, ends and poses, as :meth:`GestureRecognizer.detect` on the recorded stream);
    :meth:`holding` gives the holds in progress, :meth:`active` who is holding, :meth:`flush` ends
    everything (final gestures).
    """

    def __init__(
        self,
        config: GestureConfig | None = None,
        *,
        up: Sequence[float] | Array = (0.0, 0.0, 1.0),
        sensor_z: Sequence[float] | Array = (0.0, 0.0, 1.0),
    ) -> None:
        self.config = config if config is not None else GestureConfig()
        u = np.asarray(up, dtype=np.float64)
        self.up: Array = u / np.linalg.norm(u)
        self.sensor_z: Array = np.asarray(sensor_z, dtype=np.float64)
        self._machines: dict[tuple[str, str], _ArmMachine] = {}
        self._last: dict[str, float] = {}

    def update_events(self, time: float, person: str, pose: Pose) -> list[PointingGesture]:
        """Process one person's pose at ``time`` (seconds, increasing per person).

        Returns what happened at this frame, in order: the gestures that became final (``final``
        True), then those that fired (``final`` False). See the class docstring.
        """
        t = float(time)
        person = str(person)
        if person in self._last and t <= self._last[person]:
            raise InputError(
                f"person {person!r}: time must increase ({t!r} s after {self._last[person]!r} s)"
            )
        self._last[person] = t
        cfg = self.config
        joints = {j: p[None, :] for j, p in pose.joints.items()}
        out: list[PointingGesture] = []
        for arm in cfg.arms:
            machine = self._machines.setdefault((person, arm), _ArmMachine(cfg))
            inputs = _arm_inputs(joints, arm, 1, self.up, cfg)
            if inputs is None:
                events = machine.gap(t)
            else:
                elbow, hand, ok = inputs
                events = machine.push(t, elbow[0], hand[0], bool(ok[0]), pose)
            out += [self._finish(person, arm, h, kind) for kind, h in events]
        out.sort(key=lambda g: not g.final)
        return out

    def update(self, time: float, person: str, pose: Pose) -> list[PointingGesture]:
        """:meth:`update_events`, final gestures only."""
        return [g for g in self.update_events(time, person, pose) if g.final]

    def update_frame_events(self, time: float, people: dict[str, Pose]) -> list[PointingGesture]:
        """:meth:`update_events` for everyone in one frame (final gestures first, then fired ones).

        People tracked before but absent now are gaps.
        """
        out: list[PointingGesture] = []
        for person, pose in people.items():
            out += self.update_events(time, person, pose)
        out += self.absent_events(time, people)
        out.sort(key=lambda g: not g.final)
        return out

    def absent_events(self, time: float, present: Collection[str]) -> list[PointingGesture]:
        """A frame at ``time`` in which everyone tracked before but not in ``present`` is missing (gaps).

        Returns the gestures that became final (a missing person's hold ends as time passes).
        """
        out: list[PointingGesture] = []
        for (person, arm), machine in self._machines.items():
            if person not in present:
                out += [self._finish(person, arm, h, kind) for kind, h in machine.gap(float(time))]
        return out

    def update_frame(self, time: float, people: dict[str, Pose]) -> list[PointingGesture]:
        """:meth:`update_frame_events`, final gestures only."""
        return [g for g in self.update_frame_events(time, people) if g.final]

    def active(self) -> list[tuple[str, str, float]]:
        """``(person, arm, onset)`` of every hold in progress."""
        return [(p, a, m.hold.onset) for (p, a), m in self._machines.items() if m.hold is not None]

    def holding(self, person: str | None = None) -> list[PointingGesture]:
        """The gestures being held right now (``person`` or everyone), fused over the hold so far.

        ``final`` is False and ``end`` is the hold's last good frame so far; ``onset`` identifies a
        hold. :meth:`update_events` reports the moment each one fired.
        """
        return [
            self._finish(p, a, m.hold, "holding")
            for (p, a), m in self._machines.items()
            if m.hold is not None and (person is None or p == person)
        ]

    def flush(self) -> list[PointingGesture]:
        """End every hold (the stream is over) and return the gestures not yet final (now final)."""
        out: list[PointingGesture] = []
        for (person, arm), machine in self._machines.items():
            out += [self._finish(person, arm, h) for _, h in machine.flush()]
        return out

    def _finish(self, person: str, arm: str, hold: _Hold, view: _View = "final") -> PointingGesture:
        poses: list[Pose] = hold.payloads
        joints = sorted({j for p in poses for j in p.joints}, key=lambda j: j.value)
        pos = np.full((len(poses), len(joints), 3), np.nan)
        for i, p in enumerate(poses):
            for k, j in enumerate(joints):
                if j in p.joints:
                    pos[i, k] = p.joints[j]
        return _gesture(person, arm, hold, joints, pos, self.config, self.up, self.sensor_z, view)


def run_online(
    recognizer: OnlineRecognizer, frames: Iterable[tuple[float, str, Pose]], *, fired: bool = False
) -> Iterator[PointingGesture]:
    """Feed ``(time, person, pose)`` samples to ``recognizer``; yield gestures as they become final.

    With ``fired``, also as they fire (:meth:`OnlineRecognizer.update_events`).
    """
    for t, person, pose in frames:
        yield from (recognizer.update_events if fired else recognizer.update)(t, person, pose)
    yield from recognizer.flush()
