"""Hand coordinate frames (paper Sec. 4). Conventions: :mod:`deixis.geometry`.

Functions are batched: directions of shape ``(..., 3)`` give rotations of shape ``(..., 3, 3)`` whose
*columns* are the hand frame's x, y, z axes expressed in the world frame (``hand2world`` rotation).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.geometry.rays import cross3, unit

__all__ = ["FRAMES", "Frame", "hand_frames", "rotation_to_hand_frame"]

Frame = Literal["gravity", "axis-angle"]
FRAMES: tuple[Frame, ...] = ("gravity", "axis-angle")

_VERTICAL = 1.0 - 1e-9


def _gravity(direction: NDArray[np.float64], up: NDArray[np.float64]) -> NDArray[np.float64]:
    if direction.ndim == 1:
        one = _gravity_one(direction, up)
        if one is not None:
            return one
    z = direction
    x = np.cross(z, up)
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    vertical = (np.abs(np.sum(z * up, axis=-1)) > _VERTICAL)[..., None] | (norm < 1e-12)
    if np.any(vertical):
        # Fallback for vertical rays: the world axis least aligned with up, made horizontal.
        ref = np.zeros(3)
        ref[int(np.argmin(np.abs(up)))] = 1.0
        ref = ref - np.dot(ref, up) * up
        # Made orthogonal to each (nearly vertical) z: a ray 1e-8 rad off vertical is still "vertical".
        fallback = ref - np.sum(ref * z, axis=-1, keepdims=True) * z
        fallback = fallback / np.linalg.norm(fallback, axis=-1, keepdims=True)
        x = np.where(vertical, fallback, x / np.where(norm < 1e-12, 1.0, norm))
    else:
        x = x / norm
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def _gravity_one(direction: NDArray[np.float64], up: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """:func:`_gravity` of one unit direction, in Python floats (a gesture's frame); None near vertical."""
    z, u = direction.tolist(), up.tolist()
    xx, xy, xz = cross3(z, u)
    norm = math.sqrt(xx * xx + xy * xy + xz * xz)
    if abs(z[0] * u[0] + z[1] * u[1] + z[2] * u[2]) > _VERTICAL or norm < 1e-12:
        return None  # the fallback axis: the batched code
    x = (xx / norm, xy / norm, xz / norm)
    y = cross3(z, x)
    return np.array(((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2])))


def _axis_angle(direction: NDArray[np.float64], sensor_z: NDArray[np.float64]) -> NDArray[np.float64]:
    # Rodrigues: rotation taking sensor_z onto direction, applied to the sensor axes (identity columns).
    zs = np.broadcast_to(sensor_z, direction.shape)
    axis = np.cross(zs, direction)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip(np.sum(zs * direction, axis=-1), -1.0, 1.0)
    k = np.where(s[..., None] > 1e-12, axis / np.where(s > 1e-12, s, 1.0)[..., None], 0.0)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    kmat = np.stack(
        [
            np.stack([zero, -kz, ky], axis=-1),
            np.stack([kz, zero, -kx], axis=-1),
            np.stack([-ky, kx, zero], axis=-1),
        ],
        axis=-2,
    )
    eye = np.broadcast_to(np.eye(3), kmat.shape)
    rot = eye + s[..., None, None] * kmat + (1.0 - c)[..., None, None] * (kmat @ kmat)
    # Anti-parallel (pointing straight back at the sensor): pi about the sensor's x axis.
    flip = (c < -_VERTICAL) & (s <= 1e-12)
    if np.any(flip):
        rot = np.where(flip[..., None, None], np.diag([1.0, -1.0, -1.0]), rot)
    out: NDArray[np.float64] = rot
    return out


def hand_frames(
    directions: ArrayLike,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    frame: Frame = "gravity",
    sensor_z: ArrayLike = (0.0, 0.0, 1.0),
) -> NDArray[np.float64]:
    """Rotations ``hand2world`` of shape ``(..., 3, 3)`` for ray ``directions`` of shape ``(..., 3)``.

    Parameters
    ----------
    directions : array-like of shape (..., 3)
        Ray directions in the world frame (normalised here).
    up : array-like of shape (3,)
        The world's up direction (gravity frame only).
    frame : {"gravity", "axis-angle"}
        The construction; see :mod:`deixis.geometry`.
    sensor_z : array-like of shape (3,)
        The sensor's optical axis in the world frame (axis-angle frame only).
    """
    d = unit(directions, "ray direction")
    if frame == "gravity":
        u = unit(up, "up vector")
        if u.shape != (3,):
            raise InputError(f"expected up of shape (3,), got {u.shape}")
        return _gravity(d, u)
    if frame == "axis-angle":
        zs = unit(sensor_z, "sensor z axis")
        if zs.shape != (3,):
            raise InputError(f"expected sensor_z of shape (3,), got {zs.shape}")
        return _axis_angle(d, zs)
    raise InputError(f"unknown hand frame {frame!r}; expected one of {', '.join(FRAMES)}")


def rotation_to_hand_frame(
    direction: ArrayLike,
    up: ArrayLike = (0.0, 0.0, 1.0),
    *,
    frame: Frame = "gravity",
    sensor_z: ArrayLike = (0.0, 0.0, 1.0),
) -> NDArray[np.float64]:
    """The 4x4 ``world2hand`` transform's rotation part for one ray: ``hand2world.T``."""
    rot = hand_frames(direction, up, frame=frame, sensor_z=sensor_z)
    out: NDArray[np.float64] = np.swapaxes(rot, -1, -2)
    return out
