"""Spherical angles (theta, psi) of points in a hand frame (paper Sec. 4).

Conventions: :mod:`deixis.geometry`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.geometry.rays import as_points

__all__ = ["angles_from_points", "angles_in_hand", "points_to_hand"]


def points_to_hand(points: ArrayLike, origin: ArrayLike, hand2world: ArrayLike) -> NDArray[np.float64]:
    """Express world ``points`` of shape ``(..., n, 3)`` in hand frames.

    ``origin`` has shape ``(..., 3)`` and ``hand2world`` shape ``(..., 3, 3)`` (columns = hand axes);
    the result is ``hand2world.T @ (p - origin)`` for every point.
    """
    p = as_points(points)
    o = as_points(origin, "origin")
    rot = np.asarray(hand2world, dtype=np.float64)
    if p.ndim == 1:
        out1: NDArray[np.float64] = rot.T @ (p - o)
        return out1
    out: NDArray[np.float64] = np.einsum("...nj,...jk->...nk", p - o[..., None, :], rot)
    return out


def angles_in_hand(points_in_hand: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Angles of hand-frame points: ``(angles of shape (..., 2), in_front of shape (...))``.

    ``angles[..., 0]`` is theta = atan2(x, z), ``angles[..., 1]`` is psi = atan2(y, z), in radians.
    ``in_front`` is ``z > 0``; angles of points behind the hand are still returned but must not be used.
    """
    q = as_points(points_in_hand)
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    angles = np.stack([np.arctan2(x, z), np.arctan2(y, z)], axis=-1)
    return angles, z > 0.0


def angles_from_points(
    points: ArrayLike, origin: ArrayLike, hand2world: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Angles (theta, psi) of world ``points`` seen from the hand frame ``(origin, hand2world)``."""
    return angles_in_hand(points_to_hand(points, origin, hand2world))
