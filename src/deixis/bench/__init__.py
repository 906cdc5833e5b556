"""Benchmarks behind ``deixis bench``: speed as ratios against a reference run in the same process.

Each module in :data:`BENCH_MODULES` defines ``BENCHMARKS``, a dict of name -> function taking a
:class:`BenchContext` and returning a :class:`BenchResult`. A benchmark times the product's code path
and, where one exists, a reference implementation (a plain numpy loop, the literal algorithm, a
well-known library) on the same input, so the report reads "x times faster than the reference", which
survives a slower machine better than milliseconds do. Timings are single-threaded by default
(numba and BLAS threads pinned to one): two cores are too noisy to share.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from deixis.errors import InputError

__all__ = [
    "BENCH_MODULES",
    "MAX_REPEAT",
    "MAX_THREADS",
    "BenchContext",
    "BenchResult",
    "all_benchmarks",
    "time_call",
]

#: Modules contributing benchmarks; one not (yet) present is skipped.
BENCH_MODULES = (
    "deixis.bench.resolve",
    "deixis.bench.perception",
    "deixis.bench.gesture",
    "deixis.bench.ros",
)

#: Most timed runs per benchmark, and most threads, a context accepts (beyond them: a typo).
MAX_REPEAT = 100_000
MAX_THREADS = 1024


@dataclass(frozen=True)
class BenchContext:
    """Shared settings: ``repeat`` timed runs (the median is reported), a seed, quick mode."""

    repeat: int = 20
    seed: int = 0
    quick: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.repeat, bool) or not isinstance(self.repeat, int):
            raise InputError(f"repeat must be an integer, got {self.repeat!r}")
        if not 1 <= self.repeat <= MAX_REPEAT:
            raise InputError(f"repeat must be between 1 and {MAX_REPEAT} timed runs, got {self.repeat}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")


@dataclass(frozen=True)
class BenchResult:
    """One benchmark's outcome: the product's median time, the reference's (if any), and notes."""

    name: str
    description: str
    seconds: float
    reference_seconds: float | None = None
    reference: str | None = None
    extra: dict[str, float | str] = field(default_factory=dict)

    @property
    def speedup(self) -> float | None:
        """``reference_seconds / seconds`` (how many times faster than the reference)."""
        if self.reference_seconds is None or self.seconds <= 0:
            return None
        return self.reference_seconds / self.seconds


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
