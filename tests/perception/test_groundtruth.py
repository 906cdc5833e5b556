"""Ground truth (Sec. 6.1): rendered checkerboards on a table and a wall, measured to a millimetre."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import GeometryError, InputError
from deixis.geometry.planes import Plane
from deixis.perception.groundtruth import detect_corners, local_plane, refine_corners, targets_from_corners
from deixis.sim.render import DepthNoise, Marker, RenderedFrame, render, robot_camera, tabletop_scene

MARKERS = (
    Marker(
        np.array([0.85, 0.25, 0.75]),
        np.array([0.0, 0.0, 1.0]),
        size=0.12,
        cells=2,
        up=np.array([1.0, 0.0, 0.0]),
    ),
    Marker(
        np.array([0.8, -0.3, 0.75]),
        np.array([0.0, 0.0, 1.0]),
        size=0.16,
        cells=4,
        up=np.array([1.0, 0.2, 0.0]),
    ),
    Marker(np.array([2.0, 0.3, 0.8]), np.array([-1.0, 0.0, 0.0]), size=0.14, cells=2),
    Marker(np.array([2.0, -0.45, 0.7]), np.array([-1.0, 0.0, 0.0]), size=0.16, cells=4),
)


def _frame(noise: DepthNoise, seed: int = 0) -> RenderedFrame:
    scene = tabletop_scene(None, markers=MARKERS, wall_x=2.0)
    return render(scene, robot_camera(), noise=noise, supersample=4, rng=seed)


def _truth(frame: RenderedFrame) -> tuple[np.ndarray, np.ndarray]:
    corners = np.concatenate([m.corners() for m in MARKERS])
    in_cam = frame.to_camera(corners)
    return in_cam, frame.intrinsics.project(in_cam)


@pytest.mark.parametrize("noisy", [False, True])
def test_clicked_corners_to_3d_within_a_millimetre(noisy: bool) -> None:
    noise = DepthNoise(edge_width=0) if noisy else DepthNoise.none()
    frame = _frame(noise)
    truth, pixels = _truth(frame)
    clicked = pixels + np.random.default_rng(1).uniform(-1.5, 1.5, size=pixels.shape)
    targets = targets_from_corners(frame.color, frame.depth, frame.intrinsics, pixels=clicked, radius=25)
    assert len(targets) == len(truth)
    found = np.array([t.point for t in targets])
    err = np.linalg.norm(found - truth, axis=1)
    assert err.max() < 0.001, err
    assert all(t.plane_inliers > 500 for t in targets)


def test_detected_corners_match_the_truth() -> None:
    frame = _frame(DepthNoise.none())
    truth, pixels = _truth(frame)
    # Search where the markers are (as one would mark the target regions in the first frame).
    mask = np.zeros(frame.depth.shape, dtype=bool)
    for u, v in np.round(pixels).astype(int):
        mask[v - 12 : v + 13, u - 12 : u + 13] = True
    detected = detect_corners(frame.color, max_corners=100, quality=0.01, mask=mask)
    # Every true corner is detected and refined to a fifth of a pixel or better.
    dist = np.linalg.norm(detected[None, :, :] - pixels[:, None, :], axis=2)
    nearest = dist.min(axis=1)
    assert np.all(nearest < 0.2), nearest
    targets = targets_from_corners(
        frame.color, frame.depth, frame.intrinsics, mask=mask, max_corners=100, quality=0.01
    )
    points = np.array([t.point for t in targets])
    d3 = np.linalg.norm(points[None, :, :] - truth[:, None, :], axis=2).min(axis=1)
    assert np.all(d3 < 0.001), d3


def test_given_plane_and_refinement() -> None:
    frame = _frame(DepthNoise.none())
    truth, pixels = _truth(frame)
    table = Plane(frame.world2camera[:3, :3] @ [0.0, 0.0, 1.0], 0.0)
    table = Plane(table.normal, -float(table.normal @ frame.to_camera([0.0, 0.0, 0.75])))
    refined = refine_corners(frame.color, np.round(pixels[:1]))
    assert np.linalg.norm(refined - pixels[:1]) < 0.2
    (target,) = targets_from_corners(
        frame.color, frame.depth, frame.intrinsics, pixels=pixels[:1], plane=table
    )
    assert np.linalg.norm(np.array(target.point) - truth[0]) < 0.001


def test_errors() -> None:
    frame = _frame(DepthNoise.none())
    cloud = np.full((48, 64, 3), np.nan)
    with pytest.raises(GeometryError, match="no depth around pixel"):
        local_plane(cloud, (10, 10))
    with pytest.raises(InputError, match="outside"):
        local_plane(cloud, (100, 10))
    with pytest.raises(InputError, match="inside"):
        refine_corners(frame.color, [[-5.0, 3.0]])
    with pytest.raises(InputError, match="grey"):
        detect_corners(np.zeros((4, 4, 2)))
    assert detect_corners(np.zeros((40, 40), np.uint8)).shape == (0, 2)
