"""A TF tree with tf2's semantics, in plain numpy (beyond the paper).

Static and dynamic transforms, lookups through chains at a stamp, with interpolation.

A transform names a ``parent`` frame and a ``child`` frame and places the child in the parent: a point
``p_in_child`` is ``rotation @ p_in_child + translation`` in the parent (tf2's and
``geometry_msgs/TransformStamped``'s convention). Every child has one parent; the frames form a
forest and a lookup walks it.

What tf2 does, and so does :class:`TFBuffer`:

- ``/tf_static`` transforms never expire and hold at every time; the newest one for a child replaces
  the one before.
- ``/tf`` transforms are kept for ``cache_time`` seconds (10 s, tf2's default) behind the newest one of
  their child; older ones are dropped, and arriving ones older than that are ignored, as is a second
  transform with the same stamp.
- :meth:`TFBuffer.lookup` at a stamp interpolates every dynamic link of the chain between the two
  transforms around the stamp (linear in translation, spherical in rotation). A stamp outside a link's
  samples is an error, never an extrapolation; so is a link with one sample at another stamp.
  Without a stamp (``None``) it uses the newest time all dynamic links of the chain have (tf2's "latest
  common time", its lookup at time 0).
- A frame that was never named, frames in two trees, and a loop of parents are errors too. Every
  error is a :class:`TransformError` whose ``kind`` says which, so a caller can wait for a transform
  that is still to come (``"future"``, ``"unknown frame"``, ``"not connected"``) and give up on one
  that never will (``"past"``, ``"loop"``).

Stamps are integer nanoseconds (``builtin_interfaces/Time``), as elsewhere in deixis. Frame names are
compared without a leading ``/`` (ROS 1 style names).

Simplifications against tf2, documented here: a child whose parent changes starts a new history (tf2
keeps the parent per sample); a child is either static or dynamic, the newest kind wins. Memory is
bounded: ``max_frames`` children (more are refused), ``max_samples`` transforms per child (the oldest
dropped).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError

__all__ = [
    "CACHE_TIME",
    "TFBuffer",
    "TransformError",
    "matrix_from_transform",
    "rotation_from_quaternion",
]

#: tf2's default buffer length (s).
CACHE_TIME = 10.0
_MAX_DEPTH = 1000  # tf2's MAX_GRAPH_DEPTH

TransformErrorKind = Literal["unknown frame", "not connected", "future", "past", "loop"]


class TransformError(InputError):
    """A lookup the buffer cannot answer; ``kind`` says why.

    ``kind`` is one of ``"unknown frame"``, ``"not connected"``, ``"future"`` (a link's newest transform is
    older than the stamp), ``"past"`` (its oldest is newer), ``"loop"``.
    """

    def __init__(self, message: str, kind: TransformErrorKind) -> None:
        super().__init__(message)
        self.kind: TransformErrorKind = kind


def rotation_from_quaternion(q: ArrayLike) -> NDArray[np.float64]:
    """The rotation matrix of a quaternion ``(x, y, z, w)`` (ROS order), normalised first."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_from_transform(translation: ArrayLike, rotation: ArrayLike) -> NDArray[np.float64]:
    """The 4x4 ``child2parent`` matrix of a translation and a quaternion ``(x, y, z, w)``."""
    out = np.eye(4)
    out[:3, :3] = rotation_from_quaternion(rotation)
    out[:3, 3] = np.asarray(translation, dtype=np.float64)
    return out


