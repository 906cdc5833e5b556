"""How the recogniser does on people pointing at the floor, at tables and forward, among everyday postures.

The numbers are in docs/GESTURES.md (``scripts/gesture_postures_eval.py``).

A *session* is one synthetic person (:class:`~deixis.sim.people.SyntheticPerson`: height 1.5-1.95 m,
standing or seated, facing anywhere) doing a random sequence of activities, with smooth moves between
them:

pointing (the positives; the arm is drawn, either)
    at a spot on the **floor** 0.5-2.5 m away (horizontally, from the pelvis), at a spot on a **table**
    (0.65-0.8 m high, 0.6-2.5 m away) or **forward** (0.8-2.2 m high, 1-4 m away), in directions from
    45° across the body to 90° out to the pointing side, held 0.8-2.5 s. The arm is raised at least
    30-45° from hanging (drawn per gesture): people raise the arm to point, and for spots closer than
    that allows, the finger points down, not the arm (the paper's phi_g = 45° assumes as much). Else
    the hand lies on the head-hand
    ray with an error drawn from the paper's NI-Head-Hand statistics (Tables 1-2); the elbow is where
    an arm reaching 95-100% of its length puts it (bent 0-40°, down and out, so that the forearm
    points a little above the target as the paper's elbow-hand rays do; a forearm more than 30° off
    the target is drawn again, unless the arm is held at its least elevation, below). People lean
    forward to point at the floor near them (seated: up to 25° for spots closer than 1.3 m; standing:
    up to 15° closer than 1 m), and a pose whose forearm would pass through a thigh, or whose hand
    comes within 8 cm of a thigh's surface (it would rest on it, as far as a skeleton can tell), is
    drawn again.
everyday postures (the negatives; :data:`~deixis.sim.people.EVERYDAY`)
    arms hanging and hands on the hips (standing), hands resting on the thighs or the knees and in the
    lap (seated), arms crossed, a hand at the face, holding a phone, waving (1.5-3 Hz), reaching for an
    object within reach and grasping it (the hand stays on the object 0.1-0.35 s, as in reach-to-grasp
    movements, then goes back; seated people lean forward 0-30° to reach), each 2-6 s. After each
    pointing the person rests 1-3 s (arms hanging, or hands on the thighs).

Each session is sampled at 15-30 Hz through :func:`~deixis.gesture.synthetic.scripted_stream` and
:func:`~deixis.gesture.synthetic.add_tracker_noise` (a depth tracker's noise: correlated jitter,
larger along the camera's line of sight and at the hips and knees, depth outliers, joints missing for
a few frames, the person lost for a moment, timing jitter, dropped frames).

Scoring (:func:`score`): a detected gesture is *true* when its arm is the pointing arm and it fires
while that arm holds its pointing (from the hold's first frame to 0.3 s after its end); every true
hold counts once (a second detection of it is false). A detection firing during a pointing hold with
the other arm is a *wrong arm*; a second detection firing within a hold already found is *false*
and counted as a *split*; every other detection is *false*, charged to the activity it fired in (a
detection firing on the way back from an activity is charged to it).
Recall is per true hold, precision over all detections, false detections per minute of everyday
(not pointing) time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import GeometryError, InputError
from deixis.gesture.conditions import segment_distance
from deixis.gesture.recognizer import GestureConfig, GestureRecognizer, PointingGesture
from deixis.gesture.synthetic import Segment, TrackerNoise, add_tracker_noise, scripted_stream
from deixis.sim.people import UP, SyntheticPerson
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.stream import SkeletonStream

__all__ = [
    "NEGATIVES",
    "POSITIVES",
    "Activity",
    "CaseScore",
    "Evaluation",
    "Session",
    "evaluate",
    "make_session",
    "make_sessions",
    "score",
]

Array = NDArray[np.float64]

#: The pointing cases, as reported.
POSITIVES = ("floor, standing", "floor, seated", "table", "forward")
#: The everyday cases, as reported (standing or seated where it matters).
NEGATIVES = (
    "arms hanging",
    "hands on hips",
    "seated rest (thighs, knees)",
    "seated, hands in the lap",
    "arms crossed",
    "face touching",
    "holding a phone",
    "waving",
    "reaching (grasping)",
)
_STANDING_EVERYDAY = {
    "hanging": "arms hanging",
    "hips": "hands on hips",
    "crossed": "arms crossed",
    "face": "face touching",
    "phone": "holding a phone",
    "wave": "waving",
    "reach": "reaching (grasping)",
}
_SEATED_EVERYDAY = {
    "thighs": "seated rest (thighs, knees)",
    "lap": "seated, hands in the lap",
    "crossed": "arms crossed",
    "face": "face touching",
    "phone": "holding a phone",
    "wave": "waving",
    "reach": "reaching (grasping)",
}
#: How often each everyday posture is drawn (resting postures are what people do most).
_WEIGHTS = {"hanging": 3.0, "thighs": 3.0, "lap": 1.0, "hips": 1.0, "crossed": 1.0, "face": 1.0}
_HOLD_SLACK = 0.3  # a detection may fire this long after the true hold's end and still be true


@dataclass(frozen=True)
class Activity:
    """One part of a session: ``case`` (of :data:`POSITIVES` or :data:`NEGATIVES`) from ``start`` to ``stop``.

    Times in seconds; for pointing, the ``arm``, the ``target`` and its horizontal ``distance`` (m).
    """

    case: str
    start: float
    stop: float
    arm: str | None = None
    target: tuple[float, float, float] | None = None
    distance: float | None = None

    @property
    def pointing(self) -> bool:
        """Whether this activity is pointing (a positive)."""
        return self.case in POSITIVES


@dataclass(frozen=True)
class Session:
    """One synthetic person's recording and what they did in it."""

    stream: SkeletonStream
    activities: tuple[Activity, ...]
    person: SyntheticPerson
    redrawn: int = 0  #: pointing poses drawn again because the arm went through a thigh

    @property
    def duration(self) -> float:
        """The session's length in seconds."""
        return float(self.stream.end - self.stream.start)


