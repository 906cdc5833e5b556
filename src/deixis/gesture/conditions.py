"""The per-frame evidence for "this arm is pointing" (paper Sec. 3.2 and the extra conditions).

All functions are batched over frames: joint positions of shape ``(n_frames, 3)`` (NaN where missing)
give features of shape ``(n_frames,)``. Frames and angles follow :mod:`deixis.geometry`.
:func:`pointing_evidence` applies the conditions to one pose and says which arm, if any, is in a
pointing posture, and why (or why not).

Features
--------
``forearm_angle``
    Angle (radians, in ``[0, pi/2]``) between the forearm (elbow -> hand) and the vertical *axis*:
    0 for a forearm hanging down or raised straight up, pi/2 for a horizontal one. The paper's first
    condition is ``forearm_angle > phi_g``.
``elbow_angle``
    The interior angle at the elbow between the upper arm and the forearm: pi for a straight arm,
    about pi/2 for a forearm at right angles to the upper arm (arms crossed, hands on the hips).
``hand_offset``
    Horizontal distance of the hand from the body's vertical axis (through the mid-shoulder point, or
    the neck, spine or pelvis when a shoulder is missing), divided by the arm's length
    ``|shoulder - elbow| + |elbow - hand|`` of that frame: about 0.1-0.3 with the hands in the lap,
    the arms crossed or a hand at the face, 0.6-1 with the arm reaching out.
``hand_drop``
    How far the hand is *below* the shoulder, as a share of the arm's length (negative above): about
    1 for a hanging arm, 0.6-0.8 with the hands in the lap, near 0 when pointing at eye height, up to
    0.9 when pointing at the floor near one's feet.
``hand_reach``
    Horizontal distance of the hand from its own shoulder, in arm lengths: below about 0.35 for an
    arm hanging (even with the elbow relaxed), 0.45-1 for an arm raised to point, also steeply down.
``thigh_distance``
    Distance of the hand from the nearest hip -> knee segment (either leg), in arm lengths: about 0.2
    for a hand resting on the thigh or the knee (the palm's centre lies a thigh's half-thickness
    above the bone; a depth tracker that lifts the joints to the body's surface gives less), 0.3 and
    more for a hand held clear of the legs. NaN for trackers without hips and knees.

A feature whose joints are missing in a frame is NaN there, and a condition on a NaN feature is not
evaluated (it passes): a tracker without shoulders still gets the paper's test.

Conditions
----------
:func:`condition_checks` evaluates each condition of a :class:`~deixis.gesture.GestureConfig`
(thresholds ``None`` are off) by name; a frame is in a pointing posture when all pass:

``forearm``
    The paper's ``forearm_angle > phi_g``, or, for a straight arm (``elbow_angle >=
    straight_elbow_angle``) raised away from hanging (``hand_reach >= min_steep_reach``), the
    forearm more than ``phi_steep`` from vertical: pointing steeply down at the floor nearby.
``elbow``
    ``elbow_angle >= min_elbow_angle``: the arm is extended (not crossed, on the hips, at the face,
    holding a phone).
``offset``
    ``hand_offset >= min_hand_offset`` (``min_straight_offset`` for straight arms): the hand is away
    from the body's axis (not in the lap, not crossed in front).
``thigh``
    ``thigh_distance >= min_thigh_distance``: the hand is not resting on a thigh or a knee.
``drop``
    ``hand_drop <= max_hand_drop``: the hand is not hanging low. Where the thigh condition can be
    evaluated it replaces this one for straight arms (which may point at the floor), so ``drop``
    only applies to bent arms there, and to every arm of a tracker without hips and knees.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import InputError
from deixis.gesture.config import GestureConfig
from deixis.skeleton.joints import ARMS, Joint

if TYPE_CHECKING:
    from deixis.skeleton.pose import Pose

__all__ = [
    "BODY_AXIS_JOINTS",
    "CONDITIONS",
    "ArmEvidence",
    "PoseEvidence",
    "arm_features",
    "arm_joints",
    "body_axis_point",
    "condition_checks",
    "pointing_evidence",
    "segment_distance",
    "thigh_segments",
]

#: The per-frame conditions, in the order they are checked and reported.
CONDITIONS = ("forearm", "elbow", "offset", "thigh", "drop")

#: Joints on the body's vertical axis, in order of preference, for :func:`body_axis_point`.
BODY_AXIS_JOINTS = (
    Joint.NECK,
    Joint.SPINE_SHOULDER,
    Joint.SPINE_CHEST,
    Joint.TORSO,
    Joint.SPINE_NAVEL,
    Joint.PELVIS,
    Joint.HEAD,
)

Array = NDArray[np.float64]


def body_axis_point(joints: Mapping[Joint, Array], n_frames: int) -> Array:
    """A point on the body's vertical axis per frame, ``(n_frames, 3)``.

    Mid-shoulders, else the first of :data:`BODY_AXIS_JOINTS` present, else mid-hips; NaN when none is.
    """
    out = np.full((n_frames, 3), np.nan)
    candidates: list[Array] = []
    ls, rs = joints.get(Joint.LEFT_SHOULDER), joints.get(Joint.RIGHT_SHOULDER)
    if ls is not None and rs is not None:
        candidates.append(0.5 * (ls + rs))
    candidates += [joints[j] for j in BODY_AXIS_JOINTS if j in joints]
    lh, rh = joints.get(Joint.LEFT_HIP), joints.get(Joint.RIGHT_HIP)
    if lh is not None and rh is not None:
        candidates.append(0.5 * (lh + rh))
    for c in candidates:
        fill = np.isnan(out[:, 0]) & ~np.isnan(c[:, 0])
        out[fill] = c[fill]
    return out


def _norm(v: Array) -> Array:
    out: Array = np.linalg.norm(v, axis=-1)
    return out


def segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance of each point ``p`` from the segment ``a``-``b`` (all ``(n, 3)``, or broadcast)."""
    ab = b - a
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    out: Array = np.linalg.norm(p - (a + s[:, None] * ab), axis=-1)
    return out


