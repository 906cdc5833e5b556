"""Benchmarks of target resolution (paper Sec. 5): a large point-cloud scene in one frame.

The anchor is a memory pass: ``numpy.sum`` over the same float32 points (``(n, 3)``, 12 bytes a point),
timed interleaved with the resolver: the least any pass over the cloud costs on this machine, so
"5x a memory pass" means the resolver costs five reads of its input. The float64 numpy reference
(:func:`deixis.model.kernel.angular_distances_numpy`) checks the answers: ``max_error`` is the largest
difference of an object's ``D``, ``error_bound`` the kernel's proved bound there.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult, time_interleaved

__all__ = ["BENCHMARKS"]

MEMORY_PASS = "numpy sum over the same float32 points (a memory pass)"


def _scene(n_points: int, n_objects: int, seed: int) -> tuple[Any, Any, Any]:
    """The paper's Target-2 model, a pose pointing at a table, and ``n_objects`` float32 point objects."""
    from deixis.model.angular import AngularErrorModel
    from deixis.resolve.candidates import Candidates
    from deixis.sim.people import SyntheticPerson

    rng = np.random.default_rng(seed)
    person = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(-1.0, 0.0, 0.0))
    pose = person.point_at([1.0, 0.0, 0.8])
    centres = np.column_stack(
        [rng.uniform(0.6, 1.4, n_objects), rng.uniform(-0.8, 0.8, n_objects), np.full(n_objects, 0.8)]
    )
    sizes = np.diff(np.linspace(0, n_points, n_objects + 1).astype(np.int64))
    objects = [
        (f"obj{i}", (c + rng.normal(0.0, 0.03, (int(k), 3))).astype(np.float32))
        for i, (c, k) in enumerate(zip(centres, sizes, strict=True))
    ]
    return AngularErrorModel.from_preset("NI-Elbow-Hand/T2"), pose, Candidates.from_objects(objects)


def _new_frame(pose: Any) -> Any:
    """``pose`` with no ray read yet, as a new frame's pose: a pose keeps the rays it has read."""
    pose.__dict__["_rays"].clear()
    return pose


def _check(model: Any, pose: Any, cands: Any) -> dict[str, float | str]:
    """The resolver's object distances against the float64 reference, and the kernel's bound."""
    from deixis.model.kernel import angular_distances_numpy, distance_error_bound

    d, _ = cands.nearest(model, pose, arm="right")
    origin, rot = model._hand(pose, "right")
    pts = cands.points.astype(np.float64)
    ref = angular_distances_numpy(pts, origin, rot, model.mean_, model.covariance_)
    ref_min = np.minimum.reduceat(ref, cands.offsets[:-1])
    finite = np.isfinite(ref_min)
    bound = distance_error_bound(model.covariance_, model.mean_, distance=ref_min[finite])
    return {
        "max_error": float(np.max(np.abs(d[finite] - ref_min[finite]))),
        "error_bound": float(np.min(bound)),
    }