def _other(arm: str) -> str:
    return "left" if arm == "right" else "right"


def _combine(base: Pose, other: Pose, side: str) -> Pose:
    """``base`` with ``side``'s arm joints taken from ``other``."""
    joints = dict(base.joints)
    for j, p in other.joints.items():
        if j.value.startswith(side + "_") and j.value.endswith(("elbow", "wrist", "hand", "index_tip")):
            joints[j] = p
    return Pose(joints, up=base.up)


def _arm_clear_of_thighs(person: SyntheticPerson, pose: Pose, arm: str) -> bool:
    """Whether the pointing forearm stays out of both thighs and the hand 8 cm above them.

    Thighs are cylinders around hip -> knee; a hand closer than that rests on the thigh, as far as any
    skeleton can tell.
    """
    elbow, hand = pose.joints[Joint(f"{arm}_elbow")], pose.joints[Joint(f"{arm}_hand")]
    forearm = elbow + np.linspace(0.0, 1.0, 6)[:, None] * (hand - elbow)
    for side in ("left", "right"):
        hip, knee = pose.joints[Joint(f"{side}_hip")][None], pose.joints[Joint(f"{side}_knee")][None]
        if segment_distance(hand[None], hip, knee)[0] < person.thigh_radius + 0.08:
            return False
        if np.any(segment_distance(forearm, hip, knee) < person.thigh_radius + 0.02):
            return False
    return True


#: A pointing forearm aims near the target: at most this far off (the paper's elbow-hand errors are
#: about 15 ± 10°, NI-Elbow-Hand).
_MAX_FOREARM_ERROR = np.deg2rad(30.0)


def _elevation(pose: Pose, arm: str) -> float:
    """The arm's (shoulder -> hand) angle from hanging straight down."""
    v = pose.joints[Joint(f"{arm}_hand")] - pose.joints[Joint(f"{arm}_shoulder")]
    return float(np.arccos(np.clip(-(v @ UP) / np.linalg.norm(v), -1.0, 1.0)))


def _forearm_error(pose: Pose, arm: str, target: Array) -> float:
    elbow, hand = pose.joints[Joint(f"{arm}_elbow")], pose.joints[Joint(f"{arm}_hand")]
    a, b = hand - elbow, target - hand
    return float(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))


