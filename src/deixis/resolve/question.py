"""Clarification questions ("Did you mean the cup on the left or the bowl on the right?").

Candidates are named as the *person* sees them: by label when they have one, and by a spatial relation
in the person's own frame (their left/right, nearer/farther from them), computed from the pose: the
person's right is the horizontal direction ``forward × up`` where forward is from the head (or hand) to
the candidates' mean, made horizontal. Two candidates whose lateral offset exceeds their difference in
distance are told apart as left/right, else as nearer/farther. Three or more are ordered left to right.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import InputError
from deixis.geometry.rays import cross3
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = ["clarification_question", "describe_candidates"]


def _viewpoint(pose: Pose, arm: str) -> np.ndarray:
    for joint in (Joint.HEAD, Joint.NECK, Joint(f"{arm}_shoulder"), Joint(f"{arm}_hand")):
        if joint in pose.joints:
            return pose.joints[joint]
    raise InputError("cannot phrase a question: the pose has no head, neck, shoulder or hand")


def describe_candidates(
    labels: Sequence[str | None], positions: ArrayLike, pose: Pose, arm: str
) -> tuple[list[str], list[int]]:
    """Phrases naming each candidate (``"the cup on the left"``), aligned with the input, and their order.

    The order is the one in which to say them (left to right, or nearer first).
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = pos.shape[0]
    if n != len(labels):
        raise InputError(f"expected {n} labels, got {len(labels)}")
    up = pose.up
    eye = _viewpoint(pose, arm)
    rel = pos - eye
    up_f = up.tolist()
    forward = _horizontal(rel.sum(axis=0) / n, up)
    if _norm(forward) < 1e-9:
        forward = _horizontal(cross3(up_f, (1.0, 0.0, 0.0)), up)
        if _norm(forward) < 1e-9:
            forward = _horizontal(cross3(up_f, (0.0, 1.0, 0.0)), up)
    f_norm = _norm(forward)
    right = cross3([v / f_norm for v in forward], up_f)
    lateral = rel @ np.array(right)
    depth = np.linalg.norm(rel - (rel @ up)[:, None] * up, axis=1)
    nouns = [lab if lab else "one" for lab in labels]
    if n == 1:
        return [f"the {nouns[0]}"], [0]
    if n == 2 and abs(lateral[0] - lateral[1]) < abs(depth[0] - depth[1]):
        near = int(np.argmin(depth))
        words = ["farther away", "farther away"]
        words[near] = "nearer to you"
        return [f"the {nouns[i]} {words[i]}" for i in range(2)], [near, 1 - near]
    order = [int(i) for i in np.argsort(lateral, kind="stable")]
    rank = {idx: r for r, idx in enumerate(order)}
    phrases = []
    for i in range(n):
        if rank[i] == 0:
            where = "on the left"
        elif rank[i] == n - 1:
            where = "on the right"
        elif n == 3:
            where = "in the middle"
        else:
            where = f"{_ordinal(rank[i] + 1)} from the left"
        phrases.append(f"the {nouns[i]} {where}")
    return phrases, order


def _horizontal(v: ArrayLike, up: np.ndarray) -> tuple[float, float, float]:
    """``v`` with its component along the unit ``up`` removed."""
    v0, v1, v2 = np.asarray(v, dtype=np.float64).tolist()
    u0, u1, u2 = up.tolist()
    k = v0 * u0 + v1 * u1 + v2 * u2
    return (v0 - k * u0, v1 - k * u1, v2 - k * u2)


def _norm(v: tuple[float, float, float]) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _ordinal(k: int) -> str:
    return {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth"}.get(k, f"{k}th")


def clarification_question(labels: Sequence[str | None], positions: ArrayLike, pose: Pose, arm: str) -> str:
    """The question to ask, e.g. ``"Did you mean the cup on the left or the bowl on the right?"``."""
    phrases, order = describe_candidates(labels, positions, pose, arm)
    said = [phrases[i] for i in order]
    if len(said) == 1:
        return f"Did you mean {said[0]}?"
    return f"Did you mean {', '.join(said[:-1])} or {said[-1]}?"