def resolve_cloud_300k(ctx: BenchContext) -> BenchResult:
    """Resolve 20 objects of 300k float32 points in total against a memory pass over them."""
    from deixis.model import kernel
    from deixis.resolve.decide import resolve

    n = 30_000 if ctx.quick else 300_000
    model, pose, cands = _scene(n, 20, ctx.seed)
    kernel.load()
    kernel.set_threads(ctx.threads)
    pts = cands.points
    t = time_interleaved(
        {
            "resolve": lambda: resolve(model, _new_frame(pose), cands, arm="right"),
            "kernel": lambda: model.object_distances(_new_frame(pose), pts, cands.offsets, arm="right"),
            "memory": lambda: pts.sum(),
        },
        max(1, ctx.repeat // 5),
    )
    ref_repeat = 1 if ctx.quick else 3
    t_ref = time_interleaved({"ref": lambda: _reference(model, pose, cands)}, ref_repeat, rounds=1)["ref"]
    extra: dict[str, float | str] = {
        "points": float(n),
        "ns_per_point": t["resolve"].median / n * 1e9,
        "kernel_ms": t["kernel"].median * 1e3,
        "kernel_x_memory_pass": t["kernel"].median / t["memory"].median,
        "memory_pass_ms": t["memory"].median * 1e3,
        "threads": float(ctx.threads),
        "decision": resolve(model, pose, cands, arm="right").decision,
        **_check(model, pose, cands),
    }
    return BenchResult(
        name="resolve.cloud_300k",
        description=f"resolve {n:,} float32 points in 20 objects (one 30 Hz frame = 33 ms)",
        seconds=t["resolve"].median,
        reference_seconds=t_ref.median,
        reference="plain float64 numpy (transform, atan2, Mahalanobis, reduceat)",
        extra=extra,
        anchor=MEMORY_PASS,
        anchor_seconds=t["memory"].median,
        seconds_range=(t["resolve"].low, t["resolve"].high),
    )


def _reference(model: Any, pose: Any, cands: Any) -> object:
    from deixis.model.kernel import angular_distances_numpy
    from deixis.resolve.decide import decide

    origin, rot = model._hand(pose, "right")
    d = angular_distances_numpy(cands.points, origin, rot, model.mean_, model.covariance_)
    return decide(np.minimum.reduceat(d, cands.offsets[:-1]))


def resolve_scaling(ctx: BenchContext) -> BenchResult:
    """The kernel's time per point: linear in points (30k to 3M), flat in objects (1 to 2000)."""
    from deixis.model import kernel

    kernel.load()
    kernel.set_threads(ctx.threads)
    extra: dict[str, float | str] = {}
    cases = [(30_000, 20), (300_000, 20), (3_000_000, 20), (300_000, 1), (300_000, 200), (300_000, 2000)]
    if ctx.quick:
        cases = [(30_000, 20), (30_000, 200)]
    for n, m in cases:
        model, pose, cands = _scene(n, m, ctx.seed)
        repeat = max(1, ctx.repeat // (5 * max(1, n // 300_000)))

        def run(model: Any = model, pose: Any = pose, cands: Any = cands) -> object:
            return model.object_distances(pose, cands.points, cands.offsets, arm="right")

        t = time_interleaved({"kernel": run}, repeat, rounds=3)["kernel"]
        extra[f"ns_per_point_{n // 1000}k_{m}obj"] = t.median / n * 1e9
    main = cases[1] if len(cases) > 2 else cases[0]
    base = float(extra[f"ns_per_point_{main[0] // 1000}k_{main[1]}obj"])
    spread = max(float(v) for v in extra.values()) / min(float(v) for v in extra.values())
    return BenchResult(
        "resolve.scaling",
        f"the kernel on {main[0]:,} points / {main[1]} objects; ns a point from 30k to 3M points and 1 to "
        f"2000 objects in the JSON (largest / smallest: {spread:.2f})",
        base * 1e-9 * main[0],
        extra={**extra, "largest_over_smallest": spread},
    )


def resolve_threads(ctx: BenchContext) -> BenchResult:
    """The kernel on 300k points, two threads against one (the optional threaded kernel)."""
    from deixis.model import kernel

    kernel.load()
    n = 30_000 if ctx.quick else 300_000
    model, pose, cands = _scene(n, 20, ctx.seed)
    origin, rot = model._hand(pose, "right")

    def run(threads: int) -> object:
        return kernel.nearest_points(
            cands.points, cands.offsets, origin, rot, model.mean_, model.covariance_, threads=threads
        )

    t = time_interleaved({"one": lambda: run(1), "two": lambda: run(2)}, max(1, ctx.repeat // 5))
    return BenchResult(
        "resolve.threads",
        f"the kernel on {n:,} points with 2 threads (against 1 thread, the anchor)",
        t["two"].median,
        anchor="the same kernel on 1 thread",
        anchor_seconds=t["one"].median,
        seconds_range=(t["two"].low, t["two"].high),
        extra={"cpus": float(os.cpu_count() or 1)},
    )


def resolve_points_27(ctx: BenchContext) -> BenchResult:
    """Resolve 27 point targets (an ATHCC-sized grid): the per-gesture cost of the resolver."""
    from deixis.resolve.candidates import Candidates
    from deixis.resolve.decide import resolve

    model, pose, _ = _scene(20, 1, ctx.seed)
    g = np.stack(np.meshgrid([0.5, 1.0, 1.5], [-0.5, 0.0, 0.5], [0.3, 0.8, 1.3], indexing="ij"), -1).reshape(
        -1, 3
    )
    cands = Candidates.from_points([f"T{i}" for i in range(27)], g)
    t = time_interleaved(
        {"resolve": lambda: resolve(model, _new_frame(pose), cands, arm="right")}, ctx.repeat * 2
    )
    r = t["resolve"]
    what = "resolve one gesture against 27 point targets"
    return BenchResult("resolve.points_27", what, r.median, seconds_range=(r.low, r.high))


BENCHMARKS = {
    "resolve.cloud_300k": resolve_cloud_300k,
    "resolve.scaling": resolve_scaling,
    "resolve.threads": resolve_threads,
    "resolve.points_27": resolve_points_27,
}