def thigh_segments(joints: Mapping[Joint, Array], n_frames: int) -> list[tuple[Array, Array]]:
    """The hip -> knee segments ``(hip, knee)`` of both legs that the tracker gives (``(n_frames, 3)``)."""
    out = []
    for side in ("left", "right"):
        hip, knee = joints.get(Joint(f"{side}_hip")), joints.get(Joint(f"{side}_knee"))
        if hip is not None and knee is not None:
            out.append((hip, knee))
    return out


def arm_features(
    elbow: Array,
    hand: Array,
    shoulder: Array,
    body: Array,
    up: Array,
    thighs: Sequence[tuple[Array, Array]] = (),
) -> dict[str, Array]:
    """The features of the module docstring for one arm; each of shape ``(n_frames,)``.

    Parameters
    ----------
    elbow, hand, shoulder, body : ndarray of shape (n_frames, 3)
        The arm's joints and a point on the body's axis (:func:`body_axis_point`); NaN where missing.
    up : ndarray of shape (3,)
        Unit up vector of the frame.
    thighs : sequence of (hip, knee) ndarrays of shape (n_frames, 3)
        The legs' hip -> knee segments (:func:`thigh_segments`); none: ``thigh_distance`` is NaN.
    """
    forearm = hand - elbow
    with np.errstate(invalid="ignore", divide="ignore"):
        f_len = _norm(forearm)
        cos_v = np.abs(forearm @ up) / f_len
        forearm_angle = np.arccos(np.clip(cos_v, 0.0, 1.0))
        upper = elbow - shoulder
        u_len = _norm(upper)
        cos_e = np.sum(-upper * forearm, axis=-1) / (u_len * f_len)
        elbow_angle = np.arccos(np.clip(cos_e, -1.0, 1.0))
        arm_len = u_len + f_len
        rel = hand - body
        horiz = rel - (rel @ up)[:, None] * up
        hand_offset = _norm(horiz) / arm_len
        hand_drop = ((shoulder - hand) @ up) / arm_len
        own = hand - shoulder
        hand_reach = _norm(own - (own @ up)[:, None] * up) / arm_len
        thigh = np.full(hand.shape[0], np.nan)
        for hip, knee in thighs:
            d = segment_distance(hand, hip, knee)
            thigh = np.fmin(thigh, d)
        thigh_distance = thigh / arm_len
    degenerate = ~(f_len > 1e-6)
    forearm_angle = np.where(degenerate, np.nan, forearm_angle)
    elbow_angle = np.where(degenerate | ~(u_len > 1e-6), np.nan, elbow_angle)
    return {
        "forearm_angle": forearm_angle,
        "elbow_angle": elbow_angle,
        "hand_offset": hand_offset,
        "hand_drop": hand_drop,
        "hand_reach": hand_reach,
        "thigh_distance": thigh_distance,
    }


