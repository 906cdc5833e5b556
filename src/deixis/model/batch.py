"""Batched geometry the error models share: many postures' joints, their rays' angles, body frames.

Every model of the family (:mod:`deixis.model.base`) fits and scores batches: ``joints`` maps each
:class:`~deixis.skeleton.Joint` to an array of shape ``(n, 3)`` (one row per posture), candidates are
points of shape ``(n, m, 3)`` (per posture) or ``(m, 3)`` (shared). One pose is a batch of one
(:func:`joints_of_pose`). Conventions: :mod:`deixis.geometry`.

Body-centred frame (:func:`body_frames`)
    Origin at the head (the ``origin`` joint); ``up`` the world's up; ``right`` the horizontal
    component of ``right_shoulder - left_shoulder``; ``forward = up x right``. It turns with the
    person, so a model that uses it does not depend on where the sensor is.
Direction features (:func:`direction_features`)
    The candidate's unit direction from the origin in that frame, ``(f, r, v)`` (forward, right, up
    components), and every monomial of ``(r, v)`` up to ``degree``: ``1, r, v, r^2, r v, v^2, ...``.
    Polynomials of the components of a unit vector span the same space as real spherical harmonics of
    the same degree, without wrap-around at +-180 degrees of azimuth.
Training rows (:func:`training_rows`, :func:`left_out`)
    A row is used for fitting when its target is in front of the hand of every ray, its angles are
    finite and (optionally) no angle exceeds ``max_error_deg``; :func:`left_out` says how many rows
    each reason removed, so that "too few trials" errors can say why.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import Frame, hand_frames
from deixis.geometry.rays import MIN_RAY_LENGTH, RaySpec, as_points, unit
from deixis.skeleton.joints import Joint, arm_joint
from deixis.skeleton.pose import Pose

__all__ = [
    "BODY_FRAME_JOINTS",
    "JointArrays",
    "body_frames",
    "check_alpha",
    "check_error_bound",
    "check_fit_inputs",
    "check_origin",
    "check_ray",
    "check_ray_params",
    "direction_features",
    "joint_positions",
    "joints_of_pose",
    "left_out",
    "n_features",
    "ray_angles",
    "ray_joints",
    "ray_tuple",
    "ridge",
    "row_labels",
    "training_rows",
]

#: Joint positions of a batch of postures: joint -> array of shape (n_poses, 3).
JointArrays = Mapping[Joint, NDArray[np.float64]]

#: The joints :func:`body_frames` reads besides its origin.
BODY_FRAME_JOINTS = (Joint.RIGHT_SHOULDER, Joint.LEFT_SHOULDER)


def joints_of_pose(pose: Pose) -> dict[Joint, NDArray[np.float64]]:
    """A single :class:`Pose` as a batch of one: joint -> ``(1, 3)``."""
    return {j: np.asarray(p, dtype=np.float64)[None, :] for j, p in pose.joints.items()}


def joint_positions(joints: JointArrays, name: str, arm: str) -> NDArray[np.float64]:
    """Positions ``(n, 3)`` of joint ``name`` for ``arm``; :class:`InputError` naming it when missing."""
    joint = arm_joint(name, arm)
    if joint not in joints:
        raise InputError(
            f"joint {joint.value!r} is missing (have: {', '.join(sorted(j.value for j in joints)) or 'none'})"
        )
    return np.asarray(joints[joint], dtype=np.float64).reshape(-1, 3)


def ray_joints(rays: Sequence[str], arm: str) -> frozenset[Joint]:
    """The joints the ``rays`` read for ``arm`` (both ends of each)."""
    out: set[Joint] = set()
    for name in rays:
        spec = RaySpec.parse(name)
        out.add(arm_joint(spec.from_joint, arm))
        out.add(arm_joint(spec.to_joint, arm))
    return frozenset(out)


def body_frames(
    joints: JointArrays, up: ArrayLike = (0.0, 0.0, 1.0), *, origin: str = "head"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Body-centred frames of a batch of postures: ``(origins (n, 3), body2world (n, 3, 3))``.

    The rotation's columns are forward, right, up (see the module docstring). Needs both shoulders
    and the ``origin`` joint.
    """
    u = unit(up, "up vector")
    o = joint_positions(joints, origin, "right")
    right = joint_positions(joints, "right_shoulder", "right") - joint_positions(
        joints, "left_shoulder", "right"
    )
    right = right - (right @ u)[:, None] * u
    norm = np.linalg.norm(right, axis=1)
    if np.any(norm < 1e-6):
        raise GeometryError("the shoulders are on one vertical line: cannot tell the body's facing")
    right = right / norm[:, None]
    forward = np.cross(np.broadcast_to(u, right.shape), right)
    rot = np.stack([forward, right, np.broadcast_to(u, right.shape)], axis=-1)
    return o, rot


def n_features(degree: int) -> int:
    """Number of features of :func:`direction_features` for ``degree``."""
    return (degree + 1) * (degree + 2) // 2


