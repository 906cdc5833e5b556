"""Synthetic people: anthropometric skeletons that point at a target with chosen angular errors.

The world frame is z-up, metres (see :mod:`deixis.geometry`). A :class:`SyntheticPerson` stands (or
sits) at ``position`` (feet centre on the floor) facing ``facing``. :meth:`SyntheticPerson.point_at`
places the pointing arm so that each requested ray (``elbow-hand``, ``head-hand``) sees the target at
*exactly* the requested (theta, psi) error in its gravity-aligned hand frame: the errors a model learns
from such poses are the errors that were drawn. Segment lengths follow Drillis and Contini's fractions of
body height; the elbow is placed on the elbow-hand ray a forearm's length behind the hand, so the upper
arm's length varies a little with the errors, as tracker joints do.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError
from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import hand_frames
from deixis.geometry.rays import as_points, unit
from deixis.model.base import PointingModel
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = ["RESTS", "SyntheticPerson", "interpolate_poses", "sample_errors", "solve_ray_direction"]

UP = np.array([0.0, 0.0, 1.0])
RESTS = ("standing", "seated_lap", "arms_crossed", "hands_on_hips")


def sample_errors(
    models: Mapping[str, PointingModel], rng: np.random.Generator | int | None = None
) -> dict[str, tuple[float, float]]:
    """Draw one (theta, psi) error in radians per ray from each model's mean and covariance."""
    gen = np.random.default_rng(rng)
    out: dict[str, tuple[float, float]] = {}
    for ray, model in models.items():
        mean = getattr(model, "mean_", None)
        cov = getattr(model, "covariance_", None)
        if mean is None or cov is None:
            raise InputError(f"model for {ray!r} has no mean_/covariance_ to sample errors from")
        theta, psi = gen.multivariate_normal(np.asarray(mean), np.asarray(cov))
        out[ray] = (float(theta), float(psi))
    return out


def _angles_of(
    target: NDArray[np.float64], hand: NDArray[np.float64], direction: NDArray[np.float64]
) -> NDArray[np.float64]:
    rot = hand_frames(direction, UP)
    angles, front = angles_from_points(target, hand, rot)
    if not front:
        raise GeometryError("target is behind the hand")
    return angles