def _head_hand_error(rng: np.random.Generator) -> dict[str, tuple[float, float]]:
    """A head-hand pointing error drawn from the paper's NI-Head-Hand statistics (Tables 1-2)."""
    from deixis.model.angular import AngularErrorModel

    m = AngularErrorModel.from_preset("NI-Head-Hand")
    theta, psi = rng.multivariate_normal(m.mean_, m.covariance_)
    return {"head-hand": (float(np.clip(theta, -0.6, 0.6)), float(np.clip(psi, -0.6, 0.6)))}


def _pointing(
    rng: np.random.Generator, base: SyntheticPerson, case: str, arm: str
) -> tuple[Pose, SyntheticPerson, tuple[float, float, float], float, int]:
    """A pointing pose for ``case``: (pose, the person as posed, target, distance, redraws)."""
    f, r = base._axes
    side = 1.0 if arm == "right" else -1.0
    redrawn = 0
    for _ in range(200):
        az = np.deg2rad(rng.uniform(-45.0, 90.0)) * side
        horizontal = np.cos(az) * f + np.sin(az) * r
        if case.startswith("floor"):
            dist, height = rng.uniform(0.5, 2.5), 0.0
            near = 1.3 if base.seated else 1.0
            top = 25.0 if base.seated else 15.0
            lean = np.deg2rad(rng.uniform(0.0, top)) if dist < near else 0.0
        elif case == "table":
            dist, height, lean = rng.uniform(0.6, 2.5), rng.uniform(0.65, 0.8), 0.0
        else:
            dist, height, lean = rng.uniform(1.0, 4.0), rng.uniform(0.8, 2.2), 0.0
        person = dataclasses.replace(base, lean=float(lean))
        pelvis = person.rest_pose("standing").joints[Joint.PELVIS]
        ground = pelvis - float(pelvis @ UP) * UP
        target = ground + dist * horizontal + height * UP
        # A real arm: the hand on the head-hand ray, the elbow by inverse kinematics, bent 0-40°
        # (reach 0.95-1) down and out, so the forearm points a little above the target, as the
        # paper's elbow-hand errors do (NI-Elbow-Hand: psi +9.6° on average).
        hint = -UP + side * r * rng.uniform(0.0, 0.6)
        least = np.deg2rad(rng.uniform(30.0, 45.0))
        try:
            pose = person.point_at(
                target,
                errors=_head_hand_error(rng),
                arm=arm,
                reach=rng.uniform(0.95, 1.0),
                elbow_hint=hint,
                min_elevation=least,
            )
        except (GeometryError, InputError):
            redrawn += 1
            continue
        # With the arm held at its least elevation the finger, not the forearm, aims at the spot.
        raised = abs(_elevation(pose, arm) - least) < 1e-6
        if not _arm_clear_of_thighs(person, pose, arm) or (
            not raised and _forearm_error(pose, arm, target) > _MAX_FOREARM_ERROR
        ):
            redrawn += 1
            continue
        pose = _combine(pose, person.everyday_pose(_rest_kind(person), rng=rng), _other(arm))
        t = (float(target[0]), float(target[1]), float(target[2]))
        return pose, person, t, float(dist), redrawn
    raise GeometryError(f"could not place a {case} pointing pose")  # pragma: no cover


def _rest_kind(person: SyntheticPerson) -> str:
    return "thighs" if person.seated else "hanging"


