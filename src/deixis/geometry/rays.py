"""Pointing rays from joint pairs (paper Sec. 3.1). Conventions: :mod:`deixis.geometry`."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError

__all__ = ["MAX_COORDINATE", "MIN_RAY_LENGTH", "NAMED_RAYS", "Ray", "RaySpec", "as_points", "cross3", "unit"]

#: Rays shorter than this (metres) are degenerate: the two joints coincide.
MIN_RAY_LENGTH = 1e-3
#: A coordinate larger than this (metres, in absolute value) is not a position: no sensor deixis reads
#: sees 1000 km. Readers refuse such values where they enter, naming the file, row and column
#: (``docs/FORMATS.md``); rays refuse them rather than lose the direction to overflow.
MAX_COORDINATE = 1e6

#: Named rays: name -> (from joint, to joint). Joint names are unsided aliases resolved per arm.
NAMED_RAYS: dict[str, tuple[str, str]] = {
    "elbow-hand": ("elbow", "hand"),
    "head-hand": ("head", "hand"),
    "shoulder-hand": ("shoulder", "hand"),
    "shoulder-index": ("shoulder", "index_tip"),
    "elbow-index": ("elbow", "index_tip"),
    "eye-index": ("eye", "index_tip"),
    "head-index": ("head", "index_tip"),
    "hand-index": ("hand", "index_tip"),
    "elbow-wrist": ("elbow", "wrist"),
}


def as_points(value: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    """Return ``value`` as a float64 array of shape ``(..., 3)``; raise :class:`InputError` otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"expected {name} as numbers of shape (..., 3), got {value!r:.80}") from err
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise InputError(f"expected {name} of shape (..., 3), got {arr.shape}")
    return arr


def unit(vectors: ArrayLike, name: str = "vector") -> NDArray[np.float64]:
    """Normalise ``(..., 3)`` vectors; raise :class:`GeometryError` for zero-length or non-finite ones."""
    if isinstance(vectors, np.ndarray) and vectors.shape == (3,) and vectors.dtype == np.float64:
        return _unit3(vectors, name)  # one vector (a ray, an up direction): a few floats, not numpy
    arr = as_points(vectors, name)
    with np.errstate(over="ignore"):  # a norm beyond 1.8e308 becomes inf, refused below
        norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)):
        raise GeometryError(f"{name} has NaN or infinite components")
    if np.any(norm < 1e-12):
        raise GeometryError(f"{name} has zero length")
    out: NDArray[np.float64] = arr / norm
    return out


def cross3(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """``a x b`` of two 3-vectors in Python floats, in ``np.cross``'s order of operations (the same bits).

    For one vector at a time (a gesture's frame, a plane's axes), where numpy's call costs more than the
    arithmetic.
    """
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def _unit3(vector: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """:func:`unit` of one float64 vector ``(3,)``, in Python floats (numpy's call overhead is most of it)."""
    x, y, z = vector.tolist()
    norm = math.sqrt(x * x + y * y + z * z)  # inf beyond 1.3e154 per component, refused below as numpy's
    if not math.isfinite(norm):
        raise GeometryError(f"{name} has NaN or infinite components")
    if norm < 1e-12:
        raise GeometryError(f"{name} has zero length")
    return np.array((x / norm, y / norm, z / norm))


@dataclass(frozen=True)
class RaySpec:
    """Which two joints define a ray: ``from_joint`` -> ``to_joint`` (the ray's origin is ``to_joint``).

    Parse with :meth:`parse`: a named ray (``elbow-hand``, ``head-hand``, ``eye-index``...) or any
    ``A-B`` pair of joint names (``shoulder-wrist``, ``right_elbow-right_hand``).
    """

    from_joint: str
    to_joint: str

    @property
    def name(self) -> str:
        """The canonical text form, e.g. ``elbow-hand``."""
        for key, pair in NAMED_RAYS.items():
            if pair == (self.from_joint, self.to_joint):
                return key
        return f"{self.from_joint}-{self.to_joint}"

    def __str__(self) -> str:
        return self.name

    @classmethod
    def parse(cls, text: str | RaySpec) -> RaySpec:
        """Parse ``elbow-hand``, ``head-hand`` or ``A-B`` into a :class:`RaySpec` (cached: it is frozen)."""
        if isinstance(text, RaySpec):
            return text
        return _parse_spec(text)

    @classmethod
    def _parse(cls, text: str) -> RaySpec:
        key = text.strip().lower()
        if key in NAMED_RAYS:
            return cls(*NAMED_RAYS[key])
        parts = [p for p in re.split(r"\s*(?:->|-|:)\s*", key) if p]
        if len(parts) != 2:
            raise InputError(
                f"cannot parse ray {text!r}: expected one of {', '.join(NAMED_RAYS)} or 'A-B' with two "
                f"joint names (use '_' inside a joint name, e.g. 'shoulder-wrist')"
            )
        return cls(parts[0].replace(" ", "_"), parts[1].replace(" ", "_"))


@functools.lru_cache(maxsize=256)
def _parse_spec(text: str) -> RaySpec:
    return RaySpec._parse(text)


@dataclass(frozen=True)
class Ray:
    """A pointing ray: ``origin`` (the hand) and unit ``direction``, both of shape ``(3,)`` in metres."""

    origin: NDArray[np.float64]
    direction: NDArray[np.float64]

    def __post_init__(self) -> None:
        origin = as_points(self.origin, "ray origin")
        if origin.shape != (3,) or not all(map(math.isfinite, origin.tolist())):
            raise GeometryError(f"ray origin must be 3 finite numbers, got {origin}")
        direction = unit(self.direction, "ray direction")
        if direction.shape != (3,):
            raise GeometryError(f"ray direction must have shape (3,), got {direction.shape}")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "direction", direction)

    @classmethod
    def from_points(cls, start: ArrayLike, end: ArrayLike, name: str = "ray") -> Ray:
        """The ray from ``start`` through ``end``, with its origin at ``end`` (the hand)."""
        a = as_points(start, f"{name} start")
        b = as_points(end, f"{name} end")
        if a.shape != (3,) or b.shape != (3,):
            raise GeometryError(f"{name}: expected two positions of shape (3,), got {a.shape} and {b.shape}")
        # Python floats: for one ray, numpy's per-call overhead would be most of the time.
        coords = a.tolist() + b.tolist()
        if not all(map(math.isfinite, coords)):
            raise GeometryError(f"{name}: a joint position is NaN or infinite")
        largest = max(map(abs, coords))
        if largest > MAX_COORDINATE:
            raise GeometryError(
                f"{name}: a joint coordinate of {largest:.6g} m is beyond the ±{MAX_COORDINATE:,.0f} m "
                f"a position may have"
            )
        dx, dy, dz = (q - p for p, q in zip(coords[:3], coords[3:], strict=True))
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length < MIN_RAY_LENGTH:
            raise GeometryError(
                f"{name} has zero length ({length * 1000:.2f} mm < {MIN_RAY_LENGTH * 1000:.0f} mm): "
                f"the two joints coincide"
            )
        return cls(b, np.array((dx / length, dy / length, dz / length)))

    def point_at(self, t: float) -> NDArray[np.float64]:
        """The point ``origin + t * direction``."""
        out: NDArray[np.float64] = self.origin + t * self.direction
        return out

    def to_dict(self) -> dict[str, list[float]]:
        """Plain JSON-serialisable form."""
        return {"origin": self.origin.tolist(), "direction": self.direction.tolist()}
