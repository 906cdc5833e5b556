"""Benchmarks of the perception front end (Secs. 6.1, 8.1): depth -> cloud -> plane -> objects.

Frames: a rendered 640x480 Kinect frame of a table with two coke cans (:func:`deixis.sim.render.
tabletop_scene`), and, from the data folder (``--data``, by default ``../shared/data/rgbd-pointing``; the
benchmarks say when they skip), the MIT RealSense frame 0, whose seated person, sofa and wall leave 212k
of the 307k pixels above the floor band (the worst case for the labelling sweep; ``object_pixels``).
``*.tracked`` runs the front end with the plane tracked from the previous frame, ``*.reestimated`` runs
RANSAC on every frame.

Anchors (:mod:`deixis.bench`), timed interleaved with the front end on the same frame: decoding the
frame's 16-bit depth PNG with OpenCV (always; ``x_png_decode``), and with ``--anchor open3d`` Open3D's
usual pipeline, ``PointCloud.create_from_depth_image`` -> ``segment_plane`` (the same band, 3 points,
1000 iterations) -> ``cluster_dbscan`` (eps 2 cm, 10 points) of the points off the plane, at full
resolution (the anchor) and on 1 cm voxels with 100 iterations (``open3d_voxel_ms``,
``open3d_voxel_speedup``). Open3D is the optional ``anchors`` extra (``make anchors``). PCL's figure is
context only (docs/PERCEPTION.md): it has no wheel.

The plain numpy/scipy front end (:func:`reference_front_end`: full-cloud RANSAC, a least-squares refit,
``cKDTree`` Euclidean clusters) is run once per frame to check the plane (``reference_plane_deg``,
``reference_offset_mm``); its time is reported, not used as the yardstick. ``perception.groundtruth``
reports the corner-to-3D accuracy.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult, time_call, time_interleaved
from deixis.errors import InputError

__all__ = ["BENCHMARKS", "open3d_front_end", "reference_front_end"]

PNG_DECODE = "decoding the frame's 16-bit depth PNG (OpenCV)"
OPEN3D = "Open3D 0.20: depth image -> segment_plane (1000 it.) -> cluster_dbscan, full resolution"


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
    plane_only: bool = False,
) -> Any:
    """The plain numpy/scipy front end: the point index groups of the clusters above the plane.

    ``plane_only``: stop after the plane, returned as ``(normal, offset)`` (normal towards the camera).
    """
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
    if plane_only:
        return n, d
    height = pts @ n + d
    cand = pts[(height > threshold) & (height < 3.0)]
    tree = cKDTree(cand)
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cand), len(cand)))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    return [np.flatnonzero(labels == k) for k in np.flatnonzero(sizes >= min_points)]


def open3d_front_end(
    depth: np.ndarray[Any, Any],
    intrinsics: Any,
    *,
    threshold: float = 0.015,
    voxel: float | None = None,
    iterations: int = 1000,
) -> int:
    """Open3D's usual pipeline on ``depth`` (uint16 mm): the number of DBSCAN clusters off the plane."""
    import open3d as o3d

    k = intrinsics
    camera = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    image = o3d.geometry.Image(np.ascontiguousarray(depth, dtype=np.uint16))
    pcd = o3d.geometry.PointCloud.create_from_depth_image(image, camera, depth_scale=1000.0, depth_trunc=10.0)
    if voxel is not None:
        pcd = pcd.voxel_down_sample(voxel)
    _, inliers = pcd.segment_plane(distance_threshold=threshold, ransac_n=3, num_iterations=iterations)
    rest = pcd.select_by_index(inliers, invert=True)
    labels = np.asarray(rest.cluster_dbscan(eps=0.02, min_points=10))
    return int(labels.max()) + 1 if labels.size else 0