def make_session(
    rng: np.random.Generator | int | None = None,
    *,
    person_id: str = "1",
    seated: bool | None = None,
    n_activities: int = 10,
    pointing_share: float = 0.45,
    noise: TrackerNoise | None = None,
) -> Session:
    """One random session (module docstring): a person, their activities, the noisy stream."""
    gen = np.random.default_rng(rng)
    if n_activities < 1:
        raise InputError(f"n_activities must be at least 1, got {n_activities}")
    sit = bool(gen.uniform() < 0.45) if seated is None else seated
    az = gen.uniform(-np.pi, np.pi)
    base = SyntheticPerson(
        position=(float(gen.uniform(-1, 1)), float(gen.uniform(-1, 1)), 0.0),
        facing=(float(np.cos(az)), float(np.sin(az)), 0.0),
        height=float(gen.uniform(1.5, 1.95)),
        seated=sit,
    )
    dominant = "right" if gen.uniform() < 0.8 else "left"
    everyday = _SEATED_EVERYDAY if sit else _STANDING_EVERYDAY
    kinds = list(everyday)
    weights = np.array([_WEIGHTS.get(k, 1.0) for k in kinds])
    weights /= weights.sum()

    rest = base.everyday_pose(_rest_kind(base), rng=gen)
    script: list[Segment] = [Segment("rest", float(gen.uniform(1.0, 2.0)), pose=rest)]
    labels: list[tuple[str, str | None, Any, float | None]] = [(everyday[_rest_kind(base)], None, None, None)]
    redrawn = 0

    def move(lo: float = 0.4, hi: float = 0.9) -> None:
        script.append(Segment("move", float(gen.uniform(lo, hi))))
        labels.append(("move", None, None, None))

    for _ in range(n_activities):
        if gen.uniform() < pointing_share:
            case = POSITIVES[int(gen.integers(0, 4))]
            if case.startswith("floor"):
                case = "floor, seated" if sit else "floor, standing"
            arm = dominant if gen.uniform() < 0.7 else _other(dominant)
            pose, _, target, dist, n = _pointing(gen, base, case, arm)
            redrawn += n
            move()
            script.append(Segment("point", float(gen.uniform(0.8, 2.5)), pose=pose, target=target, arm=arm))
            labels.append((case, arm, target, dist))
            # The arm comes down between gestures (back to back, two holds pointing the same way
            # would be one gesture by the recogniser's merge rule).
            move()
            script.append(Segment("rest", float(gen.uniform(1.0, 3.0)), pose=rest))
            labels.append((everyday[_rest_kind(base)], None, None, None))
            continue
        kind = kinds[int(gen.choice(len(kinds), p=weights))]
        case = everyday[kind]
        arm = dominant if gen.uniform() < 0.7 else _other(dominant)
        rest_other = base.everyday_pose(_rest_kind(base), rng=gen)
        if kind == "wave":
            lo, hi = (base.everyday_pose("wave", arms=arm, rng=gen, phase=p) for p in (0.0, 1.0))
            lo, hi = _combine(lo, rest_other, _other(arm)), _combine(hi, rest_other, _other(arm))
            move()
            script.append(Segment("rest", 0.05, pose=lo))
            labels.append((case, arm, None, None))
            half = 0.5 / float(gen.uniform(1.5, 3.0))
            for k in range(int(gen.integers(3, 9))):
                script += [Segment("move", half), Segment("rest", 0.02, pose=hi if k % 2 == 0 else lo)]
                labels += [(case, arm, None, None)] * 2
            continue
        if kind == "reach":
            who = dataclasses.replace(base, lean=float(np.deg2rad(gen.uniform(0.0, 30.0)))) if sit else base
            rest_other = who.everyday_pose(_rest_kind(who), rng=gen)
            pose = _combine(who.everyday_pose("reach", arms=arm, rng=gen), rest_other, _other(arm))
            move(0.5, 0.9)
            script.append(Segment("rest", float(gen.uniform(0.1, 0.35)), pose=pose))
            labels.append((case, arm, None, None))
            continue
        both = kind in ("hanging", "thighs", "lap", "hips", "crossed") or gen.uniform() < 0.3
        pose = base.everyday_pose(kind, arms="both" if both else arm, rng=gen)
        if not both:
            pose = _combine(pose, rest_other, _other(arm))
        move()
        script.append(Segment("rest", float(gen.uniform(2.0, 6.0)), pose=pose))
        labels.append((case, None if both else arm, None, None))
    move()
    script.append(Segment("rest", float(gen.uniform(1.0, 2.0)), pose=rest))
    labels.append((everyday[_rest_kind(base)], None, None, None))

    rate = float(gen.uniform(15.0, 30.0))
    stream, _ = scripted_stream(
        script,
        person=base,
        person_id=person_id,
        rate=rate,
        timing_jitter=float(gen.uniform(0.0, 0.2)),
        drop=float(gen.uniform(0.0, 0.08)),
        rng=gen,
    )
    cam_az = az + np.pi + gen.uniform(-0.7, 0.7)
    camera = np.asarray(base.position) + 2.5 * np.array([np.cos(cam_az), np.sin(cam_az), 0.0]) + [0, 0, 1.0]
    stream = add_tracker_noise(stream, camera=camera, noise=noise or TrackerNoise.draw(gen), rng=gen)

    bounds = np.concatenate([[0.0], np.cumsum([s.duration for s in script])])
    activities: list[Activity] = []
    for k, (what, side, aim, far) in enumerate(labels):
        if what == "move":
            continue
        start, stop = float(bounds[k]), float(bounds[k + 1])
        prev = activities[-1] if activities else None
        if prev is not None and prev.case == what and prev.arm == side and abs(prev.stop - start) < 1e-9:
            activities[-1] = Activity(what, prev.start, stop, side)  # a wave's strokes are one activity
            continue
        activities.append(Activity(what, start, stop, side, aim, far))
    return Session(stream, tuple(activities), base, redrawn)