def arm_joints(joints: Mapping[Joint, Array], arm: str, n_frames: int) -> tuple[Array, Array, Array] | None:
    """``(elbow, hand, shoulder)`` of ``arm``, each ``(n_frames, 3)``; None without an elbow or a hand.

    The wrist stands in for a missing hand (per frame); the shoulder is NaN when absent.
    """
    elbow = joints.get(Joint(f"{arm}_elbow"))
    hand = joints.get(Joint(f"{arm}_hand"))
    wrist = joints.get(Joint(f"{arm}_wrist"))
    if hand is None:
        hand = wrist
    elif wrist is not None:
        hand = np.where(np.isnan(hand[:, :1]), wrist, hand)
    if elbow is None or hand is None:
        return None
    shoulder = joints.get(Joint(f"{arm}_shoulder"), np.full((n_frames, 3), np.nan))
    return elbow, hand, shoulder


def condition_checks(features: Mapping[str, Array], config: GestureConfig) -> dict[str, NDArray[np.bool_]]:
    """Each condition of :data:`CONDITIONS` per frame (True: passes), for ``config``'s thresholds.

    A condition that is switched off, or whose feature is NaN in a frame, passes (module docstring).
    """
    cfg = config
    fa, el = features["forearm_angle"], features["elbow_angle"]
    straight = el >= cfg.straight_elbow_angle
    raised = fa > cfg.phi_g
    if cfg.phi_steep is not None:
        raised = raised | ((fa > cfg.phi_steep) & straight & (features["hand_reach"] >= cfg.min_steep_reach))

    def at_least(name: str, threshold: float | None) -> NDArray[np.bool_]:
        f = features[name]
        out: NDArray[np.bool_] = (
            np.ones(f.shape, dtype=bool) if threshold is None else np.isnan(f) | (f >= threshold)
        )
        return out

    thigh = features["thigh_distance"]
    drop_ok: NDArray[np.bool_] = np.ones(fa.shape, dtype=bool)
    if cfg.max_hand_drop is not None:
        applies = np.isnan(thigh) | (cfg.min_thigh_distance is None) | ~straight
        drop = features["hand_drop"]
        drop_ok = ~applies | np.isnan(drop) | (drop <= cfg.max_hand_drop)
    offset = np.where(
        straight,
        at_least("hand_offset", cfg.min_straight_offset),
        at_least("hand_offset", cfg.min_hand_offset),
    )
    return {
        "forearm": raised,
        "elbow": at_least("elbow_angle", cfg.min_elbow_angle),
        "offset": offset,
        "thigh": at_least("thigh_distance", cfg.min_thigh_distance),
        "drop": drop_ok,
    }


def _why(name: str, f: Mapping[str, float], cfg: GestureConfig) -> str:
    """One line: why condition ``name`` failed for the features ``f`` of one frame."""
    deg = np.rad2deg
    if name == "forearm":
        text = (
            f"forearm {deg(f['forearm_angle']):.0f}° from vertical, not more than phi_g {deg(cfg.phi_g):.0f}°"
        )
        if cfg.phi_steep is not None:
            text += (
                f", nor a straight arm raised {deg(cfg.phi_steep):.0f}° (elbow "
                f"{deg(f['elbow_angle']):.0f}°, reach {f['hand_reach']:.2f})"
            )
        return text
    if name == "elbow":
        assert cfg.min_elbow_angle is not None
        return f"elbow bent to {deg(f['elbow_angle']):.0f}° (< {deg(cfg.min_elbow_angle):.0f}°)"
    if name == "offset":
        least = (
            cfg.min_straight_offset if f["elbow_angle"] >= cfg.straight_elbow_angle else cfg.min_hand_offset
        )
        return f"hand {f['hand_offset']:.2f} arm lengths from the body's axis (< {least})"
    if name == "thigh":
        d = f["thigh_distance"]
        return f"hand {d:.2f} arm lengths from a thigh (< {cfg.min_thigh_distance}): resting on it"
    return f"hand {f['hand_drop']:.2f} arm lengths below the shoulder (> {cfg.max_hand_drop})"