def direction_features(
    origins: NDArray[np.float64], body2world: NDArray[np.float64], points: ArrayLike, degree: int
) -> NDArray[np.float64]:
    """Features ``(n, m, n_features)`` of points ``(n, m, 3)`` (or ``(m, 3)``, shared) per posture.

    ``1, r, v, r^2, r v, v^2, ...``: monomials of the right and up components of the unit direction
    from each posture's origin, in its body frame.
    """
    if degree < 0:
        raise InputError(f"degree must be >= 0, got {degree}")
    p = as_points(points)
    if p.ndim == 2:
        p = np.broadcast_to(p, (origins.shape[0], *p.shape))
    v = p - origins[:, None, :]
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    v = v / np.where(norm > 1e-12, norm, 1.0)
    local = np.einsum("nmj,njk->nmk", v, body2world)  # forward, right, up components
    base = [local[..., 1], local[..., 2]]
    cols = [np.ones(local.shape[:-1])]
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(2), d):
            cols.append(np.prod([base[i] for i in combo], axis=0))
    return np.stack(cols, axis=-1)


def ray_angles(
    joints: JointArrays,
    rays: Sequence[str],
    points: ArrayLike,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    arm: str = "right",
    frame: Frame = "gravity",
    sensor_z: ArrayLike = (0.0, 0.0, 1.0),
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Angles of points in the hand frames of several rays, batched over postures.

    Parameters
    ----------
    joints : mapping of Joint to array of shape (n, 3)
    rays : sequence of str
        Ray names (``elbow-hand``, ``head-index``, ``shoulder-index``...).
    points : array-like of shape (n, m, 3) or (m, 3)
        Candidates per posture (or shared).
    frame, sensor_z
        The hand frame construction (:func:`deixis.geometry.hand_frames`).

    Returns
    -------
    angles : ndarray of shape (n, m, 2 * n_rays)
        ``(theta, psi)`` of every ray, stacked in ``rays`` order, radians.
    front : ndarray of shape (n, m)
        True where the point is in front of the hand for every ray (and every ray is non-degenerate).
    """
    p = as_points(points)
    out = []
    front = None
    for name in rays:
        rs = RaySpec.parse(name)
        start = joint_positions(joints, rs.from_joint, arm)
        origin = joint_positions(joints, rs.to_joint, arm)
        d = origin - start
        length = np.linalg.norm(d, axis=1)
        ok = length >= MIN_RAY_LENGTH
        d = np.where(ok[:, None], d, np.array([1.0, 0.0, 0.0]))
        rot = hand_frames(d, up, frame=frame, sensor_z=sensor_z)
        pts = p if p.ndim == 3 else np.broadcast_to(p, (origin.shape[0], *p.shape))
        a, f = angles_from_points(pts, origin, rot)
        f = f & ok[:, None]
        out.append(a)
        front = f if front is None else front & f
    if front is None:
        raise InputError("no rays given")
    return np.concatenate(out, axis=-1), front


def ridge(x: NDArray[np.float64], y: NDArray[np.float64], alpha: float) -> NDArray[np.float64]:
    """Ridge coefficients ``(n_features, n_outputs)``; the first (constant) feature is not penalised."""
    p = x.shape[1]
    pen = np.eye(p) * alpha * x.shape[0]
    pen[0, 0] = 0.0
    try:
        coef: NDArray[np.float64] = np.linalg.solve(x.T @ x + pen, x.T @ y)
    except np.linalg.LinAlgError:
        coef = np.linalg.lstsq(x.T @ x + pen, x.T @ y, rcond=None)[0]
    return coef


def training_rows(
    angles: NDArray[np.float64], front: NDArray[np.bool_], max_error_deg: float | None
) -> NDArray[np.bool_]:
    """Rows usable for fitting: finite, in front of the hand, and (optionally) error within a bound."""
    ok: NDArray[np.bool_] = front & np.all(np.isfinite(angles), axis=-1)
    if max_error_deg is not None:
        ok &= np.all(np.abs(angles) <= np.deg2rad(max_error_deg), axis=-1)
    return ok


def left_out(angles: NDArray[np.float64], front: NDArray[np.bool_], max_error_deg: float | None) -> str:
    """Why rows are not :func:`training_rows`, as text: ``"12 of 450 rows left out: 2 with ..."``.

    Empty when every row is used. Each row is counted under its first reason: the target behind the
    hand (or a ray whose two joints coincide), then non-finite angles, then an error above the bound.
    """
    n = int(front.shape[0])
    finite = np.all(np.isfinite(angles), axis=-1)
    behind = ~front
    not_finite = front & ~finite
    too_far = np.zeros(n, dtype=bool)
    if max_error_deg is not None:
        with np.errstate(invalid="ignore"):
            too_far = front & finite & ~np.all(np.abs(angles) <= np.deg2rad(max_error_deg), axis=-1)
    parts = [
        (int(behind.sum()), "with the target behind the hand"),
        (int(not_finite.sum()), "with non-finite angles"),
        (
            int(too_far.sum()),
            f"with an error above max_error_deg={max_error_deg:g} degrees" if max_error_deg else "",
        ),
    ]
    parts = [(k, why) for k, why in parts if k]
    total = sum(k for k, _ in parts)
    if not total:
        return ""
    return f"{total} of {n} rows left out: " + ", ".join(f"{k} {why}" for k, why in parts)


def row_labels(values: ArrayLike, n: int, what: str) -> NDArray[np.str_]:
    """``values`` as ``n`` text labels (one per row); :class:`InputError` naming ``what`` otherwise."""
    labels = np.asarray(values).astype(str)
    if labels.shape != (n,):
        raise InputError(f"expected {n} {what} (one per row), got shape {labels.shape}")
    return labels


def check_fit_inputs(
    joints: Any, targets: ArrayLike, *, model: str = "model", hint: str = ""
) -> tuple[dict[Joint, NDArray[np.float64]], NDArray[np.float64]]:
    """Validate what every model's ``fit`` takes: joints ``(n, 3)`` per joint and targets ``(n, 3)``."""
    if not isinstance(joints, Mapping):
        raise InputError(
            f"{model}.fit takes joints (a mapping of joint to positions of shape (n, 3)) and targets of "
            f"shape (n, 3), got {type(joints).__name__}{hint}"
        )
    t = as_points(targets, "targets").reshape(-1, 3)
    if not np.all(np.isfinite(t)):
        raise InputError(
            f"targets row {int(np.flatnonzero(~np.all(np.isfinite(t), axis=1))[0])} is not finite"
        )
    js = {}
    for j, p in joints.items():
        joint = j if isinstance(j, Joint) else Joint(str(j))
        arr = np.asarray(p, dtype=np.float64)
        if arr.shape != t.shape:
            raise InputError(
                f"joint {joint.value!r}: expected shape {t.shape} like the targets, got {arr.shape}"
            )
        js[joint] = arr
    return js, t


def check_ray(name: str, ray: object) -> str:
    """The canonical name of ``ray`` (the hyper-parameter ``name``), whose two joints must be known."""
    if not isinstance(ray, str):
        raise InputError(f"{name} must be a ray name such as 'head-hand', got {ray!r}")
    try:
        spec = RaySpec.parse(ray)
        ray_joints([ray], "right")
    except InputError as err:
        raise InputError(f"{name} {ray!r}: {err}") from None
    return spec.name


def ray_tuple(rays: object) -> tuple[str, ...]:
    """The ``rays`` hyper-parameter as a multi-ray model stores it: a tuple (a lone name is one ray).

    Anything else is kept as given, and refused by :func:`check_ray_params` when the model is fitted.
    """
    if isinstance(rays, str):
        return (rays,)
    if isinstance(rays, Sequence):
        return tuple(rays)
    return rays  # type: ignore[return-value]


def check_ray_params(
    what: str, rays: Sequence[str], degree: object, max_degree: int, shrinkage: object
) -> None:
    """Validate what the multi-ray models share; ``what`` names the model in the message.

    At least one ray, all distinct, an integer degree in ``0..max_degree`` and a shrinkage in [0, 1].
    """
    if isinstance(rays, str) or not isinstance(rays, Sequence):
        raise InputError(f"{what} takes a sequence of ray names, got {rays!r}")
    if not rays:
        raise InputError(f"{what} needs at least one ray")
    names = [check_ray("rays", r) for r in rays]
    if len(set(names)) != len(names):
        raise InputError(f"rays must be distinct, got {names}")
    if not isinstance(degree, int) or isinstance(degree, bool) or not 0 <= degree <= max_degree:
        raise InputError(f"degree must be an integer in 0..{max_degree}, got {degree!r}")
    if not isinstance(shrinkage, int | float) or not 0 <= shrinkage <= 1:
        raise InputError(f"shrinkage must be in [0, 1], got {shrinkage!r}")


def check_error_bound(max_error_deg: object) -> None:
    """``max_error_deg`` must be None or a number of degrees in (0, 180]."""
    if max_error_deg is None:
        return
    if isinstance(max_error_deg, bool) or not isinstance(max_error_deg, int | float):
        raise InputError(f"max_error_deg must be a number of degrees or None, got {max_error_deg!r}")
    if not 0 < max_error_deg <= 180:
        raise InputError(f"max_error_deg must be in (0, 180] degrees, got {max_error_deg!r}")


def check_origin(origin: object) -> Joint:
    """The body frame's ``origin`` joint, or :class:`InputError`."""
    if not isinstance(origin, str):
        raise InputError(f"origin must be a joint name, got {origin!r}")
    return arm_joint(origin, "right")


def check_alpha(name: str, alpha: object) -> None:
    """A ridge penalty: a finite number >= 0."""
    if (
        isinstance(alpha, bool)
        or not isinstance(alpha, int | float)
        or not (np.isfinite(alpha) and alpha >= 0)
    ):
        raise InputError(f"{name} must be a finite number >= 0, got {alpha!r}")
