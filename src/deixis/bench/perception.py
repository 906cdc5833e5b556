"""Benchmarks of the perception front end (Secs. 6.1, 8.1): depth -> cloud -> plane -> objects.

The frame is the separation experiment's: a rendered 640x480 Kinect frame of a table with two coke
cans (:func:`deixis.sim.render.tabletop_scene`). ``perception.tracked`` runs the front end with the
plane tracked from the previous frame, ``perception.reestimated`` runs RANSAC on every frame. The
in-process reference is the straightforward numpy/scipy pipeline that Open3D's ``segment_plane`` +
``cluster_dbscan`` stands for: the cloud in numpy, RANSAC scoring every hypothesis on the full cloud,
a least-squares refit, then Euclidean clustering of the points above the plane with a k-d tree
(``scipy.spatial.cKDTree`` fixed-radius pairs and connected components). Open3D itself (about
0.4 s per frame here) is not a dependency and is not run.

With ``../shared/data/rgbd-pointing`` present, ``perception.real_*`` time the MIT RealSense frame 0,
whose seated person, sofa and wall leave 212k of the 307k pixels above the floor band (the worst
case for the labelling sweep; ``object_pixels``). ``perception.groundtruth`` reports the
corner-to-3D accuracy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult, time_call

__all__ = ["BENCHMARKS", "reference_front_end"]

_SHARED = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "rgbd-pointing"


def _tabletop(seed: int) -> Any:
    from deixis.sim.render import render, robot_camera, tabletop_scene

    return render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=seed)


def reference_front_end(
    depth: np.ndarray[Any, Any],
    intrinsics: Any,
    *,
    threshold: float = 0.015,
    iterations: int = 200,
    tolerance: float = 0.02,
    min_points: int = 100,
    rng: int = 0,
) -> list[np.ndarray[Any, Any]]:
    """The plain numpy/scipy front end: the point index groups of the clusters above the plane."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from deixis.perception.cloud import cloud_from_depth_numpy

    gen = np.random.default_rng(rng)
    pts = cloud_from_depth_numpy(depth, intrinsics).reshape(-1, 3).astype(np.float64)
    pts = pts[np.isfinite(pts[:, 2])]
    best, best_count = None, -1
    for _ in range(iterations):
        a, b, c = pts[gen.choice(pts.shape[0], 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n /= norm
        d = -n @ a
        count = int(np.count_nonzero(np.abs(pts @ n + d) <= threshold))
        if count > best_count:
            best, best_count = (n, d), count
    assert best is not None
    n, d = best
    inl = pts[np.abs(pts @ n + d) <= threshold]
    centroid = inl.mean(axis=0)
    n = np.linalg.svd(inl - centroid, full_matrices=False)[2][-1]
    d = -n @ centroid
    if d < 0:
        n, d = -n, -d
    height = pts @ n + d
    cand = pts[(height > threshold) & (height < 3.0)]
    tree = cKDTree(cand)
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cand), len(cand)))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    return [np.flatnonzero(labels == k) for k in np.flatnonzero(sizes >= min_points)]


def _stages(segmenter: Any, depth: Any, repeat: int) -> dict[str, float | str]:
    """Median milliseconds of the tracked front end's two pixel sweeps, each timed alone on the same frame.

    ``cloud_ms`` (depth -> cloud + the tracked plane's moments) and ``label_ms`` (the labelling and the merge
    of runs into components), and the frame's ``object_pixels`` (above the plane band, below ``max_height``:
    what the labelling has to join). The rest of a frame (the plane refit, the object rules, building the
    Scene) is mostly Python and numpy, which run slower inside the pipeline than alone, from caches the sweeps
    have just emptied, so it is not reported as a difference.
    """
    from deixis.perception import kernels
    from deixis.perception.objects import plane_frame

    k, cfg, b = segmenter.intrinsics, segmenter.config, segmenter._buffers
    plane = segmenter.tracker.plane
    flat = segmenter.cloud.reshape(-1, 3)
    p4 = np.array([*plane.normal, plane.offset])
    ref = -plane.offset * plane.normal
    moments = np.zeros(11)
    rows, origin = plane_frame(plane)
    thr = cfg.plane.threshold

    def cloud() -> None:
        kernels.depth_to_cloud_moments(
            depth, 0.001, k.fx, k.fy, k.cx, k.cy, cfg.min_depth, cfg.max_depth, p4, thr, ref, flat, moments
        )

    def label() -> int:
        n_runs, n_pix = kernels.label_runs(
            flat, k.width, p4, rows, thr, cfg.min_height, cfg.max_height, cfg.jump_abs, cfg.jump_quad,
            b.labels, b.parent, b.run_start, b.run_len, b.run_low, b.run_sum, b.run_lo, b.run_hi,
            cfg.max_object_height,
        )  # fmt: skip
        kernels.merge_runs(
            n_runs, k.width, b.parent, b.run_comp, b.run_start, b.run_len, b.run_low, b.run_sum,
            b.run_lo, b.run_hi, rows, origin, b.counts, b.counts_low, b.sums, b.lo, b.hi, b.bbox,
        )  # fmt: skip
        return int(n_pix)

    return {
        "cloud_ms": time_call(cloud, repeat) * 1e3,
        "label_ms": time_call(label, repeat) * 1e3,
        "object_pixels": float(label()),
    }