@dataclass(frozen=True)
class ArmEvidence:
    """Whether one arm of one pose is in a pointing posture, by the per-frame conditions.

    Stillness over ``hold_time`` is the recogniser's, not part of this.

    Attributes
    ----------
    arm : str
    pointing : bool
        Every condition passes.
    features : dict of str to float
        The features of :func:`arm_features` (radians, arm lengths); NaN where not available.
    failed : tuple of str
        The conditions (:data:`CONDITIONS`) that failed, or ``("joints",)`` without elbow and hand.
    reasons : tuple of str
        One human-readable line per failed condition.
    """

    arm: str
    pointing: bool
    features: dict[str, float]
    failed: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (angles in degrees, ``*_deg``; NaN features as None)."""
        feats: dict[str, float | None] = {}
        for k, v in self.features.items():
            key, val = (f"{k}_deg", float(np.rad2deg(v))) if k.endswith("angle") else (k, float(v))
            feats[key] = None if not np.isfinite(val) else round(val, 4)
        return {
            "arm": self.arm,
            "pointing": self.pointing,
            "failed": list(self.failed),
            "reasons": list(self.reasons),
            "features": feats,
        }


@dataclass(frozen=True)
class PoseEvidence:
    """:class:`ArmEvidence` for each arm of one pose; :attr:`arm` is the pointing arm, if any."""

    arms: tuple[ArmEvidence, ...]

    @property
    def pointing(self) -> bool:
        """Whether either arm is in a pointing posture."""
        return self.arm is not None

    @property
    def arm(self) -> str | None:
        """The arm in a pointing posture, or None when neither is.

        Of two, the one whose hand reaches further from its shoulder (raised further from hanging).
        """
        candidates = [a for a in self.arms if a.pointing]
        if not candidates:
            return None
        best = max(candidates, key=lambda a: np.nan_to_num(a.features["hand_reach"], nan=-1.0))
        return best.arm

    def evidence(self, arm: str) -> ArmEvidence:
        """The evidence of ``arm``."""
        for a in self.arms:
            if a.arm == arm:
                return a
        raise InputError(f"no evidence for arm {arm!r}; have {[a.arm for a in self.arms]}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the pointing arm (or None) and each arm's evidence."""
        return {"arm": self.arm, "arms": [a.to_dict() for a in self.arms]}


def pointing_evidence(pose: Pose, config: GestureConfig | None = None) -> PoseEvidence:
    """Which arm of ``pose``, if any, is in a pointing posture, with the reasons (module docstring).

    The single-frame part of the recogniser (:class:`~deixis.gesture.GestureRecognizer` uses the same
    conditions on every frame): gate a per-frame decision with it (a pose whose :attr:`PoseEvidence.arm`
    is None is "not pointing") and resolve the arm it names. ``config`` gives the thresholds (the
    recogniser's defaults when omitted) and the arms searched; ``pose.up`` is "up".
    """
    cfg = config if config is not None else GestureConfig()
    joints = {j: p[None, :] for j, p in pose.joints.items()}
    up = np.asarray(pose.up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    body = body_axis_point(joints, 1)
    thighs = thigh_segments(joints, 1)
    out: list[ArmEvidence] = []
    for arm in cfg.arms if cfg.arms else ARMS:
        parts = arm_joints(joints, arm, 1)
        if parts is None:
            out.append(ArmEvidence(arm, False, {}, ("joints",), (f"no {arm} elbow and hand (or wrist)",)))
            continue
        elbow, hand, shoulder = parts
        feats = {k: float(v[0]) for k, v in arm_features(elbow, hand, shoulder, body, up, thighs).items()}
        if not np.isfinite(feats["forearm_angle"]):
            out.append(ArmEvidence(arm, False, feats, ("joints",), (f"{arm} elbow and hand coincide",)))
            continue
        checks = condition_checks({k: np.array([v]) for k, v in feats.items()}, cfg)
        failed = tuple(name for name in CONDITIONS if not bool(checks[name][0]))
        out.append(ArmEvidence(arm, not failed, feats, failed, tuple(_why(n, feats, cfg) for n in failed)))
    return PoseEvidence(tuple(out))