def _open3d(ctx: BenchContext) -> Any:
    if "open3d" not in ctx.anchors:
        return None
    try:
        import open3d as o3d
    except ImportError:
        raise InputError(
            "--anchor open3d needs Open3D, the optional 'anchors' extra: make anchors, then run "
            ".venv-anchors/bin/deixis bench (docs/PERCEPTION.md)"
        ) from None
    o3d.utility.random.seed(ctx.seed)
    return o3d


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
    import cv2

    from deixis.perception.segment import SceneSegmenter

    tracked = SceneSegmenter(intrinsics, config, track=True, rng=ctx.seed)
    tracked.segment(depth)  # the first frame estimates the plane
    fresh = SceneSegmenter(intrinsics, config, track=False, rng=ctx.seed)
    scene = fresh.segment(depth)
    # The numpy twins of the kernels (what a one-shot deixis segment of one PNG runs): the same objects.
    numpy_fresh = SceneSegmenter(intrinsics, config, track=False, rng=ctx.seed, backend="numpy")
    numpy_scene = numpy_fresh.segment(depth)
    thr = config.plane.threshold
    png = cv2.imencode(".png", np.ascontiguousarray(depth, dtype=np.uint16))[1]
    t = time_interleaved(
        {
            "tracked": lambda: tracked.segment(depth),
            "fresh": lambda: fresh.segment(depth),
            "numpy": lambda: numpy_fresh.segment(depth),
            "png": lambda: cv2.imdecode(png, cv2.IMREAD_UNCHANGED),
        },
        max(1, ctx.repeat // 5),
    )
    stages = _stages(tracked, depth, ctx.repeat) if np.issubdtype(depth.dtype, np.integer) else {}
    common: dict[str, float | str] = {"objects": float(len(scene)), "png_decode_ms": t["png"].median * 1e3}
    # The reference, once, for correctness: does its plane agree?
    t0 = time.perf_counter()
    ref_plane = reference_front_end(depth, intrinsics, threshold=thr, plane_only=True)
    t_ref = time.perf_counter() - t0
    plane = scene.plane
    assert plane is not None
    cos = min(1.0, abs(float(ref_plane[0] @ plane.normal)))
    common["reference_plane_deg"] = float(np.degrees(np.arccos(cos)))
    common["reference_offset_mm"] = abs(float(ref_plane[1]) - plane.offset) * 1000
    anchor, anchor_t = PNG_DECODE, t["png"].median
    o3d = _open3d(ctx)
    if o3d is not None:
        full = time_interleaved(
            {"full": lambda: open3d_front_end(depth, intrinsics, threshold=thr)}, 1, rounds=3, warmup=1
        )["full"]
        voxel = time_interleaved(
            {"voxel": lambda: open3d_front_end(depth, intrinsics, threshold=thr, voxel=0.01, iterations=100)},
            1,
            rounds=3,
            warmup=1,
        )["voxel"]
        anchor, anchor_t = OPEN3D, full.median
        common.update(
            {
                "open3d_ms": full.median * 1e3,
                "open3d_range_ms": f"{full.low * 1e3:.0f}-{full.high * 1e3:.0f}",
                "open3d_voxel_ms": voxel.median * 1e3,
                "open3d_clusters": float(open3d_front_end(depth, intrinsics, threshold=thr)),
            }
        )
    reference = "numpy cloud + full-cloud RANSAC (200 hypotheses) + LS refit (run once, for the plane)"
    out = {}
    for key, name, sweep, budget in (
        ("tracked", names[0], "tracked plane", 3.0),
        ("fresh", names[1], "RANSAC plane", 3.0),
    ):
        extra = {**common, "budget_ms": budget, "x_png_decode": t[key].median / t["png"].median}
        if o3d is not None:
            extra["open3d_speedup"] = float(common["open3d_ms"]) / (t[key].median * 1e3)
            extra["open3d_voxel_speedup"] = float(common["open3d_voxel_ms"]) / (t[key].median * 1e3)
        if key == "tracked":
            extra.update(stages)
        else:
            extra["numpy_backend_ms"] = t["numpy"].median * 1e3
            extra["numpy_backend_same_objects"] = (
                "yes"
                if numpy_scene.pixels is not None
                and scene.pixels is not None
                and np.array_equal(numpy_scene.pixels, scene.pixels)
                and np.array_equal(numpy_scene.offsets, scene.offsets)
                else "no"
            )
        out[key] = BenchResult(
            name,
            f"{what}: depth -> cloud -> {sweep} -> objects",
            t[key].median,
            t_ref,
            reference,
            extra,
            anchor=anchor,
            anchor_seconds=anchor_t,
            seconds_range=(t[key].low, t[key].high),
        )
    return {"tracked": out["tracked"], "reestimated": out["fresh"]}


_cache: dict[str, Any] = {}


def _tabletop_results(ctx: BenchContext) -> dict[str, BenchResult]:
    key = f"tabletop-{ctx}"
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
    data = ctx.frames()
    if data is None:
        return None
    key = f"real-{ctx}"
    if key not in _cache:
        from deixis.perception.cloud import read_depth
        from deixis.perception.intrinsics import load_intrinsics
        from deixis.perception.segment import preset

        intrinsics = load_intrinsics(data / "cam_params_realsense.json")
        depth = read_depth(data / "depth" / "00000.png")
        names = ("perception.real_tracked", "perception.real_reestimated")
        _cache[key] = _front_end(depth, intrinsics, preset("realsense"), ctx, names, "MIT RealSense frame 0")
    out: dict[str, BenchResult] = _cache[key]
    return out


def _skipped(name: str, ctx: BenchContext) -> BenchResult:
    where = (
        "no folder given"
        if ctx.data is None
        else f"no depth/00000.png and cam_params_realsense.json in {ctx.data}"
    )
    return BenchResult(name, f"skipped: the real RGB-D frames were not found ({where}; --data PATH)", 0.0)


def real_tracked(ctx: BenchContext) -> BenchResult:
    """Tracked front end on a real frame (skipped, with a note, without the data folder)."""
    res = _real_results(ctx)
    return _skipped("perception.real_tracked", ctx) if res is None else res["tracked"]


def real_reestimated(ctx: BenchContext) -> BenchResult:
    """Re-estimating front end on a real frame (skipped, with a note, without the data folder)."""
    res = _real_results(ctx)
    return _skipped("perception.real_reestimated", ctx) if res is None else res["reestimated"]


def cloud(ctx: BenchContext) -> BenchResult:
    """Depth -> organized cloud alone (numba) against decoding the depth PNG; numpy for correctness."""
    import cv2

    from deixis.perception.cloud import cloud_from_depth, cloud_from_depth_numpy

    frame = _tabletop(ctx.seed)
    out = np.empty((480, 640, 3), dtype=np.float32)
    png = cv2.imencode(".png", frame.depth)[1]
    t = time_interleaved(
        {
            "cloud": lambda: cloud_from_depth(frame.depth, frame.intrinsics, out=out),
            "png": lambda: cv2.imdecode(png, cv2.IMREAD_UNCHANGED),
        },
        max(1, ctx.repeat // 5),
    )
    t_ref = time_call(lambda: cloud_from_depth_numpy(frame.depth, frame.intrinsics), max(1, ctx.repeat // 4))
    same = np.array_equal(out, cloud_from_depth_numpy(frame.depth, frame.intrinsics), equal_nan=True)
    return BenchResult(
        "perception.cloud",
        "640x480 depth -> organized cloud",
        t["cloud"].median,
        t_ref,
        "numpy mgrid arithmetic",
        {"same_as_reference": "yes" if same else "no"},
        anchor=PNG_DECODE,
        anchor_seconds=t["png"].median,
        seconds_range=(t["cloud"].low, t["cloud"].high),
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
