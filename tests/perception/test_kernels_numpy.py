"""The numpy front end (``backend="numpy"``, :mod:`deixis.perception.kernels_numpy`) against numba's.

Both find the same objects, pixel for pixel, on the 76 real RealSense frames and on rendered scenes
(crowded tables, three resolutions, tracked sequences, given planes); numbers agree to rounding. The
numpy path must not start numba: that is what makes a one-shot ``deixis segment`` answer at once.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.perception import kernels, kernels_numpy
from deixis.perception.cloud import read_depth, write_depth
from deixis.perception.intrinsics import KINECT_V1, load_intrinsics
from deixis.perception.objects import Scene
from deixis.perception.planes import kernels_for
from deixis.perception.segment import (
    SceneSegmenter,
    SegmentConfig,
    preset,
    segment_cloud,
    segment_depth,
    segment_points,
)
from deixis.sim.render import Cylinder, DepthNoise, RenderScene, render, robot_camera, tabletop_scene

from strategies import SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"


def _same(a: Scene, b: Scene) -> None:
    """The same objects, pixel for pixel; the same rejected segments; numbers equal to rounding."""
    assert len(a.objects) == len(b.objects)
    assert np.array_equal(a.offsets, b.offsets)
    assert a.pixels is not None and b.pixels is not None
    assert np.array_equal(a.pixels, b.pixels)
    assert np.array_equal(a.points, b.points)  # float32 cloud values, copied
    assert a.plane is not None and b.plane is not None
    # Sums over some 10^5 points, in other orders: the planes agree to about 1e-12.
    np.testing.assert_allclose(a.plane.normal, b.plane.normal, rtol=0, atol=1e-9)
    assert a.plane.offset == pytest.approx(b.plane.offset, abs=1e-9)
    for oa, ob in zip(a.objects, b.objects, strict=True):
        np.testing.assert_allclose(oa.centroid, ob.centroid, rtol=0, atol=1e-9)
        np.testing.assert_allclose(oa.extent, ob.extent, rtol=0, atol=1e-9)
        assert oa.height == pytest.approx(ob.height, abs=1e-9) and oa.bbox == ob.bbox
    assert [(r.n_points, r.reason, r.bbox) for r in a.rejected] == [
        (r.n_points, r.reason, r.bbox) for r in b.rejected
    ]
    for ra, rb in zip(a.rejected, b.rejected, strict=True):
        np.testing.assert_allclose(ra.centroid, rb.centroid, rtol=0, atol=1e-9)
    ints = ("plane_inliers", "n_valid", "n_segments", "n_small", "plane_tracked")
    assert {k: a.meta.get(k) for k in ints} == {k: b.meta.get(k) for k in ints}


def _both(depth: np.ndarray, intrinsics: object, **kw: object) -> tuple[Scene, Scene]:
    return (
        segment_depth(depth, intrinsics, rng=0, backend="numba", **kw),  # type: ignore[arg-type]
        segment_depth(depth, intrinsics, rng=0, backend="numpy", **kw),  # type: ignore[arg-type]
    )


def _crowded(n: int, radius: float, height: float) -> RenderScene:
    nx = int(np.ceil(np.sqrt(n * 0.8 / 1.2)))
    xs, ys = np.linspace(0.56, 1.24, nx), np.linspace(-0.54, 0.54, int(np.ceil(n / nx)))
    cans = tuple(
        Cylinder(np.array([xs[i % nx], ys[i // nx], 0.75]), radius=radius, height=height, label=f"c{i}")
        for i in range(n)
    )
    return tabletop_scene(None, extra=cans)


SCENES: dict[str, Callable[[], RenderScene]] = {
    "two cans": lambda: tabletop_scene(0.05),
    "touching cans": lambda: tabletop_scene(0.0),
    "empty table": lambda: tabletop_scene(None),
    "48 cans": lambda: _crowded(48, 0.025, 0.12),
    "200 small cans": lambda: _crowded(200, 0.012, 0.05),
}


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("seed", [0, 1])
def test_rendered_scenes(name: str, seed: int) -> None:
    scene = SCENES[name]()
    frame = render(scene, robot_camera(), noise=DepthNoise(), supersample=1, rng=seed)
    a, b = _both(frame.depth, frame.intrinsics)
    _same(a, b)


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_other_resolutions(scale: float) -> None:
    k = KINECT_V1.scaled(scale)
    frame = render(tabletop_scene(0.1), robot_camera(), k, supersample=1, rng=0)
    a, b = _both(frame.depth, frame.intrinsics)
    assert len(a.objects) == 2
    _same(a, b)


def test_a_tracked_sequence_and_a_given_plane() -> None:
    frames = [
        render(tabletop_scene(0.05 + 0.01 * i), robot_camera(), supersample=1, rng=i).depth for i in range(4)
    ]
    seg = {b: SceneSegmenter(KINECT_V1, track=True, rng=0, backend=b) for b in ("numba", "numpy")}
    for depth in frames:
        scenes = [seg[b].segment(depth) for b in ("numba", "numpy")]
        _same(*scenes)
    assert scenes[0].meta["plane_tracked"] == 1  # the later frames took the tracked path
    plane = scenes[0].plane
    _same(*_both(frames[0], KINECT_V1, plane=plane))


def test_the_settings_reach_the_numpy_kernels() -> None:
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    for config in (SegmentConfig(merge_fragments=False), SegmentConfig(min_points=5), preset("realsense")):
        _same(*_both(frame.depth, frame.intrinsics, config=config))


def test_clouds_and_unorganized_points() -> None:
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    cloud = np.empty((480, 640, 3), dtype=np.float32)
    k = frame.intrinsics
    kernels.depth_to_cloud(frame.depth, 0.001, k.fx, k.fy, k.cx, k.cy, 0.3, 8.0, cloud.reshape(-1, 3))
    a, b = (segment_cloud(cloud, rng=0, backend=be) for be in ("numba", "numpy"))
    _same(a, b)
    pts = cloud.reshape(-1, 3)[::7]
    pa, pb = (segment_points(pts, rng=0, backend=be) for be in ("numba", "numpy"))
    assert len(pa.objects) == len(pb.objects) == 2
    for oa, ob in zip(pa.objects, pb.objects, strict=True):
        np.testing.assert_allclose(oa.centroid, ob.centroid, rtol=0, atol=1e-9)


def test_bad_frames_fail_the_same_way() -> None:
    empty = np.zeros((480, 640), dtype=np.uint16)
    messages = []
    for backend in ("numba", "numpy"):
        with pytest.raises(InputError) as err:
            segment_depth(empty, KINECT_V1, backend=backend)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    with pytest.raises(InputError, match="unknown front-end backend"):
        kernels_for("cuda")  # type: ignore[arg-type]


def test_sparse_depth_takes_the_same_fallback() -> None:
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    sparse = frame.depth.copy()
    sparse[np.random.default_rng(0).random(sparse.shape) < 0.9] = 0  # RANSAC's first draw runs short
    _same(*_both(sparse, frame.intrinsics))


def test_the_kernels_agree_on_random_input() -> None:
    rng = np.random.default_rng(3)
    sample = rng.normal(size=(500, 3)) * [1.0, 0.02, 1.0] + [0.0, 1.0, 2.0]
    triples = rng.integers(0, 500, size=(200, 3))
    triples[:5] = triples[:5, :1]  # degenerate: one point three times
    up = np.array([0.0, -1.0, 0.0])
    out = {}
    for name, mod in (("numba", kernels), ("numpy", kernels_numpy)):
        planes, counts = np.zeros((200, 4)), np.zeros(200, dtype=np.int64)
        mod.ransac_score(sample, triples, up, 0.9, 0.01, planes, counts)
        moments = np.zeros(11)
        n = mod.plane_moments(sample.astype(np.float32), planes[np.argmax(counts)], 0.01, sample[0], moments)
        out[name] = (planes, counts, moments, n)
    np.testing.assert_allclose(out["numba"][0], out["numpy"][0], rtol=0, atol=1e-12)
    assert np.array_equal(out["numba"][1], out["numpy"][1]) and out["numba"][3] == out["numpy"][3]
    np.testing.assert_allclose(out["numba"][2], out["numpy"][2], rtol=1e-12, atol=1e-12)
    assert (out["numpy"][1][:5] == -1).all()
    # The object rules on random component statistics: plain IEEE arithmetic in both, so equal.
    k = 300
    lo = rng.uniform(-1, 1, size=(k, 3))
    hi = lo + rng.uniform(0, 0.4, size=(k, 3))
    counts = rng.integers(1, 2000, size=k)
    sums = rng.normal(size=(k, 3)) * counts[:, None]
    bbox = rng.integers(0, 600, size=(k, 4))
    args = (counts, sums, lo, hi, bbox, 200, 100, 0.5, 0.45, 0.3, 0.05)
    padded = (counts, sums, np.vstack([lo, lo[:5]]), np.vstack([hi, hi[:5]]), *args[4:])  # rows past k
    for merge in (True, False):
        a = kernels.select_objects(*args, merge)
        for given in (args, padded):
            b = kernels_numpy.select_objects(*given, merge)
            for x, y in zip(a, b, strict=True):
                assert np.array_equal(np.asarray(x), np.asarray(y))
    for name in ("INVALID", "PLANE", "EXCLUDED", "TOO_LARGE", "TOO_TALL", "FLOATING"):
        assert getattr(kernels, name) == getattr(kernels_numpy, name)


def test_the_plane_of_moments_is_the_same_in_both() -> None:
    rng = np.random.default_rng(8)
    for _ in range(200):
        pts = rng.normal(size=(40, 3)) * rng.uniform(0.001, 2.0, size=3) + rng.normal(size=3)
        ref = rng.normal(size=3)
        q = pts - ref
        pairs = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
        moments = np.array([40.0, *q.sum(axis=0), *(q[:, a] @ q[:, b] for a, b in pairs), 40.0])
        a, b = np.zeros(5), np.zeros(5)
        assert kernels.moments_plane(moments, ref, a) == kernels_numpy.moments_plane(moments, ref, b) == 0
        assert np.array_equal(a, b)  # bit for bit
        normal = np.linalg.svd(q - q.mean(axis=0))[2][-1]
        assert abs(abs(a[:3] @ normal) - 1) < 1e-9
    line = np.zeros(11)
    line[[0, 4]] = 5.0, 10.0  # five points on the x axis
    few = np.array([2.0, *np.zeros(10)])
    for mod in (kernels, kernels_numpy):
        assert mod.moments_plane(line, np.zeros(3), np.zeros(5)) == 2
        assert mod.moments_plane(few, np.zeros(3), np.zeros(5)) == 1


def test_the_band_kernels_agree() -> None:
    frame = render(tabletop_scene(), robot_camera(), noise=DepthNoise(), rng=np.random.default_rng(4))
    k = frame.intrinsics
    plane = np.array([0.0, -0.8, -0.6, 1.0])
    ref = -plane[3] * plane[:3]
    out = {}
    for name, mod in (("numba", kernels), ("numpy", kernels_numpy)):
        cloud, moments = np.empty((k.width * k.height, 3), np.float32), np.zeros(11)
        near = np.empty((k.height, -(-k.width // mod.BLOCK)), dtype=np.bool_)
        n = mod.depth_to_cloud_moments_band(
            frame.depth, 0.001, k.fx, k.fy, k.cx, k.cy, 0.1, 10.0, plane, 0.02, ref, cloud, moments,
            np.array([0.07, 0.04]), near,
        )  # fmt: skip
        part = moments.copy()
        m = mod.plane_moments_blocks(cloud, k.width, plane, 0.3, ref, part, near)
        out[name] = (cloud, moments, near, n, part, m)
    a, b = out["numba"], out["numpy"]
    assert np.array_equal(a[0], b[0], equal_nan=True) and a[3] == b[3] and a[5] == b[5]
    assert np.array_equal(a[2], b[2]) and 0 < a[2].mean() < 1
    np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a[4], b[4], rtol=1e-12, atol=1e-12)
    assert kernels.BLOCK == kernels_numpy.BLOCK


@pytest.mark.shared
def test_the_76_real_frames() -> None:
    if not (FRAMES / "depth").is_dir():
        pytest.skip(f"the real RGB-D frames are not in {FRAMES} (../shared/data/rgbd-pointing)")
    intrinsics = load_intrinsics(FRAMES / "cam_params_realsense.json")
    paths = sorted((FRAMES / "depth").glob("*.png"))
    assert len(paths) == 76
    for path in paths:
        depth = read_depth(path, shape=intrinsics.shape)
        a, b = _both(depth, intrinsics, config=preset("realsense"))
        assert len(a.objects) >= 4, path.name
        _same(a, b)


def test_the_numpy_path_does_not_start_numba(tmp_path: Path) -> None:
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    write_depth(tmp_path / "depth.png", frame.depth)
    script = (
        "import sys\n"
        "from deixis.perception.cloud import read_depth\n"
        "from deixis.perception.intrinsics import KINECT_V1\n"
        "from deixis.perception.segment import segment_depth\n"
        f"depth = read_depth({str(tmp_path / 'depth.png')!r})\n"
        "scene = segment_depth(depth, KINECT_V1, rng=0, backend='numpy')\n"
        "assert 'numba' not in sys.modules, 'numba was imported'\n"
        "print(len(scene.objects))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "2"


def test_segment_files_picks_numpy_for_one_small_frame(tmp_path: Path, monkeypatch) -> None:
    from deixis.perception import segment as seg
    from deixis.perception.intrinsics import save_intrinsics

    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    write_depth(tmp_path / "depth.png", frame.depth)
    save_intrinsics(tmp_path / "k.json", KINECT_V1)
    chosen: list[str] = []

    class Recording(seg.SceneSegmenter):
        def __init__(self, *args: object, backend: str = "numba", **kw: object) -> None:
            chosen.append(backend)
            super().__init__(*args, backend=backend, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(seg, "SceneSegmenter", Recording)
    seg.segment_files(tmp_path / "depth.png", tmp_path / "k.json", tmp_path / "a.npz")
    monkeypatch.setattr(seg, "NUMPY_MAX_PIXELS", 640 * 480 - 1)  # a larger image: numba's
    seg.segment_files(tmp_path / "depth.png", tmp_path / "k.json", tmp_path / "b.npz")
    (tmp_path / "seq").mkdir()
    (tmp_path / "seq" / "0.png").symlink_to(tmp_path / "depth.png")
    monkeypatch.setattr(seg, "NUMPY_MAX_PIXELS", 10**9)
    seg.segment_files(tmp_path / "seq", tmp_path / "k.json", tmp_path / "out")  # a sequence: numba's
    assert chosen == ["numpy", "numba", "numba"]


def test_a_speckled_frame_of_thousands_of_fragments() -> None:
    # 15% of the pixels raised 4 cm, every fragment a candidate: some 15,000 components. The numpy
    # object rules used to build a candidates-squared overlap matrix (5.4 GB); now they sweep.
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    depth = frame.depth.copy()
    raised = (depth > 0) & (np.random.default_rng(0).random(depth.shape) < 0.15)
    depth[raised] -= 40
    a, b = _both(depth, frame.intrinsics, config=SegmentConfig(min_points=2))
    assert len(a.objects) > 1000
    _same(a, b)


def _depth(parent: np.ndarray) -> int:
    most = 0
    for r in range(parent.size):
        steps, x = 0, r
        while parent[x] != x:
            x, steps = parent[x], steps + 1
        most = max(most, steps)
    return most


def test_the_numpy_run_kernels_take_any_forest_and_offsets() -> None:
    """Fed the numba kernel's union-find forest (three levels deep), and offsets not from zero."""
    rng = np.random.default_rng(1)
    plane, frame = np.array([0.0, 0.0, 1.0, 0.0]), np.eye(3)
    for _ in range(20000):  # random masks until the numba union-find leaves a forest three deep
        h, w = int(rng.integers(2, 16)), int(rng.integers(2, 16))
        n = h * w
        ii, jj = np.mgrid[0:h, 0:w]
        z = np.where(rng.random((h, w)) < 0.6, 0.5, 0.0)
        pts = np.stack([jj * 0.01, ii * 0.01, z], -1).reshape(-1, 3).astype(np.float32)
        labels, parent = np.zeros(n, dtype=np.int32), np.zeros(n, dtype=np.int32)
        start, length, low = (np.zeros(n, dtype=np.int64) for _ in range(3))
        run_sum, run_lo, run_hi = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        n_runs, _ = kernels.label_runs(
            pts, w, plane, frame, 0.01, 0.005, 1.0, 1.0, 0.0, labels, parent, start, length, low,
            run_sum, run_lo, run_hi,
        )  # fmt: skip
        if _depth(parent[:n_runs]) >= 3:
            break
    assert _depth(parent[:n_runs]) >= 3
    out = {}
    for name, mod in (("numba", kernels), ("numpy", kernels_numpy)):
        comp = np.zeros(n, dtype=np.int32)
        counts, counts_low = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        sums, lo, hi, box = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4), np.int64)
        k = mod.merge_runs(
            n_runs, w, parent.copy(), comp, start, length, low, run_sum, run_lo, run_hi, frame,
            np.zeros(3), counts, counts_low, sums, lo, hi, box,
        )  # fmt: skip
        remap = np.full(k, -1, dtype=np.int64)
        remap[1::2] = np.arange(remap[1::2].size)  # every other component kept, as objects 0, 1, ...
        offsets = np.concatenate([[2], 2 + np.cumsum(counts[:k][1::2])]).astype(np.int64)
        points, index = np.zeros((offsets[-1] + 3, 3), np.float32), np.full(offsets[-1] + 3, -1)
        mod.gather_runs(pts, n_runs, comp, start, length, remap, offsets, points, index)
        out[name] = (k, comp[:n_runs].copy(), counts[:k].copy(), box[:k].copy(), index)
    for x, y in zip(out["numba"], out["numpy"], strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y))


def test_the_object_rules_take_flat_memory() -> None:
    """6,000 candidate fragments: an all-pairs overlap matrix would take over a gigabyte, the sweep not."""
    import tracemalloc

    rng = np.random.default_rng(5)
    k = 6000
    lo = np.column_stack([rng.uniform(-3, 3, k), rng.uniform(-3, 3, k), np.zeros(k)])
    hi = lo + [0.01, 0.01, 0.05]
    counts = np.full(k, 50)
    sums = lo * 50
    tracemalloc.start()
    try:
        kernels_numpy.select_objects(
            counts, sums, lo, hi, np.zeros((0, 4), np.int64), 20, 10, 0.5, 0.45, 0.3, 0.02, True
        )
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100e6, peak
