"""Synthetic people: anthropometric skeletons that point at a target with chosen angular errors.

The world frame is z-up, metres (see :mod:`deixis.geometry`). A :class:`SyntheticPerson` stands (or
sits) at ``position`` (feet centre on the floor) facing ``facing``, optionally leaning the upper body
forward about the hips (``lean``). :meth:`SyntheticPerson.point_at` places the pointing arm so that
each requested ray (``elbow-hand``, ``head-hand``) sees the target at *exactly* the requested
(theta, psi) error in its gravity-aligned hand frame: the errors a model learns from such poses are
the errors that were drawn. Segment lengths follow Drillis and Contini's fractions of body height; the
elbow is placed on the elbow-hand ray a forearm's length behind the hand, so the upper arm's length
varies a little with the errors, as tracker joints do.

Everyday postures that are not pointing (:data:`EVERYDAY`, :meth:`SyntheticPerson.everyday_pose`)
place each hand where the posture puts it (on the thigh, at the face, holding a phone...) and the
elbow by two-link inverse kinematics (:meth:`SyntheticPerson.arm_to`), each with a random variation;
they feed the recogniser's evaluation (:mod:`deixis.gesture.evaluation`).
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

__all__ = [
    "EVERYDAY",
    "RESTS",
    "SyntheticPerson",
    "interpolate_poses",
    "sample_errors",
    "solve_ray_direction",
]

UP = np.array([0.0, 0.0, 1.0])
RESTS = ("standing", "seated_lap", "arms_crossed", "hands_on_hips")
#: Postures of :meth:`SyntheticPerson.everyday_pose`: arms hanging, hands resting on the thighs (or
#: the knees), hands together in the lap, hands on the hips, arms crossed, a hand at the face, holding
#: a phone, waving (``phase`` in [0, 1] sweeps the forearm), reaching to grasp an object.
EVERYDAY = ("hanging", "thighs", "lap", "hips", "crossed", "face", "phone", "wave", "reach")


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
    lean: float = 0.0  #: forward lean of the upper body about the hips (radians)

    def __post_init__(self) -> None:
        if not (1.0 <= self.height <= 2.3):
            raise InputError(f"height must be between 1.0 and 2.3 m, got {self.height}")
        if not (-0.35 <= self.lean <= 0.8):
            raise InputError(f"lean must be between -20 and 45 degrees, got {np.rad2deg(self.lean):.1f}")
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
        """Shoulder-elbow length (m), a share of the height."""
        return 0.186 * self.height

    @property
    def forearm(self) -> float:
        """Elbow-hand length (m), a share of the height."""
        return 0.146 * self.height

    @property
    def thigh_radius(self) -> float:
        """Half the thigh's thickness (about 9 cm at 1.75 m)."""
        return 0.05 * self.height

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
        if self.lean:
            # Pitch the upper body forward about the line through the hips.
            f, _ = self._axes
            hips = 0.5 * (j[Joint.LEFT_HIP] + j[Joint.RIGHT_HIP])
            c, s_ = np.cos(self.lean), np.sin(self.lean)
            for joint in _UPPER_BODY:
                d = j[joint] - hips
                fwd, vert = float(d @ f), float(d @ UP)
                rest = d - fwd * f - vert * UP
                j[joint] = hips + rest + (c * fwd + s_ * vert) * f + (c * vert - s_ * fwd) * UP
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

    def arm_to(
        self, shoulder: NDArray[np.float64], hand: NDArray[np.float64], hint: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Two-link inverse kinematics: the elbow for ``hand`` from ``shoulder``, bent towards ``hint``.

        ``hint`` is a direction (world frame) the elbow points to, e.g. down and out. A hand out of
        reach is pulled in along the shoulder-hand line to the straight arm (both returned:
        ``elbow, hand``).
        """
        a, b = self.upper_arm, self.forearm
        v = hand - shoulder
        dist = float(np.linalg.norm(v))
        axis = unit(v, "shoulder-hand")
        if dist >= a + b:
            return shoulder + a * axis, shoulder + (a + b) * axis
        dist = max(dist, abs(a - b) + 1e-6)
        hand = shoulder + dist * axis
        along = (a * a - b * b + dist * dist) / (2 * dist)
        radius = np.sqrt(max(a * a - along * along, 0.0))
        h = np.asarray(hint, dtype=np.float64)
        perp = h - float(h @ axis) * axis
        if np.linalg.norm(perp) < 1e-9:
            perp = np.cross(axis, UP) if abs(float(axis @ UP)) < 0.99 else np.cross(axis, self._axes[0])
        out: NDArray[np.float64] = shoulder + along * axis + radius * unit(perp, "elbow hint")
        return out, hand

    def everyday_pose(
        self,
        kind: str,
        *,
        arms: str = "both",
        rng: np.random.Generator | int | None = None,
        phase: float = 0.0,
        target: ArrayLike | None = None,
    ) -> Pose:
        """A posture that is not pointing (:data:`EVERYDAY`), with random variation drawn from ``rng``.

        ``arms`` (``both``, ``right`` or ``left``) says which arms take the posture; the others hang.
        ``wave`` sweeps the raised forearm from one side (``phase`` 0) to the other (1); ``reach``
        puts the hand on ``target`` (default: a point on a table in front, within reach), the arm
        nearly straight, as when grasping it. Seated people rest on the thighs or in the lap.
        """
        if kind not in EVERYDAY:
            raise InputError(f"unknown everyday posture {kind!r}; expected one of {', '.join(EVERYDAY)}")
        if arms not in ("both", "right", "left"):
            raise InputError(f"arms must be 'both', 'right' or 'left', got {arms!r}")
        gen = np.random.default_rng(rng)
        j = self._body()
        f, r = self._axes
        h = self.height
        sides = ("left", "right") if arms == "both" else (arms,)
        shared = gen.uniform(size=8)  # one draw per posture shared by both arms (symmetry)

        def u(lo: float, hi: float) -> float:
            return float(gen.uniform(lo, hi))

        for side, s in (("left", -1.0), ("right", 1.0)):
            sh = j[Joint(f"{side}_shoulder")]
            hip, knee = j[Joint(f"{side}_hip")], j[Joint(f"{side}_knee")]
            if side not in sides or kind == "hanging":
                tilt_f, tilt_o = np.deg2rad(u(0.0, 12.0)), np.deg2rad(u(0.0, 8.0))
                down = unit(-UP + np.tan(tilt_f) * f + s * np.tan(tilt_o) * r, "arm")
                bend = np.deg2rad(u(0.0, 25.0))  # a relaxed elbow, forearm a little forward
                elbow = sh + self.upper_arm * down
                hand = elbow + self.forearm * unit(np.cos(bend) * down + np.sin(bend) * f, "forearm")
                self._arm_chain(j, side, elbow, hand, hand - elbow)
                continue
            if kind == "thighs":
                # On top of the thigh from mid-thigh to the knee, the palm's centre above its axis;
                # where the arm does not reach that far, the hand rests as far along as it reaches.
                along = min(0.35 + 0.7 * shared[0] + u(-0.05, 0.05), 1.05)
                rest = hip + (self.thigh_radius + 0.02) * UP + u(-0.04, 0.04) * r
                reach = 0.98 * (self.upper_arm + self.forearm)
                while along > 0.2 and np.linalg.norm(rest + along * (knee - hip) - sh) > reach:
                    along -= 0.02
                hand = rest + along * (knee - hip)
                hint = -f + s * 0.6 * r
            elif kind == "lap":
                mid = 0.5 * (j[Joint.LEFT_HIP] + j[Joint.RIGHT_HIP]) + 0.5 * (knee - hip) * (
                    0.3 + 0.4 * shared[0]
                )
                hand = mid + (self.thigh_radius + 0.03) * UP + s * 0.04 * r
                hint = -f + s * 0.8 * r
            elif kind == "hips":
                hand = hip + s * u(0.03, 0.07) * r + u(-0.05, 0.05) * f + u(0.0, 0.08) * UP
                hint = s * r - 0.3 * f
            elif kind == "crossed":
                # Each hand on the other arm, just past the body's midline, the forearms folded.
                mid = 0.5 * (j[Joint.LEFT_SHOULDER] + j[Joint.RIGHT_SHOULDER])
                hand = mid - s * u(0.03, 0.09) * r - u(0.2, 0.28) * h / 1.75 * UP + u(0.12, 0.18) * f
                hint = -UP + 0.3 * s * r
            elif kind == "face":
                face = j[Joint.NOSE] - u(0.02, 0.08) * UP + s * u(0.0, 0.06) * r
                hand = face + u(0.02, 0.05) * f
                hint = -UP + s * 0.5 * r
            elif kind == "phone":
                # In front of the chest, the elbow by the body (forearm about horizontal).
                drop = u(0.2, 0.35) * h / 1.75
                hand = sh - drop * UP + u(0.18, 0.3) * h / 1.75 * f - s * u(0.05, 0.15) * r
                hint = -UP - 0.4 * f + s * 0.3 * r
            elif kind == "wave":
                upper = unit(s * r * np.sin(np.deg2rad(u(60.0, 95.0))) - UP * np.cos(np.deg2rad(80.0)), "arm")
                elbow = sh + self.upper_arm * upper
                sweep = np.deg2rad(-30.0 + 60.0 * float(np.clip(phase, 0.0, 1.0)))
                fore = unit(UP * np.cos(sweep) + s * r * np.sin(sweep) + 0.15 * f, "forearm")
                hand = elbow + self.forearm * fore
                self._arm_chain(j, side, elbow, hand, hand - elbow)
                continue
            else:  # reach
                if target is not None:
                    hand = as_points(target, "target")
                else:
                    # An object within reach, from a little above the shoulder (a shelf) to well
                    # below it (a table, a counter; seated people lean forward to reach low).
                    reach = u(0.85, 0.97) * (self.upper_arm + self.forearm)
                    dz = u(-0.25, 0.75) * reach
                    horiz = np.sqrt(max(reach * reach - dz * dz, 0.0))
                    az = np.deg2rad(u(-20.0, 50.0)) * s
                    hand = sh - dz * UP + horiz * (np.cos(az) * f + np.sin(az) * r)
                hint = -UP + s * 0.5 * r
            elbow, hand = self.arm_to(sh, hand, hint)
            self._arm_chain(j, side, elbow, hand, hand - elbow)
        return Pose(j, up=UP)

    def rest_pose(self, kind: str = "standing", *, arm_out: str | None = None) -> Pose:
        """A pose without pointing, by ``kind``.

        ``standing`` (arms hanging), ``seated_lap`` (hands on the thighs), ``arms_crossed`` or
        ``hands_on_hips``.
        """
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
        elbow_hint: ArrayLike | None = None,
        min_elevation: float | None = None,
    ) -> Pose:
        """A pose pointing at ``target`` with ``arm``; each ray in ``errors`` gets exactly that error.

        ``errors`` maps ``"elbow-hand"`` and/or ``"head-hand"`` to (theta, psi) radians; missing rays are
        exact (error 0) for head-hand when elbow-hand is given, and both are exact when ``errors`` is None.
        The other arm hangs at rest. ``reach`` is the shoulder-hand distance as a share of the arm's length.
        With ``elbow_hint`` (a direction) the elbow is instead placed where a real arm puts it, by
        :meth:`arm_to` bent towards the hint (the upper arm and forearm keep their lengths, so ``reach``
        sets the elbow's angle: 0.97 gives about 150°, 0.99 about 163°), and the elbow-hand ray's
        error is whatever that makes it. ``min_elevation`` (radians) keeps the arm (shoulder -> hand)
        at least that far from hanging straight down: for a target so close below that the hand on
        the head-hand ray would hang lower, the hand is raised to that elevation, towards the target
        (people raise the arm to point and let the finger point down), and the rays' errors are
        then larger than ``errors``.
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
        if min_elevation is not None:
            v = hand - shoulder
            if float(np.arccos(np.clip(-(v @ UP) / np.linalg.norm(v), -1.0, 1.0))) < min_elevation:
                horiz = v - float(v @ UP) * UP
                if np.linalg.norm(horiz) < 1e-6:
                    horiz = (p - shoulder) - float((p - shoulder) @ UP) * UP
                h_dir = unit(horiz, "horizontal pointing direction")
                hand = shoulder + length * (np.sin(min_elevation) * h_dir - np.cos(min_elevation) * UP)
        if elbow_hint is not None:
            elbow, hand = self.arm_to(shoulder, hand, elbow_hint)
            self._arm_chain(j, side, elbow, hand, p - hand)
            return Pose(j, up=UP)
        d_eh = solve_ray_direction(hand, p, e_eh) if e_eh is not None else unit(hand - shoulder, "arm")
        elbow = hand - self.forearm * d_eh
        self._arm_chain(j, side, elbow, hand, p - hand)
        return Pose(j, up=UP)


_UPPER_BODY = (
    Joint.HEAD,
    Joint.NOSE,
    Joint.LEFT_EYE,
    Joint.RIGHT_EYE,
    Joint.NECK,
    Joint.SPINE_CHEST,
    Joint.SPINE_NAVEL,
    Joint.LEFT_SHOULDER,
    Joint.RIGHT_SHOULDER,
)


def interpolate_poses(a: Pose, b: Pose, s: float) -> Pose:
    """Joint-wise linear blend ``(1 - s) a + s b`` of two poses with the same joints (0 <= s <= 1)."""
    if set(a.joints) != set(b.joints):
        raise InputError("cannot blend poses with different joints")
    return Pose({k: (1 - s) * a.joints[k] + s * b.joints[k] for k in a.joints}, up=a.up, sensor_z=a.sensor_z)