def _slerp(q0: NDArray[np.float64], q1: NDArray[np.float64], ratio: float) -> NDArray[np.float64]:
    """Spherical interpolation of unit quaternions along the shorter arc."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 1.0 - 1e-12:
        q = q0 + ratio * (q1 - q0)
        return q / np.linalg.norm(q)
    angle = math.acos(min(1.0, dot))
    s = math.sin(angle)
    return (math.sin((1.0 - ratio) * angle) * q0 + math.sin(ratio * angle) * q1) / s


def _seconds(stamp_ns: int) -> str:
    return f"{stamp_ns * 1e-9:.3f} s"


@dataclass
class _Link:
    """The transforms of one child: static (one, any time) or dynamic (sorted by stamp)."""

    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    translations: list[NDArray[np.float64]] = field(default_factory=list)
    rotations: list[NDArray[np.float64]] = field(default_factory=list)

    def at(self, child: str, stamp_ns: int | None, tolerance_ns: int = 0) -> NDArray[np.float64]:
        """The 4x4 child2parent at ``stamp_ns`` (None: the newest).

        A stamp at most ``tolerance_ns`` outside the samples is taken as the nearest one.
        """
        if self.static or stamp_ns is None:
            return matrix_from_transform(self.translations[-1], self.rotations[-1])
        stamps = self.stamps
        if stamps[-1] < stamp_ns <= stamps[-1] + tolerance_ns:
            stamp_ns = stamps[-1]
        elif stamps[0] - tolerance_ns <= stamp_ns < stamps[0]:
            stamp_ns = stamps[0]
        if stamp_ns > stamps[-1] or stamp_ns < stamps[0]:
            future = stamp_ns > stamps[-1]
            edge = stamps[-1] if future else stamps[0]
            raise TransformError(
                f"the {'newest' if future else 'oldest'} transform {self.parent!r} -> {child!r} is at "
                f"{_seconds(edge)}, {abs(stamp_ns - edge) * 1e-9:.3f} s "
                f"{'before' if future else 'after'} {_seconds(stamp_ns)}; tf2 does not extrapolate",
                "future" if future else "past",
            )
        i = bisect.bisect_left(stamps, stamp_ns)
        if stamps[i] == stamp_ns:
            return matrix_from_transform(self.translations[i], self.rotations[i])
        t0, t1 = stamps[i - 1], stamps[i]
        ratio = (stamp_ns - t0) / (t1 - t0)
        translation = self.translations[i - 1] + ratio * (self.translations[i] - self.translations[i - 1])
        rotation = _slerp(self.rotations[i - 1], self.rotations[i], ratio)
        return matrix_from_transform(translation, rotation)


class TFBuffer:
    """Static and dynamic transforms, and lookups between any two frames (module docstring).

    Parameters
    ----------
    cache_time : float
        Seconds of dynamic transforms kept behind each child's newest (tf2: 10 s).
    max_frames : int
        Most children held; transforms of further new children are refused.
    max_samples : int
        Most dynamic transforms held per child (the oldest are dropped first).
    """

    def __init__(
        self, cache_time: float = CACHE_TIME, *, max_frames: int = 10_000, max_samples: int = 10_000
    ):
        if not (math.isfinite(cache_time) and cache_time > 0):
            raise InputError(f"cache_time must be a positive number of seconds, got {cache_time!r}")
        for name, value in (("max_frames", max_frames), ("max_samples", max_samples)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"{name} must be a positive whole number, got {value!r}")
        self.cache_time = float(cache_time)
        self.max_frames = max_frames
        self.max_samples = max_samples
        self._links: dict[str, _Link] = {}
        self._parents: set[str] = set()

    # -- filling ------------------------------------------------------------------------------------
    def set_transform(
        self,
        parent: str,
        child: str,
        stamp_ns: int,
        translation: ArrayLike,
        rotation: ArrayLike,
        *,
        static: bool = False,
    ) -> bool:
        """Store one transform placing ``child`` in ``parent``.

        Returns False when it is ignored (older than the cache, a stamp already held, a new child beyond
        ``max_frames``).

        Raises :class:`~deixis.errors.InputError` for a transform no buffer can hold: empty or equal
        frame names, a translation that is not three finite numbers, a rotation that is not a
        non-zero quaternion ``(x, y, z, w)``. (The session checks messages before they get here.)
        """
        parent, child = parent.lstrip("/"), child.lstrip("/")
        if not parent or not child or parent == child:
            raise InputError(f"a transform needs two different frames, got {parent!r} -> {child!r}")
        t = np.asarray(translation, dtype=np.float64)
        q = np.asarray(rotation, dtype=np.float64)
        if t.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise InputError(f"{parent!r} -> {child!r}: expected a finite translation (3) and rotation (4)")
        norm = float(np.linalg.norm(q))
        if norm < 1e-6:
            raise InputError(f"{parent!r} -> {child!r}: the rotation is a zero quaternion")
        q = q / norm
        stamp = int(stamp_ns)
        link = self._links.get(child)
        if link is None:
            if len(self._links) >= self.max_frames:
                return False
        elif link.parent != parent or link.static != static:
            link = None  # a new parent, or a change of kind: a new history
        if link is None:
            link = _Link(parent, static)
            self._links[child] = link
            self._parents = {lk.parent for lk in self._links.values()}
        if static:
            link.stamps, link.translations, link.rotations = [stamp], [t], [q]
            return True
        if link.stamps:
            newest = link.stamps[-1]
            if stamp < newest - round(self.cache_time * 1e9):
                return False  # tf2: TF_OLD_DATA
            i = bisect.bisect_left(link.stamps, stamp)
            if i < len(link.stamps) and link.stamps[i] == stamp:
                return False  # tf2: TF_REPEATED_DATA
        else:
            i = 0
        link.stamps.insert(i, stamp)
        link.translations.insert(i, t)
        link.rotations.insert(i, q)
        cutoff = link.stamps[-1] - round(self.cache_time * 1e9)
        drop = bisect.bisect_left(link.stamps, cutoff)
        drop = max(drop, len(link.stamps) - self.max_samples)
        if drop > 0:
            del link.stamps[:drop], link.translations[:drop], link.rotations[:drop]
        return True

    def clear(self) -> None:
        """Forget every transform (tf2 does this when the clock jumps back)."""
        self._links.clear()
        self._parents.clear()

    # -- queries ------------------------------------------------------------------------------------
    def frames(self) -> tuple[str, ...]:
        """Every frame named so far (children and parents), sorted."""
        return tuple(sorted(set(self._links) | self._parents))

    def parent(self, frame: str) -> str | None:
        """The parent of ``frame``, or None for a root or an unknown frame."""
        link = self._links.get(frame.lstrip("/"))
        return None if link is None else link.parent

    def is_static(self, frame: str) -> bool | None:
        """Whether ``frame``'s transform to its parent is static (None for a root or unknown frame)."""
        link = self._links.get(frame.lstrip("/"))
        return None if link is None else link.static

    def _known(self, frame: str) -> bool:
        return frame in self._links or frame in self._parents

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        chain = [frame]
        seen = {frame}
        while (link := self._links.get(chain[-1])) is not None:
            if link.parent in seen or len(chain) > _MAX_DEPTH:
                raise TransformError(f"the parents of {frame!r} form a loop through {link.parent!r}", "loop")
            chain.append(link.parent)
            seen.add(link.parent)
        return chain

    def _paths(self, target: str, source: str) -> tuple[list[str], list[str]]:
        """The children on the way from ``source`` and from ``target`` up to their common ancestor."""
        for frame in (source, target):
            if not self._known(frame):
                raise TransformError(
                    f"frame {frame!r} does not exist (no transform names it)", "unknown frame"
                )
        up_source, up_target = self._chain(source), self._chain(target)
        in_target = {f: i for i, f in enumerate(up_target)}
        for i, frame in enumerate(up_source):
            if frame in in_target:
                return up_source[:i], up_target[: in_target[frame]]
        raise TransformError(
            f"{source!r} and {target!r} are not connected (their roots are {up_source[-1]!r} and "
            f"{up_target[-1]!r})",
            "not connected",
        )

    def latest_common_time(self, target: str, source: str) -> int | None:
        """The newest stamp at which every dynamic link between the two frames has a transform.

        None when the chain is static.
        """
        path_s, path_t = self._paths(target.lstrip("/"), source.lstrip("/"))
        newest = [self._links[c].stamps[-1] for c in path_s + path_t if not self._links[c].static]
        return min(newest) if newest else None

    def lookup(
        self, target: str, source: str, stamp_ns: int | None = None, *, tolerance_ns: int = 0
    ) -> NDArray[np.float64]:
        """The 4x4 ``source2target`` at ``stamp_ns``: ``p_in_target = M @ [p_in_source, 1]``.

        ``stamp_ns`` None: the latest common time. ``tolerance_ns``: a stamp at most this far beyond a
        link's first or last transform takes that transform (for stamps that went through floating
        point; tf2 has none). Raises :class:`TransformError` (module docstring).
        """
        target, source = target.lstrip("/"), source.lstrip("/")
        if target == source:
            return np.eye(4)
        path_s, path_t = self._paths(target, source)
        if stamp_ns is None:
            newest = [self._links[c].stamps[-1] for c in path_s + path_t if not self._links[c].static]
            stamp = min(newest) if newest else None
        else:
            stamp = int(stamp_ns)

        def up(path: list[str]) -> NDArray[np.float64]:
            out = np.eye(4)
            for child in path:
                try:
                    out = self._links[child].at(child, stamp, tolerance_ns) @ out
                except TransformError as err:
                    raise TransformError(
                        f"no transform from {source!r} to {target!r} at "
                        f"{_seconds(stamp) if stamp is not None else 'the latest time'}: {err}",
                        err.kind,
                    ) from None
            return out

        source2ancestor = up(path_s)
        target2ancestor = up(path_t)
        ancestor2target = np.eye(4)
        rot_t = target2ancestor[:3, :3].T
        ancestor2target[:3, :3] = rot_t
        ancestor2target[:3, 3] = -rot_t @ target2ancestor[:3, 3]
        return ancestor2target @ source2ancestor

    def can_transform(self, target: str, source: str, stamp_ns: int | None = None) -> bool:
        """Whether :meth:`lookup` would succeed."""
        try:
            self.lookup(target, source, stamp_ns)
        except TransformError:
            return False
        return True
