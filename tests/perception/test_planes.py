"""Plane fitting: least squares, RANSAC (seeded, constrained by up), tracking."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.errors import GeometryError, InputError
from deixis.geometry.planes import Plane
from deixis.perception.intrinsics import Intrinsics
from deixis.perception.planes import (
    PlaneTracker,
    RansacConfig,
    fit_plane_lstsq,
    fit_plane_ransac,
    refit_plane,
)


def _plane_points(plane: Plane, n: int, rng: np.random.Generator, noise: float = 0.0) -> np.ndarray:
    uv = plane.basis()
    centre = -plane.offset * plane.normal
    coords = rng.uniform(-1, 1, size=(n, 2))
    pts = (
        centre + coords @ uv + rng.normal(scale=noise, size=(n, 1)) * plane.normal
        if noise
        else centre + coords @ uv
    )
    return np.asarray(pts)


def _floor() -> Plane:
    # A floor 1 m below a camera pitched down by 30 deg, in the optical frame (y down).
    n = np.array([0.0, -np.cos(np.deg2rad(30)), -np.sin(np.deg2rad(30))])
    return Plane(n, 1.2)


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(0.3, 3.0), st.integers(0, 2**31))
@settings(max_examples=30, deadline=None)
def test_lstsq_recovers_plane_and_orients_to_camera(
    a: float, b: float, c: float, off: float, seed: int
) -> None:
    normal = np.array([a, b, c])
    if np.linalg.norm(normal) < 0.1:
        normal = np.array([0.0, 0.0, 1.0])
    truth = Plane(normal, off)
    pts = _plane_points(truth, 200, np.random.default_rng(seed))
    fit = fit_plane_lstsq(pts)
    assert fit.offset > 0
    assert abs(abs(fit.normal @ truth.normal) - 1) < 1e-9
    np.testing.assert_allclose(np.abs(fit.signed_distance(pts)), 0, atol=1e-9)


def test_ransac_finds_floor_among_outliers_and_ignores_wall() -> None:
    rng = np.random.default_rng(0)
    floor = _floor()
    wall = Plane([0.0, 0.0, -1.0], 3.0)  # a wall 3 m ahead, bigger than the floor
    pts = np.concatenate([
        _plane_points(floor, 3000, rng, noise=0.003),
        _plane_points(wall, 5000, rng, noise=0.003),
        rng.uniform(-2, 2, size=(1000, 3)),
    ])  # fmt: skip
    fit = fit_plane_ransac(pts, rng=1)
    assert fit.plane.normal @ floor.normal > np.cos(np.deg2rad(0.5))
    assert fit.plane.offset == pytest.approx(floor.offset, abs=2e-3)
    assert fit.n_inliers >= 2900 and not fit.tracked
    # Without the up constraint the larger wall wins.
    fit_any = fit_plane_ransac(pts, RansacConfig(up_hint=None), rng=1)
    assert abs(fit_any.plane.normal @ wall.normal) > 0.999


def test_ransac_is_seedable() -> None:
    rng = np.random.default_rng(3)
    pts = np.concatenate([_plane_points(_floor(), 2000, rng, 0.005), rng.uniform(-2, 2, size=(2000, 3))])
    a = fit_plane_ransac(pts, rng=7)
    b = fit_plane_ransac(pts, rng=7)
    np.testing.assert_array_equal(a.plane.normal, b.plane.normal)


def test_organized_input_with_nan() -> None:
    rng = np.random.default_rng(4)
    pts = _plane_points(_floor(), 48 * 64, rng, 0.002).reshape(48, 64, 3).astype(np.float32)
    pts[::3] = np.nan
    fit = fit_plane_ransac(pts, RansacConfig(min_points=100), rng=0)
    assert fit.n_valid == np.count_nonzero(~np.isnan(pts[..., 2]))
    assert fit.plane.normal @ _floor().normal > 0.9999


def test_no_plane() -> None:
    rng = np.random.default_rng(5)
    with pytest.raises(GeometryError, match="no plane found"):
        fit_plane_ransac(rng.uniform(-2, 2, size=(5000, 3)), rng=0)
    with pytest.raises(GeometryError, match="0 valid points"):
        fit_plane_ransac(np.full((100, 3), np.nan), rng=0)
    with pytest.raises(GeometryError, match="collinear"):
        fit_plane_lstsq(np.outer(np.arange(10.0), [1.0, 2.0, 3.0]))
    with pytest.raises(InputError, match="shape"):
        fit_plane_ransac(np.zeros((10, 2)))


def test_refit_matches_lstsq_on_inliers() -> None:
    rng = np.random.default_rng(6)
    pts = np.concatenate([_plane_points(_floor(), 3000, rng, 0.004), rng.uniform(-2, 2, size=(500, 3))])
    start = Plane(_floor().normal + [0.0, 0.0, 0.01], 1.21)
    plane, n_in, _rms, n_valid = refit_plane(pts, start, 0.02, iterations=5)
    inliers = pts[np.abs(plane.signed_distance(pts)) <= 0.02]
    ref = fit_plane_lstsq(inliers)
    assert n_valid == pts.shape[0]
    assert abs(plane.normal @ ref.normal) > 1 - 1e-9
    assert plane.offset == pytest.approx(ref.offset, abs=1e-6)
    assert n_in >= 3000


def test_tracker_tracks_then_reestimates_when_lost() -> None:
    rng = np.random.default_rng(8)
    floor = _floor()
    tracker = PlaneTracker(rng=0)
    assert tracker.plane is None
    first = tracker.update(_plane_points(floor, 4000, rng, 0.003))
    assert not first.tracked and tracker.n_reestimates == 1
    for _ in range(3):
        fit = tracker.update(_plane_points(floor, 4000, rng, 0.003))
        assert fit.tracked
    assert tracker.n_reestimates == 1
    # The camera moves: a different floor. Tracking fails and RANSAC runs again.
    moved = Plane(floor.normal, 0.8)
    fit = tracker.update(_plane_points(moved, 4000, rng, 0.003))
    assert not fit.tracked and tracker.n_reestimates == 2
    assert fit.plane.offset == pytest.approx(0.8, abs=3e-3)
    tracker.reset()
    assert not tracker.update(_plane_points(moved, 4000, rng, 0.003)).tracked


def test_config_validation() -> None:
    with pytest.raises(InputError):
        RansacConfig(threshold=0)
    with pytest.raises(InputError):
        RansacConfig(up_hint=(0.0, 0.0, 0.0))
    with pytest.raises(InputError):
        RansacConfig(max_tilt=3.0)


def _depth_of(plane: Plane, k: Intrinsics, rng: np.random.Generator) -> np.ndarray:
    """A uint16 depth image of ``plane`` (plus a box of clutter) seen by ``k``."""
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    with np.errstate(divide="ignore"):
        t = -plane.offset / (rays @ plane.normal)
    t = np.where((t > 0) & (t < 8), t, 0) + rng.normal(0, 0.002, t.shape) * (t > 0)
    t[: k.height // 4, : k.width // 3] = 1.5  # clutter
    return np.round(t * 1000).astype(np.uint16)


def test_ransac_on_depth_pixels_is_ransac_on_the_cloud() -> None:
    from deixis.perception.cloud import cloud_from_depth
    from deixis.perception.planes import fit_plane_ransac_depth

    k = Intrinsics(300.0, 300.0, 79.5, 59.5, 160, 120)
    depth = _depth_of(_floor(), k, np.random.default_rng(3))
    for refits in (1, 2, 3):
        cfg = RansacConfig(refits=refits)
        out = np.empty((k.height * k.width, 3), np.float32)
        fused = fit_plane_ransac_depth(
            depth, k, 0.001, out, cfg, min_depth=0.1, max_depth=10.0, rng=np.random.default_rng(5)
        )
        cloud = cloud_from_depth(depth, k)
        assert np.array_equal(out.reshape(cloud.shape), cloud)
        plain = fit_plane_ransac(cloud, cfg, rng=np.random.default_rng(5))
        # The same sample and hypotheses; the first refit's moments come from float64 points, not the
        # float32 cloud's: the planes agree to far below the sensor's noise.
        assert abs(fused.plane.normal @ plain.plane.normal - 1) < 1e-12
        assert abs(fused.plane.offset - plain.plane.offset) < 1e-6
        assert abs(fused.n_inliers - plain.n_inliers) <= 2 and fused.n_valid == plain.n_valid


def test_ransac_on_depth_pixels_sparse_and_empty() -> None:
    from deixis.perception.planes import fit_plane_ransac_depth

    k = Intrinsics(300.0, 300.0, 79.5, 59.5, 160, 120)
    depth = _depth_of(_floor(), k, np.random.default_rng(1))
    sparse = np.zeros_like(depth)
    keep = np.random.default_rng(2).random(depth.shape) < 0.02  # fewer valid draws than the sample wants
    sparse[keep] = depth[keep]
    out = np.empty((k.height * k.width, 3), np.float32)
    cfg = RansacConfig(min_points=50)
    fit = fit_plane_ransac_depth(
        sparse, k, 0.001, out, cfg, min_depth=0.1, max_depth=10.0, rng=np.random.default_rng(0)
    )
    assert abs(fit.plane.normal @ _floor().normal) > 0.999
    with pytest.raises(InputError, match="no valid depth"):
        fit_plane_ransac_depth(
            np.zeros_like(depth),
            k,
            0.001,
            out,
            cfg,
            min_depth=0.1,
            max_depth=10.0,
            rng=np.random.default_rng(0),
        )
    two = np.zeros_like(depth)
    two[5, 5:7] = 1000
    with pytest.raises(GeometryError, match="2 valid points"):
        fit_plane_ransac_depth(
            two, k, 0.001, out, cfg, min_depth=0.1, max_depth=10.0, rng=np.random.default_rng(0)
        )