def make_sessions(
    n_people: int, rng: np.random.Generator | int | None = None, **options: Any
) -> list[Session]:
    """``n_people`` sessions (:func:`make_session`), person ids ``"1"`` ... ``str(n_people)``."""
    gen = np.random.default_rng(rng)
    return [make_session(gen, person_id=str(k + 1), **options) for k in range(n_people)]


@dataclass
class CaseScore:
    """Counts for one case: true holds and those found (pointing), or minutes and false detections."""

    case: str
    holds: int = 0
    found: int = 0
    minutes: float = 0.0
    false: int = 0
    wrong_arm: int = 0
    split: int = 0

    @property
    def recall(self) -> float:
        """Share of the true holds found (NaN without holds)."""
        return self.found / self.holds if self.holds else float("nan")

    @property
    def false_per_minute(self) -> float:
        """False detections per minute of this activity (NaN without time)."""
        return self.false / self.minutes if self.minutes else float("nan")


@dataclass
class Evaluation:
    """The scores of :func:`score`: per case, and overall."""

    cases: dict[str, CaseScore]
    detections: int = 0
    true: int = 0
    wrong_arm: int = 0
    false: int = 0
    everyday_minutes: float = 0.0
    by_distance: dict[str, CaseScore] = field(default_factory=dict)
    redrawn: int = 0
    split: int = 0  #: false detections that are a second gesture within one true hold

    @property
    def holds(self) -> int:
        """True pointing holds over every case."""
        return sum(c.holds for c in self.cases.values())

    @property
    def recall(self) -> float:
        """Share of all true holds found (NaN without holds)."""
        return self.true / self.holds if self.holds else float("nan")

    @property
    def precision(self) -> float:
        """Share of the detections that are true (NaN without detections)."""
        return self.true / self.detections if self.detections else float("nan")

    @property
    def false_per_minute(self) -> float:
        """False and wrong-arm detections per minute of everyday (not pointing) time."""
        bad = self.false + self.wrong_arm
        return bad / self.everyday_minutes if self.everyday_minutes else float("nan")

    def recall_of(self, prefix: str) -> float:
        """Recall over the cases whose name starts with ``prefix`` (``"floor"``: both floor cases)."""
        rows = [c for name, c in self.cases.items() if name.startswith(prefix)]
        holds = sum(c.holds for c in rows)
        return sum(c.found for c in rows) / holds if holds else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the totals and one row per case."""

        def row(c: CaseScore) -> dict[str, Any]:
            return {
                "holds": c.holds,
                "found": c.found,
                "minutes": round(c.minutes, 3),
                "false": c.false,
                "wrong_arm": c.wrong_arm,
                "split": c.split,
            }

        return {
            "detections": self.detections,
            "true": self.true,
            "false": self.false,
            "split": self.split,
            "wrong_arm": self.wrong_arm,
            "holds": self.holds,
            "recall": round(self.recall, 4),
            "precision": round(self.precision, 4),
            "false_per_minute": round(self.false_per_minute, 4),
            "everyday_minutes": round(self.everyday_minutes, 3),
            "cases": {k: row(c) for k, c in self.cases.items()},
            "floor_by_distance": {k: row(c) for k, c in self.by_distance.items()},
            "redrawn_pointing_poses": self.redrawn,
        }


_DISTANCE_BINS = ((0.5, 1.0), (1.0, 1.5), (1.5, 2.0), (2.0, 2.5))


def score(sessions: Sequence[Session], detections: Sequence[Sequence[PointingGesture]]) -> Evaluation:
    """Score each session's detected gestures against what its person did (module docstring)."""
    if len(sessions) != len(detections):
        raise InputError(f"expected detections for {len(sessions)} sessions, got {len(detections)}")
    cases = {c: CaseScore(c) for c in (*POSITIVES, *NEGATIVES)}
    bins = {f"floor {a:.1f}-{b:.1f} m": CaseScore(f"floor {a:.1f}-{b:.1f} m") for a, b in _DISTANCE_BINS}
    ev = Evaluation(cases, by_distance=bins, redrawn=sum(s.redrawn for s in sessions))
    for session, found in zip(sessions, detections, strict=True):
        holds = [a for a in session.activities if a.pointing]
        matched: set[int] = set()
        for a in session.activities:
            if a.pointing:
                cases[a.case].holds += 1
                if a.case.startswith("floor") and a.distance is not None:
                    bins[_bin_of(a.distance)].holds += 1
            else:
                cases[a.case].minutes += (a.stop - a.start) / 60.0
                ev.everyday_minutes += (a.stop - a.start) / 60.0
        for g in found:
            ev.detections += 1
            during = [k for k, h in enumerate(holds) if h.start <= g.fired <= h.stop + _HOLD_SLACK]
            arm_ok = [k for k in during if holds[k].arm == g.arm]
            same = [k for k in arm_ok if k not in matched]
            if arm_ok and not same:
                # A second gesture within one true hold (the tracker lost the arm for longer than the
                # recogniser bridges): false, but not charged to an everyday posture.
                ev.false += 1
                ev.split += 1
                cases[holds[arm_ok[0]].case].split += 1
                continue
            if same:
                k = same[0]
                matched.add(k)
                ev.true += 1
                cases[holds[k].case].found += 1
                distance = holds[k].distance
                if holds[k].case.startswith("floor") and distance is not None:
                    bins[_bin_of(distance)].found += 1
                continue
            if during and all(holds[k].arm != g.arm for k in during):
                ev.wrong_arm += 1
                cases[holds[during[0]].case].wrong_arm += 1
                continue
            ev.false += 1
            cases[_activity_at(session, g.fired)].false += 1
    return ev