def _front_end(
    depth: Any, intrinsics: Any, config: Any, ctx: BenchContext, names: tuple[str, str], what: str
) -> dict[str, BenchResult]:
    from deixis.perception.segment import SceneSegmenter

    tracked = SceneSegmenter(intrinsics, config, track=True, rng=ctx.seed)
    tracked.segment(depth)  # the first frame estimates the plane
    fresh = SceneSegmenter(intrinsics, config, track=False, rng=ctx.seed)
    scene = fresh.segment(depth)
    t_tracked = time_call(lambda: tracked.segment(depth), ctx.repeat)
    stages = _stages(tracked, depth, ctx.repeat) if np.issubdtype(depth.dtype, np.integer) else {}
    t_fresh = time_call(lambda: fresh.segment(depth), ctx.repeat)
    ref_repeat = 1 if ctx.quick else max(1, ctx.repeat // 10)
    t_ref = time_call(
        lambda: reference_front_end(depth, intrinsics, threshold=config.plane.threshold), ref_repeat, warmup=0
    )
    reference = "numpy cloud + full-cloud RANSAC (200 hypotheses) + LS refit + cKDTree Euclidean clusters"
    common = {"objects": float(len(scene)), "open3d_context_s": 0.4}
    return {
        "tracked": BenchResult(
            names[0],
            f"{what}: depth -> cloud -> tracked plane -> objects",
            t_tracked,
            t_ref,
            reference,
            {**common, "budget_ms": 3.0, **stages},
        ),
        "reestimated": BenchResult(
            names[1],
            f"{what}: depth -> cloud -> RANSAC plane -> objects",
            t_fresh,
            t_ref,
            reference,
            {**common, "budget_ms": 6.0},
        ),
    }


_cache: dict[str, Any] = {}


def _tabletop_results(ctx: BenchContext) -> dict[str, BenchResult]:
    key = f"tabletop-{ctx.repeat}-{ctx.seed}-{ctx.quick}"
    if key not in _cache:
        from deixis.perception.segment import SegmentConfig

        frame = _tabletop(ctx.seed)
        names = ("perception.tracked", "perception.reestimated")
        what = "rendered 640x480 tabletop, 2 cans"
        _cache[key] = _front_end(frame.depth, frame.intrinsics, SegmentConfig(), ctx, names, what)
    out: dict[str, BenchResult] = _cache[key]
    return out


def tracked(ctx: BenchContext) -> BenchResult:
    """Front end with the plane tracked, on the rendered tabletop frame."""
    return _tabletop_results(ctx)["tracked"]


def reestimated(ctx: BenchContext) -> BenchResult:
    """Front end with RANSAC on every frame, on the rendered tabletop frame."""
    return _tabletop_results(ctx)["reestimated"]


def _real_results(ctx: BenchContext) -> dict[str, BenchResult] | None:
    if not (_SHARED / "depth" / "00000.png").is_file():
        return None
    key = f"real-{ctx.repeat}-{ctx.seed}-{ctx.quick}"
    if key not in _cache:
        from deixis.perception.cloud import read_depth
        from deixis.perception.intrinsics import load_intrinsics
        from deixis.perception.segment import preset

        intrinsics = load_intrinsics(_SHARED / "cam_params_realsense.json")
        depth = read_depth(_SHARED / "depth" / "00000.png")
        names = ("perception.real_tracked", "perception.real_reestimated")
        _cache[key] = _front_end(depth, intrinsics, preset("realsense"), ctx, names, "MIT RealSense frame 0")
    out: dict[str, BenchResult] = _cache[key]
    return out


def real_tracked(ctx: BenchContext) -> BenchResult:
    """Tracked front end on a real frame (skipped, with a note, without ../shared)."""
    res = _real_results(ctx)
    if res is None:
        return BenchResult("perception.real_tracked", "skipped: ../shared/data/rgbd-pointing not found", 0.0)
    return res["tracked"]


def real_reestimated(ctx: BenchContext) -> BenchResult:
    """Re-estimating front end on a real frame (skipped, with a note, without ../shared)."""
    res = _real_results(ctx)
    if res is None:
        return BenchResult(
            "perception.real_reestimated", "skipped: ../shared/data/rgbd-pointing not found", 0.0
        )
    return res["reestimated"]


def cloud(ctx: BenchContext) -> BenchResult:
    """Depth -> organized cloud alone (numba) against numpy."""
    from deixis.perception.cloud import cloud_from_depth, cloud_from_depth_numpy

    frame = _tabletop(ctx.seed)
    out = np.empty((480, 640, 3), dtype=np.float32)
    t = time_call(lambda: cloud_from_depth(frame.depth, frame.intrinsics, out=out), ctx.repeat)
    t_ref = time_call(lambda: cloud_from_depth_numpy(frame.depth, frame.intrinsics), max(1, ctx.repeat // 4))
    return BenchResult(
        "perception.cloud", "640x480 depth -> organized cloud", t, t_ref, "numpy mgrid arithmetic"
    )


def groundtruth(ctx: BenchContext) -> BenchResult:
    """Sec. 6.1 ground truth on rendered checkerboards (table and wall, Kinect noise).

    Time per frame of corners + local planes + rays for 20 targets, and the largest 3D error in millimetres.
    """
    from deixis.perception.groundtruth import targets_from_corners
    from deixis.sim.render import DepthNoise, Marker, render, robot_camera, tabletop_scene

    z, x = np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
    markers = (
        Marker(np.array([0.85, 0.25, 0.75]), z, size=0.12, cells=2, up=np.array([1.0, 0.0, 0.0])),
        Marker(np.array([0.8, -0.3, 0.75]), z, size=0.16, cells=4, up=np.array([1.0, 0.2, 0.0])),
        Marker(np.array([2.0, 0.3, 0.8]), x, size=0.14, cells=2),
        Marker(np.array([2.0, -0.45, 0.7]), x, size=0.16, cells=4),
    )
    frame = render(
        tabletop_scene(None, markers=markers, wall_x=2.0), robot_camera(), noise=DepthNoise(edge_width=0),
        supersample=4, rng=ctx.seed,
    )  # fmt: skip
    truth = frame.to_camera(np.concatenate([m.corners() for m in markers]))
    clicked = frame.intrinsics.project(truth) + np.random.default_rng(ctx.seed).uniform(
        -1.5, 1.5, (len(truth), 2)
    )

    def run() -> Any:
        return targets_from_corners(frame.color, frame.depth, frame.intrinsics, pixels=clicked, radius=25)

    targets = run()
    err = np.linalg.norm(np.array([t.point for t in targets]) - truth, axis=1)
    t = time_call(run, max(1, ctx.repeat // 4))
    return BenchResult(
        "perception.groundtruth",
        f"{len(truth)} checkerboard corners -> 3D (rendered, Kinect noise, 1.1-2.3 m)",
        t,
        extra={"max_error_mm": float(err.max() * 1000), "mean_error_mm": float(err.mean() * 1000)},
    )


BENCHMARKS = {
    "perception.tracked": tracked,
    "perception.reestimated": reestimated,
    "perception.real_tracked": real_tracked,
    "perception.real_reestimated": real_reestimated,
    "perception.cloud": cloud,
    "perception.groundtruth": groundtruth,
}