def _dir(az: float, el: float) -> NDArray[np.float64]:
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def solve_ray_direction(
    hand: ArrayLike | Callable[[NDArray[np.float64]], NDArray[np.float64]],
    target: ArrayLike,
    error: tuple[float, float],
    *,
    tol: float = 1e-12,
    start: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """The unit ray direction whose gravity hand frame (at the hand) sees ``target`` at ``error``.

    ``hand`` is a fixed position or a function of the direction (for rays whose origin moves with the
    direction, such as a hand on the head-hand line; then ``start``, a point near the ray's origin, seeds
    the search). ``error`` is (theta, psi) in radians, up is +z.
    Solved by Newton's method on azimuth and elevation.
    """
    if callable(hand):
        hand_of = hand
    else:
        fixed = as_points(hand, "hand")

        def hand_of(_d: NDArray[np.float64]) -> NDArray[np.float64]:
            return fixed

    p = as_points(target, "target")
    e = np.asarray(error, dtype=np.float64)
    if np.any(np.abs(e) >= np.pi / 2 - 1e-3):
        raise InputError(f"pointing errors must be within +-90 degrees, got {np.rad2deg(e)} degrees")

    def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
        d = _dir(float(x[0]), float(x[1]))
        return _angles_of(p, hand_of(d), d) - e

    seed = as_points(start, "start") if start is not None else hand_of(np.array([1.0, 0.0, 0.0]))
    u = unit(p - seed, "hand-to-target direction")
    # Start from the target direction shifted against the error (theta is rightwards, psi downwards).
    x = np.array([np.arctan2(u[1], u[0]) + e[0], np.arcsin(np.clip(u[2], -1, 1)) + e[1]])
    step = 1e-7
    for _ in range(60):
        f = residual(x)
        if np.max(np.abs(f)) < tol:
            return _dir(float(x[0]), float(x[1]))
        jac = np.empty((2, 2))
        for k in range(2):
            dx = np.zeros(2)
            dx[k] = step
            jac[:, k] = (residual(x + dx) - f) / step
        x = x - np.linalg.solve(jac, f)
    if np.max(np.abs(residual(x))) < 1e-9:
        return _dir(float(x[0]), float(x[1]))
    raise GeometryError(f"could not place a ray with error {np.rad2deg(e)} degrees")


@dataclass(frozen=True)
class SyntheticPerson:
    """A person of ``height`` metres at ``position`` (feet, world z-up) facing the horizontal ``facing``.

    ``seated`` lowers the upper body to a chair's height (seat at 0.45 m).
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    facing: tuple[float, float, float] = (1.0, 0.0, 0.0)
    height: float = 1.75
    seated: bool = False

    def __post_init__(self) -> None:
        if not (1.0 <= self.height <= 2.3):
            raise InputError(f"height must be between 1.0 and 2.3 m, got {self.height}")
        f = np.asarray(self.facing, dtype=np.float64)
        f = f - np.dot(f, UP) * UP
        if np.linalg.norm(f) < 1e-9:
            raise InputError(f"facing must have a horizontal component, got {self.facing}")

    # -- body geometry -----------------------------------------------------------------------------
    @property
    def _axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        f = np.asarray(self.facing, dtype=np.float64)
        f = f - np.dot(f, UP) * UP
        f = f / np.linalg.norm(f)
        return f, np.cross(f, UP)  # forward, right

    def _at(self, forward: float, right: float, height: float) -> NDArray[np.float64]:
        f, r = self._axes
        base = np.asarray(self.position, dtype=np.float64)
        drop = 0.0
        if self.seated and height >= 0.53 * self.height - 1e-9:
            drop = 0.53 * self.height - 0.45 - 0.05  # hips from standing height to the seat
        out: NDArray[np.float64] = base + forward * f + right * r + (height - drop) * UP
        return out

    @property
    def upper_arm(self) -> float:
        return 0.186 * self.height

    @property
    def forearm(self) -> float:
        return 0.146 * self.height

    def _body(self) -> dict[Joint, NDArray[np.float64]]:
        h = self.height
        half_sh = 0.129 * h
        half_hip = 0.095 * h
        j: dict[Joint, NDArray[np.float64]] = {
            Joint.HEAD: self._at(0.0, 0.0, 0.935 * h),
            Joint.NOSE: self._at(0.10, 0.0, 0.925 * h),
            Joint.LEFT_EYE: self._at(0.08, -0.032, 0.935 * h),
            Joint.RIGHT_EYE: self._at(0.08, 0.032, 0.935 * h),
            Joint.NECK: self._at(0.0, 0.0, 0.87 * h),
            Joint.SPINE_CHEST: self._at(0.0, 0.0, 0.72 * h),
            Joint.SPINE_NAVEL: self._at(0.0, 0.0, 0.62 * h),
            Joint.PELVIS: self._at(0.0, 0.0, 0.53 * h),
            Joint.LEFT_SHOULDER: self._at(0.0, -half_sh, 0.818 * h),
            Joint.RIGHT_SHOULDER: self._at(0.0, half_sh, 0.818 * h),
            Joint.LEFT_HIP: self._at(0.0, -half_hip, 0.53 * h),
            Joint.RIGHT_HIP: self._at(0.0, half_hip, 0.53 * h),
        }
        if self.seated:
            seat = 0.45
            for side, s in (("left", -1), ("right", 1)):
                j[Joint(f"{side}_knee")] = self._at(0.45, s * half_hip, seat + 0.05)
                j[Joint(f"{side}_ankle")] = self._at(0.50, s * half_hip, 0.08)
        else:
            for side, s in (("left", -1), ("right", 1)):
                j[Joint(f"{side}_knee")] = self._at(0.0, s * half_hip, 0.285 * h)
                j[Joint(f"{side}_ankle")] = self._at(0.0, s * half_hip, 0.039 * h)
        return j

    def _arm_chain(
        self,
        j: dict[Joint, NDArray[np.float64]],
        side: str,
        elbow: NDArray[np.float64],
        hand: NDArray[np.float64],
        finger_dir: NDArray[np.float64],
    ) -> None:
        j[Joint(f"{side}_elbow")] = elbow
        fdir = unit(hand - elbow, "forearm")
        j[Joint(f"{side}_wrist")] = hand - 0.035 * self.height * fdir
        j[Joint(f"{side}_hand")] = hand
        j[Joint(f"{side}_index_tip")] = hand + 0.055 * self.height * unit(finger_dir, "finger")

    def rest_pose(self, kind: str = "standing", *, arm_out: str | None = None) -> Pose:
        """A pose without pointing: ``standing`` (arms hanging), ``seated_lap`` (hands on the thighs),
        ``arms_crossed`` or ``hands_on_hips``."""
        if kind not in RESTS:
            raise InputError(f"unknown rest pose {kind!r}; expected one of {', '.join(RESTS)}")
        j = self._body()
        f, r = self._axes
        for side, s in (("left", -1.0), ("right", 1.0)):
            sh = j[Joint(f"{side}_shoulder")]
            if kind == "standing":
                elbow = sh - self.upper_arm * UP + 0.02 * f
                hand = elbow - self.forearm * UP + 0.04 * f
            elif kind == "seated_lap":
                # Hands resting on the thighs: forearms about 58 degrees from vertical (50-65 measured
                # on the real seated frames of the rgbd-pointing data), elbows by the torso.
                elbow = sh - self.upper_arm * unit(UP - 0.15 * f, "arm")
                tilt = np.deg2rad(58.0)
                hand = elbow + self.forearm * (np.sin(tilt) * f - np.cos(tilt) * UP)
            elif kind == "arms_crossed":
                elbow = sh - self.upper_arm * unit(UP - 0.35 * f, "arm")
                hand = elbow + self.forearm * unit(0.5 * f - s * r + 0.15 * UP, "forearm")
            else:  # hands_on_hips
                elbow = sh - self.upper_arm * unit(UP - 0.7 * s * r + 0.2 * f, "arm")
                hand = elbow + self.forearm * unit(j[Joint(f"{side}_hip")] + 0.05 * s * r - elbow, "forearm")
            self._arm_chain(j, side, elbow, hand, hand - elbow)
        return Pose(j, up=UP)

    def point_at(
        self,
        target: ArrayLike,
        *,
        errors: Mapping[str, tuple[float, float]] | None = None,
        arm: str = "right",
        reach: float = 0.92,
    ) -> Pose:
        """A pose pointing at ``target`` with ``arm``; each ray in ``errors`` gets exactly that error.

        ``errors`` maps ``"elbow-hand"`` and/or ``"head-hand"`` to (theta, psi) radians; missing rays are
        exact (error 0) for head-hand when elbow-hand is given, and both are exact when ``errors`` is None.
        The other arm hangs at rest. ``reach`` is the shoulder-hand distance as a share of the arm's length.
        """
        if arm not in ("right", "left"):
            raise InputError(f"arm must be 'right' or 'left', got {arm!r}")
        errs = dict(errors or {})
        unknown = set(errs) - {"elbow-hand", "head-hand"}
        if unknown:
            raise InputError(
                f"the simulator places elbow-hand and head-hand rays only, not {sorted(unknown)}"
            )
        p = as_points(target, "target")
        e_hh = errs.get("head-hand", (0.0, 0.0))
        e_eh = errs.get("elbow-hand")
        rest = self.rest_pose("standing")
        j = dict(rest.joints)
        side = arm
        shoulder = j[Joint(f"{side}_shoulder")]
        head = j[Joint.HEAD]
        length = reach * (self.upper_arm + self.forearm)
        w = head - shoulder

        def hand_on_head_ray(d: NDArray[np.float64]) -> NDArray[np.float64]:
            # The far root of |head + s d - shoulder| = length: the hand at arm's reach on the head ray.
            b = float(np.dot(w, d))
            disc = b * b - (float(np.dot(w, w)) - length**2)
            if disc < 0:
                raise GeometryError("cannot reach a hand position on the head-hand ray")
            out: NDArray[np.float64] = head + (-b + np.sqrt(disc)) * d
            return out

        d_hh = solve_ray_direction(hand_on_head_ray, p, e_hh, start=head)
        hand = hand_on_head_ray(d_hh)
        d_eh = solve_ray_direction(hand, p, e_eh) if e_eh is not None else unit(hand - shoulder, "arm")
        elbow = hand - self.forearm * d_eh
        self._arm_chain(j, side, elbow, hand, p - hand)
        return Pose(j, up=UP)


def interpolate_poses(a: Pose, b: Pose, s: float) -> Pose:
    """Joint-wise linear blend ``(1 - s) a + s b`` of two poses with the same joints (0 <= s <= 1)."""
    if set(a.joints) != set(b.joints):
        raise InputError("cannot blend poses with different joints")
    return Pose({k: (1 - s) * a.joints[k] + s * b.joints[k] for k in a.joints}, up=a.up, sensor_z=a.sensor_z)