def _bin_of(distance: float) -> str:
    for a, b in _DISTANCE_BINS:
        if distance < b or b == _DISTANCE_BINS[-1][1]:
            return f"floor {a:.1f}-{b:.1f} m"
    raise AssertionError("unreachable")  # pragma: no cover


def _activity_at(session: Session, t: float) -> str:
    """The activity going on at ``t``: the last one started before it.

    The move after an activity counts to it; after pointing, to the everyday activity that follows.
    """
    best = session.activities[0]
    for a in session.activities:
        if a.start <= t + 1e-9:
            best = a
    if best.pointing:  # fired after a hold's slack, on the way back: charge the next everyday activity
        later = [a for a in session.activities if a.start > best.start and not a.pointing]
        return later[0].case if later else best.case
    return best.case


def evaluate(
    config: GestureConfig | None = None,
    *,
    n_people: int = 60,
    rng: np.random.Generator | int | None = None,
    sessions: Iterable[Session] | None = None,
) -> Evaluation:
    """Run the recogniser over sessions and :func:`score` it.

    ``config`` defaults to the default recogniser; the sessions are ``n_people`` new ones drawn from
    ``rng``, or the given ``sessions``.
    """
    chosen = list(sessions) if sessions is not None else make_sessions(n_people, rng)
    rec = GestureRecognizer(config)
    return score(chosen, [rec.detect(s.stream) for s in chosen])
