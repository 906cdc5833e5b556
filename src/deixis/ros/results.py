"""A resolution as typed ROS 2 messages (beyond the paper).

``deixis_msgs/PointingResult``, ``geometry_msgs/PointStamped`` and an RViz ``visualization_msgs/MarkerArray``.

Each builder takes a session's :class:`~deixis.ros.session.Resolved` (its JSON-able payload, the
node frame, the stamp, ``final``); every position is in the node frame, which is the messages'
``header.frame_id``, and the stamp is when the gesture fired.

The markers, in namespace ``deixis`` (one array per resolution, starting with a ``DELETEALL`` so
that the previous gesture's markers go):

===  ===================  =====================================================================
id   type                 what
===  ===================  =====================================================================
0    ``ARROW``            the pointing ray, from the hand past the farthest candidate
1    ``TRIANGLE_LIST``    the model's uncertainty cone around it (see :func:`cone_directions`)
2    ``TEXT_VIEW_FACING`` the question when ambiguous, else the decision, above the hand
10+  ``SPHERE``           each candidate at its scored position, grey (p = 0) to green (p = 1)
100+ ``TEXT_VIEW_FACING`` each candidate's label (or id) and probability, above it
===  ===================  =====================================================================

:func:`cone_directions` is plain numpy; the builders need ``cyclonedds`` (the ``ros`` extra).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.geometry.frames import FRAMES, hand_frames

if TYPE_CHECKING:
    from deixis.resolve.decide import ResolverConfig
    from deixis.ros.messages import MarkerArray, PointingResult, PointStamped
    from deixis.ros.session import Resolved

__all__ = [
    "MARKER_NAMESPACE",
    "cone_directions",
    "decision_code",
    "marker_array",
    "result_message",
    "target_message",
]

MARKER_NAMESPACE = "deixis"
_DECISIONS = {"none": 0, "unique": 1, "ambiguous": 2}  # PointingResult.DECISION_*
_GREY = np.array([0.55, 0.55, 0.55])
_GREEN = np.array([0.1, 0.85, 0.25])


def decision_code(decision: str | None) -> int:
    """``PointingResult.DECISION_*`` of a payload's decision (anything unknown is NONE)."""
    return _DECISIONS.get(str(decision), 0)


def cone_directions(
    direction: ArrayLike,
    up: ArrayLike,
    model: Any,
    *,
    k: float = 2.0,
    correction: bool = True,
    n: int = 24,
) -> NDArray[np.float64] | None:
    """Unit directions ``(n, 3)`` on the edge of the model's uncertainty cone around a ray.

    The cone holds the directions whose angular residual (theta, psi) in the model's hand frame
    (:mod:`deixis.geometry`) is within ``k`` standard deviations: ``r = mean + k L [cos a, sin a]``
    with ``covariance = L L^T``, ``mean`` the model's mean error when ``correction`` (else 0). For the
    Mahalanobis metric a candidate inside the cone has ``D <= k``. Needs a model with one ray's
    ``mean_`` (2,) and ``covariance_`` (2, 2) in radians (the paper's :class:`AngularErrorModel`);
    None for other models.
    """
    mean = np.asarray(getattr(model, "mean_", np.zeros(0)), dtype=np.float64)
    cov = np.asarray(getattr(model, "covariance_", np.zeros(0)), dtype=np.float64)
    frame = getattr(model, "frame", "gravity")
    if mean.shape != (2,) or cov.shape != (2, 2) or frame not in FRAMES:
        return None
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
        return None
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return None
    rot = hand_frames(direction, up, frame=frame)  # hand2world: columns are the hand axes
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    residual = k * (chol @ np.stack([np.cos(a), np.sin(a)]))  # (2, n)
    angles = residual + (mean[:, None] if correction else 0.0)
    angles = np.clip(angles, -1.4, 1.4)  # keep the cone in front of the hand (80 degrees)
    in_hand = np.stack([np.tan(angles[0]), np.tan(angles[1]), np.ones(n)], axis=1)
    out: NDArray[np.float64] = in_hand @ rot.T
    unit: NDArray[np.float64] = out / np.linalg.norm(out, axis=1, keepdims=True)
    return unit


def _header(res: Resolved) -> Any:
    from deixis.ros.messages import Header, time_from_ns

    return Header(stamp=time_from_ns(max(0, round(res.stamp * 1e9))), frame_id=res.frame or "")


def _xyz(value: Any) -> tuple[float, float, float] | None:
    if isinstance(value, list | tuple) and len(value) == 3:
        v = tuple(float(c) for c in value)
        if all(math.isfinite(c) for c in v):
            return (v[0], v[1], v[2])
    return None


