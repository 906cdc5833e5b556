"""Compile every numba kernel ahead of first use (``deixis warmup``): no user waits seconds on a command.

numba compiles a kernel the first time it is called with a new combination of argument types, and
keeps the machine code in an on-disk cache; after an install, the front end's kernels alone take about
7 s to compile. :func:`warm_kernels` runs the real code paths on tiny synthetic inputs (a rendered
80x60 frame segmented three ways, with integer and float depth; object clouds of float32 and float64
points, writeable and read-only, through the resolver kernel; the renderer itself), so that every
signature the library uses is compiled once and later commands load it from the cache.

Where the cache lives (decision: numba's own rules, reported, not changed): beside each module in
``__pycache__`` when that folder is writable (an editable or a user install), otherwise numba's
user-wide cache (``~/.cache/numba``), and under ``NUMBA_CACHE_DIR`` when that is set. A read-only
install (a system site-packages, a container image) therefore needs either a writable home or
``NUMBA_CACHE_DIR`` pointing at a writable, persistent folder, set for ``deixis warmup`` and for every
later run alike (the cache is found by the same variable). Where no location is writable numba cannot
cache at all and every process would compile again; :func:`warm_kernels` raises :class:`OutputError`
with that advice instead of compiling for nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from deixis.errors import OutputError

__all__ = ["KernelGroup", "warm_kernels"]


@dataclass(frozen=True)
class KernelGroup:
    """What warming one group of kernels did.

    ``name`` (``resolve``, ``perception``, ``render``), wall ``seconds``, how many signatures were
    ``compiled`` (cache misses), ``loaded`` from the cache, or ``ready`` already (this process had them
    loaded before), and the cache folder numba chose.
    """

    name: str
    seconds: float
    compiled: int
    loaded: int
    cache_dir: str | None
    ready: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The ``--json`` form."""
        return {
            "group": self.name,
            "seconds": round(self.seconds, 3),
            "compiled": self.compiled,
            "loaded": self.loaded,
            "ready": self.ready,
            "cache_dir": self.cache_dir,
        }


def _dispatchers(holders: list[Any]) -> list[Any]:
    from numba.core.registry import CPUDispatcher

    found: list[Any] = []
    for holder in holders:
        values = vars(holder).values() if isinstance(holder, ModuleType) else [holder]
        found.extend(v for v in values if isinstance(v, CPUDispatcher))
    return found


def _counts(dispatchers: list[Any]) -> tuple[int, int, str | None]:
    """Cache hits and misses so far (numba counts them per process), and the cache folder."""
    hits = misses = 0
    where = None
    for d in dispatchers:
        stats = d.stats
        hits += sum(stats.cache_hits.values())
        misses += sum(stats.cache_misses.values())
        where = where or stats.cache_path
    return hits, misses, where


def _group(name: str, holders: Callable[[], list[Any]], run: Callable[[], object]) -> KernelGroup:
    before = _dispatchers(holders())
    hits0, misses0, _ = _counts(before)
    ready = sum(len(d.overloads) for d in before)
    t0 = time.perf_counter()
    run()
    seconds = time.perf_counter() - t0
    hits, misses, where = _counts(_dispatchers(holders()))
    return KernelGroup(name, seconds, misses - misses0, hits - hits0, where, ready)


def _resolve_holders() -> list[Any]:
    from deixis.model import kernel_numba

    return [kernel_numba]


def _render_holders() -> list[Any]:
    from deixis.sim import render

    return [] if render._kernel is None else [render._kernel]


def _perception_holders() -> list[Any]:
    from deixis.perception import kernels

    return [kernels]


def _resolve() -> None:
    from deixis.model import kernel

    kernel.load()
    rng = np.random.default_rng(0)
    rot = np.eye(3)
    for dtype in (np.float32, np.float64):
        pts = rng.normal(size=(kernel.NUMPY_MAX_POINTS, 3)).astype(dtype) + [0.0, 0.0, 2.0]
        frozen = pts.copy()
        frozen.flags.writeable = False  # a Scene's points are read-only
        for p in (pts, frozen):
            off = np.array([0, 10, p.shape[0]])
            kernel.nearest_points(p, off, np.zeros(3), rot, np.zeros(2), np.eye(2), backend="numba")
            kernel.angular_distances(p, np.zeros(3), rot, np.zeros(2), np.eye(2), backend="numba")
    kernel.atan2_f32(np.ones(4, dtype=np.float32), np.ones(4, dtype=np.float32))


def _frame() -> Any:
    from deixis.perception.intrinsics import Intrinsics
    from deixis.sim.render import render, robot_camera, tabletop_scene

    small = Intrinsics(fx=66.0, fy=66.0, cx=39.5, cy=29.5, width=80, height=60)
    return render(tabletop_scene(0.1), robot_camera(), small, supersample=1, rng=0)


def _render() -> None:
    _frame()


def _perception() -> None:
    from deixis.perception.cloud import cloud_from_depth
    from deixis.perception.segment import SceneSegmenter, segment_cloud, segment_points

    frame = _frame()
    k = frame.intrinsics
    metres = frame.depth.astype(np.float64) / 1000.0
    for depth in (frame.depth, metres.astype(np.float32), metres):
        tracked = SceneSegmenter(k, track=True, rng=0)
        for _ in range(2):  # RANSAC, then the tracked plane
            tracked.segment(depth)
        SceneSegmenter(k, track=False, rng=0).segment(depth)
        cloud_from_depth(depth, k)
    cloud = cloud_from_depth(frame.depth, k)
    segment_cloud(cloud, rng=0)
    flat = cloud.reshape(-1, 3)
    segment_points(flat[np.isfinite(flat[:, 2])].astype(np.float64), rng=0)


def warm_kernels(progress: Callable[[str], None] | None = None) -> list[KernelGroup]:
    """Compile (or load) every kernel the library uses; what each group did, in order.

    ``progress`` is called with each group's name before it runs. Raises :class:`OutputError` when numba
    has nowhere to cache (module docstring).
    """
    groups: list[KernelGroup] = []
    for name, holders, run in (
        ("resolve", _resolve_holders, _resolve),
        ("render", _render_holders, _render),
        ("perception", _perception_holders, _perception),
    ):
        if progress is not None:
            progress(name)
        try:
            groups.append(_group(name, holders, run))
        except RuntimeError as err:
            if "cannot cache" not in str(err):
                raise
            raise OutputError(
                "numba cannot cache the compiled kernels: neither the package's __pycache__ folders nor "
                "the user cache (~/.cache/numba) is writable, so every run would compile again; set "
                "NUMBA_CACHE_DIR to a writable folder, for 'deixis warmup' and for every later run"
            ) from err
    return groups
