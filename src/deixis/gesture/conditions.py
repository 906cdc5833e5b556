"""The per-frame evidence for "this arm is pointing" (paper Sec. 3.2 and the extra conditions).

All functions are batched over frames: joint positions of shape ``(n_frames, 3)`` (NaN where missing)
give features of shape ``(n_frames,)``. Frames and angles follow :mod:`deixis.geometry`.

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
    ``|shoulder - elbow| + |elbow - hand|`` of that frame: about 0.3 with the hands on the thighs or at
    rest by the body, 0.6-1 with the arm reaching out.
``hand_drop``
    How far the hand is *below* the shoulder, as a share of the arm's length (negative above): about
    1 for a hanging arm, 0.6-0.8 with the hands in the lap, near 0 when pointing at eye height.

A feature whose joints are missing in a frame is NaN there, and a condition on a NaN feature is not
evaluated (it passes): a tracker without shoulders still gets the paper's test.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from deixis.skeleton.joints import Joint

__all__ = ["BODY_AXIS_JOINTS", "arm_features", "body_axis_point"]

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
    """A point on the body's vertical axis per frame ``(n_frames, 3)``: mid-shoulders, else the first of
    :data:`BODY_AXIS_JOINTS` present, else mid-hips; NaN when none is."""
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


def arm_features(
    elbow: Array,
    hand: Array,
    shoulder: Array,
    body: Array,
    up: Array,
) -> dict[str, Array]:
    """The features of the module docstring for one arm; each of shape ``(n_frames,)``.

    Parameters
    ----------
    elbow, hand, shoulder, body : ndarray of shape (n_frames, 3)
        The arm's joints and a point on the body's axis (:func:`body_axis_point`); NaN where missing.
    up : ndarray of shape (3,)
        Unit up vector of the frame.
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
    degenerate = ~(f_len > 1e-6)
    forearm_angle = np.where(degenerate, np.nan, forearm_angle)
    elbow_angle = np.where(degenerate | ~(u_len > 1e-6), np.nan, elbow_angle)
    return {
        "forearm_angle": forearm_angle,
        "elbow_angle": elbow_angle,
        "hand_offset": hand_offset,
        "hand_drop": hand_drop,
    }
