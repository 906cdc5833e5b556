"""Planes and ray-plane intersection (paper Secs. 6.1 and 7.1). Conventions: :mod:`deixis.geometry`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError
from deixis.geometry.rays import as_points, unit

__all__ = ["Plane", "intersect_rays_plane"]


@dataclass(frozen=True, eq=False)
class Plane:
    """The plane ``normal · p + offset = 0`` with a unit ``normal``."""

    normal: NDArray[np.float64]
    offset: float

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Plane)
            and bool(np.array_equal(self.normal, other.normal))
            and self.offset == other.offset
        )

    __hash__ = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = as_points(self.normal, "plane normal")
        norm = float(np.linalg.norm(n))
        if n.shape != (3,) or not np.isfinite(norm) or norm < 1e-12:
            raise GeometryError(f"plane normal must be a non-zero 3-vector, got {self.normal!r}")
        if not np.isfinite(self.offset):
            raise GeometryError(f"plane offset must be finite, got {self.offset!r}")
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "offset", float(self.offset) / norm)

    @classmethod
    def from_point_normal(cls, point: ArrayLike, normal: ArrayLike) -> Plane:
        """The plane through ``point`` with ``normal``."""
        n = unit(normal, "plane normal")
        return cls(n, -float(np.dot(n, as_points(point, "plane point"))))

    def signed_distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Signed distances of ``(..., 3)`` points (positive on the normal's side)."""
        out: NDArray[np.float64] = as_points(points) @ self.normal + self.offset
        return out

    def project(self, points: ArrayLike) -> NDArray[np.float64]:
        """Orthogonal projection of ``(..., 3)`` points onto the plane."""
        p = as_points(points)
        out: NDArray[np.float64] = p - self.signed_distance(p)[..., None] * self.normal
        return out

    def basis(self, up: ArrayLike = (0.0, 0.0, 1.0)) -> NDArray[np.float64]:
        """Two in-plane unit axes ``(2, 3)``: u horizontal (or any, for a horizontal plane), v = n × u."""
        n = self.normal
        u = np.cross(as_points(up, "up vector"), n)
        if np.linalg.norm(u) < 1e-9:
            ref = np.zeros(3)
            ref[int(np.argmin(np.abs(n)))] = 1.0
            u = np.cross(ref, n)
        u = u / np.linalg.norm(u)
        return np.stack([u, np.cross(n, u)])


def intersect_rays_plane(
    origins: ArrayLike, directions: ArrayLike, plane: Plane, *, allow_behind: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Intersect rays of shape ``(..., 3)`` with ``plane``.

    Returns ``(points, t)`` with ``points = origin + t * direction``. Rays parallel to the plane, and
    (unless ``allow_behind``) rays whose intersection lies behind their origin (``t < 0``), get NaN.
    """
    o = as_points(origins, "ray origins")
    d = as_points(directions, "ray directions")
    denom = d @ plane.normal
    num = -(o @ plane.normal + plane.offset)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(np.abs(denom) > 1e-12, num / np.where(denom == 0, 1.0, denom), np.nan)
    if not allow_behind:
        t = np.where(t >= 0, t, np.nan)
    points: NDArray[np.float64] = o + t[..., None] * d
    return points, np.asarray(t, dtype=np.float64)
