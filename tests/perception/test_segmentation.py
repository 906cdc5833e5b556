"""Objects on the plane: known answers on rendered frames, degenerate scenes, the kernels' invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from deixis.errors import GeometryError, InputError
from deixis.geometry.planes import Plane
from deixis.perception import kernels
from deixis.perception.cloud import cloud_from_depth
from deixis.perception.intrinsics import KINECT_V1, Intrinsics
from deixis.perception.planes import RansacConfig
from deixis.perception.segment import (
    PRESETS,
    SceneSegmenter,
    SegmentConfig,
    euclidean_clusters,
    preset,
    segment_cloud,
    segment_depth,
    segment_points,
)
from deixis.sim.render import (
    COKE_CAN_RADIUS,
    Box,
    Cylinder,
    DepthNoise,
    RenderedFrame,
    RenderScene,
    render,
    robot_camera,
    tabletop_scene,
)


def _frame(
    separation: float | None, noise: DepthNoise = DepthNoise(), seed: int = 0, **kw: object
) -> RenderedFrame:
    return render(tabletop_scene(separation, **kw), robot_camera(), noise=noise, supersample=1, rng=seed)  # type: ignore[arg-type]


def _table_plane(frame: RenderedFrame) -> Plane:
    w2c = frame.world2camera
    n = w2c[:3, :3] @ np.array([0.0, 0.0, 1.0])
    p = frame.to_camera([0.0, 0.0, 0.75])
    return Plane(n, -float(n @ p))


def _true_points(
    frame: RenderedFrame, index: int, plane: Plane | None = None, above: float = 0.0
) -> np.ndarray:
    cloud = cloud_from_depth(frame.depth_true, frame.intrinsics, min_depth=0.01).astype(np.float64)
    pts = cloud[frame.labels == index]
    if plane is not None:
        pts = pts[plane.signed_distance(pts) > above]
    return pts


@pytest.fixture(scope="module")
def noisy() -> RenderedFrame:
    return _frame(0.05, seed=1)


def test_plane_known_answer(noisy: RenderedFrame) -> None:
    scene = segment_depth(noisy.depth, noisy.intrinsics, rng=0)
    truth = _table_plane(noisy)
    assert scene.plane is not None
    assert np.degrees(np.arccos(min(1.0, scene.plane.normal @ truth.normal))) < 0.3
    assert scene.plane.offset == pytest.approx(truth.offset, abs=2e-3)


def test_two_cans_noisy_centroids_within_5mm(noisy: RenderedFrame) -> None:
    cfg = SegmentConfig()
    scene = segment_depth(noisy.depth, noisy.intrinsics, rng=0, color=noisy.color)
    assert len(scene) == 2
    truth = _table_plane(noisy)
    # Left to right in the image: can B (+y, the robot's left) is on the image's left.
    for obj, index in zip(scene.objects, (1, 0), strict=True):
        ref = _true_points(noisy, index, truth, above=cfg.plane.threshold).mean(axis=0)
        assert np.linalg.norm(obj.centroid - ref) < 0.005
        assert obj.height == pytest.approx(0.122, abs=0.01)
        assert obj.extent[0] == pytest.approx(2 * COKE_CAN_RADIUS, abs=0.012)
        assert obj.bbox is not None
        assert scene.colors is not None
    assert scene.meta["plane_tracked"] == 0


def test_noise_free_centroids_match_all_visible_points() -> None:
    frame = _frame(0.1, noise=DepthNoise.none())
    cfg = SegmentConfig(plane=RansacConfig(threshold=0.003))
    scene = segment_depth(frame.depth_true, frame.intrinsics, config=cfg, rng=0)
    assert len(scene) == 2
    for obj, index in zip(scene.objects, (1, 0), strict=True):
        ref = _true_points(frame, index).mean(axis=0)
        assert np.linalg.norm(obj.centroid - ref) < 0.005


def test_tracked_frames_give_the_same_objects() -> None:
    seg = SceneSegmenter(_frame(0.05).intrinsics, rng=0)
    scenes = [seg.segment(_frame(0.05, seed=s).depth) for s in range(3)]
    assert [s.meta["plane_tracked"] for s in scenes] == [0, 1, 1]
    assert seg.tracker.n_reestimates == 1
    for s in scenes[1:]:
        assert len(s) == 2
        np.testing.assert_allclose(s.centroids, scenes[0].centroids, atol=0.003)
    # A new viewpoint: the table moves in the image, tracking is lost and RANSAC runs again.
    moved = render(tabletop_scene(0.05), robot_camera(eye=(0.0, 0.0, 1.1)), supersample=1, rng=5)
    again = seg.segment(moved.depth)
    assert again.meta["plane_tracked"] == 0 and len(again) == 2


def test_two_centimetres_apart_stay_separate() -> None:
    frame = _frame(0.02, seed=2)
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    assert len(scene) == 2
    gap = abs(scene.objects[1].centroid[0] - scene.objects[0].centroid[0])
    assert gap == pytest.approx(0.02 + 2 * COKE_CAN_RADIUS, abs=0.01)


def test_touching_objects_merge_into_one() -> None:
    # Degenerate: two cans in contact. Nothing separates them on the grid: one object, two cans wide.
    frame = _frame(0.0, seed=3)
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    assert len(scene) == 1
    assert scene.objects[0].extent[0] == pytest.approx(4 * COKE_CAN_RADIUS, abs=0.015)


def test_occluding_object_is_cut_at_the_depth_jump() -> None:
    # A can right behind another, overlapping in the image: the depth-discontinuity cut separates them.
    behind = Cylinder(np.array([1.02, 0.02, 0.75]), label="behind")
    frame = render(tabletop_scene(None, extra=(Cylinder(np.array([0.9, 0.0, 0.75])), behind)), robot_camera(),
                   supersample=1, rng=4)  # fmt: skip
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    assert len(scene) == 2


def test_no_plane_and_invalid_depth() -> None:
    frame = _frame(0.05)
    rng = np.random.default_rng(0)
    junk = rng.integers(500, 4000, size=frame.depth.shape).astype(np.uint16)
    with pytest.raises(GeometryError, match="no plane found"):
        segment_depth(junk, frame.intrinsics, rng=0)
    with pytest.raises(InputError, match="no valid depth"):
        segment_depth(np.zeros_like(frame.depth), frame.intrinsics)
    with pytest.raises(InputError, match="no valid depth"):
        segment_cloud(np.full((4, 4, 3), np.nan))
    with pytest.raises(InputError, match="empty"):
        segment_points(np.full((4, 3), np.nan))
    with pytest.raises(InputError, match="colour"):
        segment_depth(frame.depth, frame.intrinsics, color=np.zeros((2, 2, 3), np.uint8))


def test_given_plane_and_organized_cloud(noisy: RenderedFrame) -> None:
    plane = _table_plane(noisy)
    a = segment_depth(noisy.depth, noisy.intrinsics, plane=plane)
    b = segment_cloud(
        cloud_from_depth(noisy.depth, noisy.intrinsics), plane=plane, intrinsics=noisy.intrinsics
    )
    assert a.plane is plane and len(a) == len(b) == 2
    np.testing.assert_allclose(a.points, b.points)


def test_unorganized_cloud_by_euclidean_clustering(noisy: RenderedFrame) -> None:
    cloud = cloud_from_depth(noisy.depth, noisy.intrinsics).reshape(-1, 3)
    cloud = cloud[np.isfinite(cloud[:, 2])][::2]  # drop the grid: every other point
    organized = segment_depth(noisy.depth, noisy.intrinsics, rng=0)
    scene = segment_points(cloud, config=SegmentConfig(min_points=50), rng=0)
    assert len(scene) == 2 and scene.pixels is None
    np.testing.assert_allclose(scene.centroids, organized.centroids, atol=0.004)


def test_euclidean_clusters() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(scale=0.005, size=(100, 3))
    b = rng.normal(scale=0.005, size=(40, 3)) + [1, 0, 0]
    c = rng.normal(scale=0.005, size=(3, 3)) + [0, 1, 0]
    pts = np.concatenate([a, b, c, [[np.nan] * 3]])
    labels = euclidean_clusters(pts, 0.05, min_points=10)
    assert set(labels[:100]) == {0} and set(labels[100:140]) == {1}
    assert np.all(labels[140:] == -1)
    with pytest.raises(InputError):
        euclidean_clusters(pts, 0.0)


@given(st.integers(0, 2**32 - 1), st.floats(0.2, 0.8))
@settings(max_examples=25, deadline=None)
def test_runs_without_cuts_match_scipy_label(seed: int, density: float) -> None:
    # With an infinite cut tolerance, the run-based components are the 4-connected components.
    rng = np.random.default_rng(seed)
    h, w = 17, 23
    mask = rng.random((h, w)) < density
    cloud = np.zeros((h, w, 3), dtype=np.float32)
    cloud[..., 2] = 1.0
    cloud[..., 1] = np.where(mask, -0.5, 0.0)  # object pixels 0.5 m above the plane y = 0 (up = -y)
    flat = cloud.reshape(-1, 3)
    plane = np.array([0.0, -1.0, 0.0, 0.0])
    frame = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    n = h * w
    labels = np.empty(n, np.int32)
    parent = np.empty(n, np.int32)
    starts, lens = np.empty(n, np.int64), np.empty(n, np.int64)
    sums, lo, hi = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    low = np.empty(n, np.int64)
    n_runs, n_pix = kernels.label_runs(
        flat, w, plane, frame, 0.01, 0.0, 3.0, 1e9, 0.0, labels, parent, starts, lens, low, sums, lo, hi
    )
    assert n_pix == mask.sum()
    comp = np.empty(n, np.int32)
    counts, counts_low = np.empty(n, np.int64), np.empty(n, np.int64)
    csum, clo, chi = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    bbox = np.empty((n, 4), np.int64)
    k = kernels.merge_runs(
        n_runs, w, parent, comp, starts, lens, low, sums, lo, hi, frame, np.zeros(3),
        counts, counts_low, csum, clo, chi, bbox,
    )  # fmt: skip
    np.testing.assert_array_equal(counts[:k], counts_low[:k])
    ref, n_ref = ndimage.label(mask)
    assert k == n_ref
    assert sorted(counts[:k].tolist()) == sorted(np.bincount(ref.ravel())[1:].tolist())
    slices = ndimage.find_objects(ref)
    ref_boxes = sorted((s[1].start, s[0].start, s[1].stop - 1, s[0].stop - 1) for s in slices)
    assert sorted(tuple(b) for b in bbox[:k].tolist()) == ref_boxes


def test_config_and_presets() -> None:
    assert preset("RealSense") is PRESETS["realsense"]
    with pytest.raises(InputError, match="unknown segmentation preset"):
        preset("lidar")
    with pytest.raises(InputError):
        SegmentConfig(max_extent=0)
    with pytest.raises(InputError):
        SegmentConfig(min_points=0)
    with pytest.raises(InputError):
        SegmentConfig(min_depth=5, max_depth=1)


def _cameras() -> dict[str, Intrinsics]:
    return {
        "QVGA": KINECT_V1.scaled(0.5),
        "VGA": KINECT_V1,
        "720p": Intrinsics(910.0, 910.0, 639.5, 359.5, 1280, 720),
    }


def _found(frame: RenderedFrame, config: SegmentConfig) -> list[str]:
    """The labels of the rendered objects nearest each segmented object (within 6 cm; else "?")."""
    scene = segment_depth(frame.depth, frame.intrinsics, config=config, rng=0)
    truth = {o.label: frame.to_camera(o.center) for o in frame.objects}
    names = []
    for o in scene.objects:
        name, dist = min(
            ((n, float(np.linalg.norm(o.centroid - c))) for n, c in truth.items()), key=lambda t: t[1]
        )
        names.append(name if dist < 0.06 else "?")
    return sorted(names)


def test_pixel_counts_scale_with_the_camera() -> None:
    # Two cans, a 3 cm cube (about 100 pixels at QVGA, 400 at VGA) and a 1 cm crumb, 4 cm tall (too small
    # for an object at VGA, 390 pixels at 720p): the same objects at every resolution.
    extra = (
        Box(np.array([0.8, 0.3, 0.765]), np.array([0.03, 0.03, 0.03]), label="cube"),
        Box(np.array([0.8, -0.3, 0.77]), np.array([0.01, 0.01, 0.04]), label="crumb"),
    )
    found = {}
    unscaled = {}
    for name, k in _cameras().items():
        frame = render(tabletop_scene(0.1, extra=extra), robot_camera(), k, supersample=1, rng=0)
        found[name] = _found(frame, SegmentConfig())
        unscaled[name] = _found(frame, SegmentConfig(focal_px=None))
    assert found["QVGA"] == found["VGA"] == found["720p"] == ["can A", "can B", "cube"]
    # Counted in pixels as at VGA, QVGA loses the cube and 720p gains the crumb.
    assert unscaled["QVGA"] == ["can A", "can B"]
    assert unscaled["720p"] == ["can A", "can B", "crumb", "cube"]


def test_for_camera_scales_once() -> None:
    cfg = preset("realsense")
    mit = cfg.for_camera(Intrinsics(617.25, 617.5486450195312, 317.4, 246.0, 640, 480))
    assert (mit.min_points, mit.plane.min_points) == (300, 500)  # the MIT camera: the preset's own
    half = cfg.for_camera(Intrinsics(308.7, 308.7, 159.5, 119.5, 320, 240))
    assert half.min_points == 75 and half.plane.min_points == 125
    assert half.for_camera(Intrinsics(308.7, 308.7, 159.5, 119.5, 320, 240)) is half
    assert SegmentConfig(focal_px=None).for_camera(KINECT_V1.scaled(2)).min_points == 100
    seg = SceneSegmenter(KINECT_V1.scaled(2))
    assert seg.config.min_points == 400 and seg.tracker.config.min_points == 2000
    with pytest.raises(InputError, match="focal_px"):
        SegmentConfig(focal_px=0.0)


def _crowded(n: int, radius: float, height: float) -> RenderScene:
    """``n`` cans on the table of :func:`tabletop_scene`, on a grid over its top (nearly touching)."""
    nx = int(np.ceil(np.sqrt(n * 0.8 / 1.2)))
    ny = int(np.ceil(n / nx))
    xs, ys = np.linspace(0.56, 1.24, nx), np.linspace(-0.54, 0.54, ny)
    cans = tuple(
        Cylinder(np.array([xs[i % nx], ys[i // nx], 0.75]), radius=radius, height=height, label=f"c{i}")
        for i in range(n)
    )
    return tabletop_scene(None, extra=cans)


@pytest.mark.parametrize(("n", "radius", "height", "least"), [(48, 0.025, 0.12, 40), (200, 0.012, 0.05, 150)])
def test_a_crowded_table_is_still_the_supporting_plane(
    n: int, radius: float, height: float, least: int
) -> None:
    frame = render(_crowded(n, radius, height), robot_camera(), supersample=1, rng=0)
    table = _table_plane(frame)
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    assert abs(scene.plane.offset - table.offset) < 0.01 and scene.plane.normal @ table.normal > 0.999
    assert len(scene.objects) >= least
    # The cans hide the table: it has fewer pixels than the floor, which wins on inliers alone.
    assert int((frame.labels == -2).sum()) < int((frame.labels == -3).sum())
    by_inliers = SegmentConfig(plane=RansacConfig(support_height=None))
    floor = segment_depth(frame.depth, frame.intrinsics, config=by_inliers, rng=0)
    assert floor.plane.offset > 1.3 and not floor.objects
