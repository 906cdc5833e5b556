"""Benchmarks behind ``deixis bench``: speed as ratios against fixed anchors run in the same process.

Each module in :data:`BENCH_MODULES` defines ``BENCHMARKS``, a dict of name -> function taking a
:class:`BenchContext` and returning a :class:`BenchResult`. A benchmark times the product's code path
and an *anchor* on the same input: a fixed, well-known piece of work whose cost does not depend on how
deixis is written (a memory pass over the points, decoding the depth PNG, Open3D's usual pipeline with
``--anchor open3d``), so the report reads "5x a memory pass" or "400x faster than Open3D", which
survives a slower or busier machine better than milliseconds do. Product and anchor are timed
interleaved (:func:`time_interleaved`: rounds of each in turn, the median of the rounds' medians and
their range), so load that comes and goes falls on both.

A plain *reference* implementation (numpy loops, the textbook algorithm) is still run where one
exists, but for correctness (do the answers agree?): its own time swings with machine load (up to 19x
on the shared 2-core machine) and is reported, not used as the yardstick.

Timings are single-threaded by default (numba and BLAS threads pinned to one): two cores are too noisy
to share.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from deixis.errors import InputError

__all__ = [
    "ANCHORS",
    "BENCH_MODULES",
    "DEFAULT_DATA",
    "MAX_REPEAT",
    "MAX_THREADS",
    "BenchContext",
    "BenchResult",
    "Timing",
    "all_benchmarks",
    "time_call",
    "time_interleaved",
]

#: The real RGB-D frames (``../shared/data/rgbd-pointing`` beside the repository), when present.
DEFAULT_DATA = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "rgbd-pointing"

#: Anchors that need an optional package (``deixis bench --anchor NAME``).
ANCHORS = ("open3d",)

#: Modules contributing benchmarks; one not (yet) present is skipped.
BENCH_MODULES = (
    "deixis.bench.resolve",
    "deixis.bench.perception",
    "deixis.bench.commands",
    "deixis.bench.gesture",
    "deixis.bench.rgbd",
    "deixis.bench.ros",
)

#: Most timed runs per benchmark, and most threads, a context accepts (beyond them: a typo).
MAX_REPEAT = 100_000
MAX_THREADS = 1024


@dataclass(frozen=True)
class BenchContext:
    """Shared settings: ``repeat`` timed runs (the median is reported), a seed, quick mode.

    ``data``: the folder of real RGB-D frames (``depth/*.png`` and ``cam_params_realsense.json``); the
    real-frame benchmarks say they were skipped without it. ``anchors``: optional anchors to run
    (:data:`ANCHORS`). ``threads``: the resolver kernel's threads.
    """

    repeat: int = 20
    seed: int = 0
    quick: bool = False
    data: Path | None = DEFAULT_DATA
    anchors: tuple[str, ...] = ()
    threads: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.repeat, bool) or not isinstance(self.repeat, int):
            raise InputError(f"repeat must be an integer, got {self.repeat!r}")
        if not 1 <= self.repeat <= MAX_REPEAT:
            raise InputError(f"repeat must be between 1 and {MAX_REPEAT} timed runs, got {self.repeat}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")
        unknown = [a for a in self.anchors if a not in ANCHORS]
        if unknown:
            raise InputError(f"unknown anchor {unknown[0]!r}; expected one of {', '.join(ANCHORS)}")
        if not 1 <= self.threads <= MAX_THREADS:
            raise InputError(f"threads must be between 1 and {MAX_THREADS}, got {self.threads}")

    def frames(self) -> Path | None:
        """The real-frames folder if it holds depth frames and the intrinsics, else None."""
        if self.data is None:
            return None
        depth, intrinsics = self.data / "depth" / "00000.png", self.data / "cam_params_realsense.json"
        return self.data if depth.is_file() and intrinsics.is_file() else None


@dataclass(frozen=True)
class Timing:
    """Seconds: the median of the rounds' medians, and the smallest and largest round median."""

    median: float
    low: float
    high: float


@dataclass(frozen=True)
class BenchResult:
    """One benchmark's outcome: the product's median time, its anchor's, the reference's, and notes.

    ``anchor`` names the anchor and ``anchor_seconds`` is its time on the same input (module docstring);
    ``seconds_range`` the product's round medians' range. ``reference``/``reference_seconds``: the plain
    implementation, run for correctness.
    """

    name: str
    description: str
    seconds: float
    reference_seconds: float | None = None
    reference: str | None = None
    extra: dict[str, float | str] = field(default_factory=dict)
    anchor: str | None = None
    anchor_seconds: float | None = None
    seconds_range: tuple[float, float] | None = None

    @property
    def speedup(self) -> float | None:
        """``reference_seconds / seconds`` (how many times faster than the reference)."""
        if self.reference_seconds is None or self.seconds <= 0:
            return None
        return self.reference_seconds / self.seconds

    @property
    def anchor_ratio(self) -> float | None:
        """``seconds / anchor_seconds``: how many times the anchor's time this takes (below 1: faster)."""
        if self.anchor_seconds is None or self.anchor_seconds <= 0 or self.seconds <= 0:
            return None
        return self.seconds / self.anchor_seconds


def time_call(fn: Callable[[], object], repeat: int, warmup: int = 2) -> float:
    """Median wall time in seconds of ``fn()`` over ``repeat`` runs after ``warmup`` untimed runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    times.sort()
    return times[len(times) // 2]


def time_interleaved(
    fns: dict[str, Callable[[], object]], repeat: int, rounds: int = 5, warmup: int = 2
) -> dict[str, Timing]:
    """Each of ``fns`` timed in ``rounds`` rounds, taking turns, ``repeat`` calls per function and round.

    The median of every round and function, then per function the median over rounds and their range:
    product and anchor see the same load.
    """
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    medians: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(max(1, rounds)):
        for name, fn in fns.items():
            times = []
            for _ in range(max(1, repeat)):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            times.sort()
            medians[name].append(times[len(times) // 2])
    out = {}
    for name, ms in medians.items():
        ms.sort()
        out[name] = Timing(ms[len(ms) // 2], ms[0], ms[-1])
    return out


def pin_single_thread() -> None:
    """Ask numba and BLAS for one thread (call before they are imported for full effect)."""
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def all_benchmarks() -> dict[str, Callable[[BenchContext], BenchResult]]:
    """Every registered benchmark, by name."""
    found: dict[str, Callable[[BenchContext], BenchResult]] = {}
    for name in BENCH_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue
            raise
        found.update(module.BENCHMARKS)
    return found