def _ray(payload: dict[str, Any]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    ray = payload.get("ray")
    if not isinstance(ray, dict):
        return None
    origin, direction = _xyz(ray.get("origin")), _xyz(ray.get("direction"))
    if origin is None or direction is None or not np.linalg.norm(direction) > 0:
        return None
    d = np.asarray(direction)
    return np.asarray(origin), d / np.linalg.norm(d)


def result_message(res: Resolved) -> PointingResult:
    """The ``deixis_msgs/PointingResult`` of a resolution (``ros/deixis_msgs/msg/PointingResult.msg``)."""
    from deixis.ros.messages import Candidate, Point, PointingResult, Vector3

    p = res.payload
    nan = (math.nan, math.nan, math.nan)
    candidates = []
    for c in p.get("candidates") or []:
        distance = c.get("distance")
        candidates.append(
            Candidate(
                id=str(c.get("id", "")),
                label=str(c.get("label") or ""),
                distance=math.inf if distance is None else float(distance),
                probability=float(c.get("probability") or 0.0),
                position=Point(*(_xyz(c.get("position")) or nan)),
            )
        )
    ray = _ray(p)
    origin, direction = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) if ray is None else (tuple(ray[0]), tuple(ray[1]))
    return PointingResult(
        header=_header(res),
        person=str(p.get("person") or ""),
        arm=str(p.get("arm") or ""),
        decision=decision_code(p.get("decision")),
        target_id=str(p.get("target") or ""),
        candidates=candidates,
        probability_none=float(p.get("probability_none", 1.0)),
        question=str(p.get("question") or ""),
        ambiguous_ids=[str(i) for i in p.get("ambiguous") or []],
        ray_origin=Point(*origin),
        ray_direction=Vector3(*direction),
        final=bool(res.final),
        answered=bool(p.get("answered", False)),
        request=str(p.get("request") or ""),
        note=str(p.get("note") or ""),
    )


def target_message(res: Resolved) -> PointStamped | None:
    """The ``geometry_msgs/PointStamped`` of a unique target (its scored position), else None."""
    from deixis.ros.messages import Point, PointStamped

    p = res.payload
    if p.get("decision") != "unique" or not p.get("target"):
        return None
    for c in p.get("candidates") or []:
        if str(c.get("id")) == str(p["target"]):
            xyz = _xyz(c.get("position"))
            return None if xyz is None else PointStamped(header=_header(res), point=Point(*xyz))
    return None


def marker_array(
    res: Resolved,
    *,
    model: Any = None,
    up: ArrayLike = (0.0, 0.0, 1.0),
    resolver: ResolverConfig | None = None,
) -> MarkerArray:
    """The RViz markers of a resolution (module docstring).

    ``model`` and ``resolver`` give the cone (none without a model that has one); ``up`` places the texts
    above what they label.
    """
    from deixis.ros.messages import ColorRGBA, Marker, MarkerArray, Point, Vector3

    header = _header(res)
    p = res.payload
    up_vec = np.asarray(up, dtype=np.float64)
    up_vec = up_vec / np.linalg.norm(up_vec)
    markers = [Marker(header=header, ns=MARKER_NAMESPACE, action=Marker.DELETEALL)]

    def marker(id_: int, type_: int, colour: tuple[float, float, float, float], **kw: Any) -> Any:
        return Marker(header=header, ns=MARKER_NAMESPACE, id=id_, type=type_, color=ColorRGBA(*colour), **kw)

    def pt(v: ArrayLike) -> Any:
        x, y, z = (float(c) for c in np.asarray(v))
        return Point(x, y, z)

    ray = _ray(p)
    scored = []
    for c in p.get("candidates") or []:
        xyz = _xyz(c.get("position"))
        if xyz is not None:
            scored.append((c, np.asarray(xyz)))
    if ray is not None:
        origin, direction = ray
        reach = max([1.0, *(float(np.linalg.norm(xyz - origin)) for _, xyz in scored)])
        length = min(10.0, 1.1 * reach)
        tip = origin + length * direction
        markers.append(
            marker(
                0,
                Marker.ARROW,
                (0.2, 0.5, 1.0, 1.0),
                points=[pt(origin), pt(tip)],
                scale=Vector3(0.015, 0.04, 0.08),
            )
        )
        k = resolver.d_thresh if resolver is not None else 2.0
        correction = resolver.correction if resolver is not None else True
        edge = (
            None if model is None else cone_directions(direction, up_vec, model, k=k, correction=correction)
        )
        if edge is not None:
            ring = origin + length * edge
            triangles = []
            for i in range(len(ring)):
                triangles += [pt(origin), pt(ring[i]), pt(ring[(i + 1) % len(ring)])]
            markers.append(
                marker(
                    1,
                    Marker.TRIANGLE_LIST,
                    (1.0, 0.85, 0.2, 0.25),
                    points=triangles,
                    scale=Vector3(1.0, 1.0, 1.0),
                )
            )
        decision = str(p.get("decision"))
        text = str(p.get("question") or "") or (f"-> {p.get('target')}" if decision == "unique" else decision)
        markers.append(
            marker(
                2,
                Marker.TEXT_VIEW_FACING,
                (1.0, 1.0, 0.3, 1.0),
                pose=_at(origin + 0.3 * up_vec),
                scale=Vector3(0.0, 0.0, 0.08),
                text=text,
            )
        )
    for i, (c, pos) in enumerate(scored):
        prob = min(1.0, max(0.0, float(c.get("probability") or 0.0)))
        rgb = _GREY + prob * (_GREEN - _GREY)
        colour = (float(rgb[0]), float(rgb[1]), float(rgb[2]), 0.4 + 0.6 * prob)
        markers.append(marker(10 + i, Marker.SPHERE, colour, pose=_at(pos), scale=Vector3(0.08, 0.08, 0.08)))
        label = str(c.get("label") or c.get("id"))
        markers.append(
            marker(
                100 + i,
                Marker.TEXT_VIEW_FACING,
                (1.0, 1.0, 1.0, 1.0),
                pose=_at(pos + 0.1 * up_vec),
                scale=Vector3(0.0, 0.0, 0.05),
                text=f"{label} {prob:.2f}",
            )
        )
    return MarkerArray(markers=markers)


def _at(xyz: ArrayLike) -> Any:
    from deixis.ros.messages import Point, Pose

    x, y, z = (float(c) for c in np.asarray(xyz))
    return Pose(position=Point(x, y, z))
