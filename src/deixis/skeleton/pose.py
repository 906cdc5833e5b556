"""One person's 3D joints at one instant: what the pointing model reads a ray from."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import Ray, RaySpec, as_points, unit
from deixis.skeleton.joints import ARMS, Joint, arm_joint, parse_joint

__all__ = ["Pose"]

_DEFAULT_UP = (0.0, 0.0, 1.0)


def _frozen_copy(value: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(value, dtype=np.float64)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Pose:
    """Joint positions (metres, world frame) of one person, and that frame's up direction.

    Parameters
    ----------
    joints : mapping of Joint (or joint name) to array-like of shape (3,)
        Positions; joints that are missing are simply absent. NaN positions are rejected with the
        joint's name, since a tracker's "not tracked" must be dropped, not passed on.
    up : array-like of shape (3,)
        The world frame's up direction (see :mod:`deixis.geometry`).
    sensor_z : array-like of shape (3,)
        The sensor's optical axis in this frame; only the paper's literal hand frame uses it.
    """

    joints: Mapping[Joint, NDArray[np.float64]]
    up: NDArray[np.float64] = field(default_factory=lambda: np.array(_DEFAULT_UP))
    sensor_z: NDArray[np.float64] = field(default_factory=lambda: np.array((0.0, 0.0, 1.0)))

    def __post_init__(self) -> None:
        clean: dict[Joint, NDArray[np.float64]] = {}
        for key, value in self.joints.items():
            joint = key if isinstance(key, Joint) else parse_joint(str(key))
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(
                    f"joint {joint.value!r}: expected [x, y, z] numbers, got {value!r:.60}"
                ) from None
            if arr.shape != (3,):
                raise InputError(f"joint {joint.value!r}: expected [x, y, z], got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"joint {joint.value!r} has a NaN or infinite coordinate: {arr.tolist()}")
            clean[joint] = _frozen_copy(arr)
        object.__setattr__(self, "joints", clean)
        up = unit(self.up, "up vector")
        if up.shape != (3,):
            raise InputError(f"expected up of shape (3,), got {up.shape}")
        object.__setattr__(self, "up", _frozen_copy(up))
        object.__setattr__(self, "sensor_z", _frozen_copy(unit(self.sensor_z, "sensor z axis")))
        # Rays already read, by (spec, arm): a resolve reads one ray two or three times (the model's
        # hand frame, the answer's ray, the question). The pose is frozen and its joints read-only.
        object.__setattr__(self, "_rays", {})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], up: ArrayLike | None = None, source: str = "joints") -> Pose:
        """Build from ``{"right_hand": [x, y, z], ...}``; an ``"up"`` key is used when ``up`` is None.

        ``source`` names the input in error messages (e.g. the file's path).
        """
        if not isinstance(data, Mapping):
            raise InputError(f"{source}: expected an object mapping joint names to [x, y, z]")
        joints: dict[Joint, Any] = {}
        file_up = None
        for name, value in data.items():
            if name == "up":
                file_up = value
                continue
            try:
                joints[parse_joint(name)] = value
            except InputError as err:
                raise InputError(f"{source}: {err}") from None
        try:
            chosen = up if up is not None else file_up if file_up is not None else _DEFAULT_UP
            return cls(joints, up=as_points(chosen, "up vector"))
        except InputError as err:
            raise InputError(f"{source}: {err}") from None

    def __contains__(self, joint: object) -> bool:
        return joint in self.joints

    def joint(self, name: str | Joint, arm: str = "right") -> NDArray[np.float64]:
        """Position of ``name`` for ``arm`` (``hand`` -> ``right_hand``); an unsided ``hand`` also works.

        Raises :class:`InputError` naming the joint when it is missing.
        """
        joint = name if isinstance(name, Joint) else arm_joint(str(name), arm)
        if joint in self.joints:
            return self.joints[joint]
        raise InputError(
            f"joint {joint.value!r} is missing "
            f"(have: {', '.join(sorted(j.value for j in self.joints)) or 'none'})"
        )

    def ray(self, spec: str | RaySpec, arm: str = "right") -> Ray:
        """The pointing ray ``spec`` (``elbow-hand``, ``head-hand``, ``A-B``) of ``arm``.

        Read once per pose, spec and arm; the ray returned is shared, its arrays read-only. The cache
        holds the two joint arrays it was read from, so a joint replaced in ``joints`` afterwards (the
        arrays themselves are read-only) is read again, never answered from the old ray.
        """
        cache: dict[tuple[str | RaySpec, str], tuple[Ray, NDArray[np.float64], NDArray[np.float64]]]
        cache = self.__dict__["_rays"]
        rs = RaySpec.parse(spec)
        start, end = self.joint(rs.from_joint, arm), self.joint(rs.to_joint, arm)
        hit = cache.get((spec, arm))
        if hit is not None and hit[1] is start and hit[2] is end:
            return hit[0]
        ray = Ray.from_points(start, end, name=f"{rs} ray")
        ray.origin.flags.writeable = False
        ray.direction.flags.writeable = False
        cache[(spec, arm)] = (ray, start, end)
        return ray

    def pointing_arm(self) -> str:
        """The arm most likely pointing: the one raised furthest from hanging straight down.

        Scored by the angle between the shoulder->hand vector (elbow->hand without a shoulder) and
        "down"; an arm with no hand joint is never chosen.
        """
        score: dict[str, float] = {}
        for arm in ARMS:
            hand = self.joints.get(Joint(f"{arm}_hand"))
            base = self.joints.get(Joint(f"{arm}_shoulder"))
            if base is None:
                base = self.joints.get(Joint(f"{arm}_elbow"))
            if hand is None:
                continue
            v = hand - base if base is not None else np.zeros(3)
            n = float(np.linalg.norm(v))
            score[arm] = float(np.arccos(np.clip(np.dot(v, -self.up) / n, -1, 1))) if n > 1e-9 else 0.0
        if not score:
            raise InputError("no hand joint: need 'right_hand' or 'left_hand' to tell the pointing arm")
        return max(score, key=lambda arm: score[arm])

    def translated(self, offset: ArrayLike) -> Pose:
        """A copy of this pose moved by ``offset``."""
        off = as_points(offset, "offset")
        return Pose({j: p + off for j, p in self.joints.items()}, up=self.up, sensor_z=self.sensor_z)

    def transformed(self, rotation: ArrayLike, translation: ArrayLike) -> Pose:
        """A copy of this pose under the rigid motion ``p -> rotation @ p + translation`` (up rotates too)."""
        rot = np.asarray(rotation, dtype=np.float64)
        t = as_points(translation, "translation")
        return Pose(
            {j: rot @ p + t for j, p in self.joints.items()}, up=rot @ self.up, sensor_z=rot @ self.sensor_z
        )

    def to_dict(self) -> dict[str, list[float]]:
        """``{"joint": [x, y, z], ..., "up": [...]}``, the format ``deixis resolve --joints`` reads."""
        out = {j.value: p.tolist() for j, p in self.joints.items()}
        out["up"] = self.up.tolist()
        return out
