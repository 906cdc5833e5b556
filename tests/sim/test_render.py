"""The ray-cast RGB-D renderer: geometry against closed forms, the noise model, the tabletop scene."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.perception.intrinsics import KINECT_V1
from deixis.sim.render import (
    COKE_CAN_HEIGHT,
    COKE_CAN_RADIUS,
    Box,
    Cylinder,
    DepthNoise,
    Marker,
    RenderScene,
    look_at,
    render,
    robot_camera,
    tabletop_scene,
)

SMALL = KINECT_V1.scaled(0.5)


def test_look_at_is_an_optical_frame() -> None:
    pose = look_at((0, 0, 1), (2, 0, 1))
    rot = pose[:3, :3]
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rot[:, 2], [1, 0, 0])  # z forward
    np.testing.assert_allclose(rot[:, 1], [0, 0, -1])  # y down
    np.testing.assert_allclose(rot[:, 0], [0, -1, 0])  # x right (world -y when looking along +x)
    with pytest.raises(InputError):
        look_at((0, 0, 0), (0, 0, 5))


def test_floor_depth_is_exact() -> None:
    # Camera 1.5 m up looking straight down: every pixel sees the floor at z = 1.5 m.
    pose = look_at((0, 0, 1.5), (0, 0, 0), up=(1, 0, 0))
    frame = render(RenderScene(), pose, SMALL, noise=DepthNoise.none(), supersample=1)
    np.testing.assert_allclose(frame.depth_true, 1.5, atol=1e-6)
    assert np.all(frame.depth == 1500)
    assert np.all(frame.labels == -3)


def test_box_top_and_cylinder_side_depths() -> None:
    pose = look_at((0, 0, 2.0), (0, 0, 0), up=(1, 0, 0))
    box = Box((0.3, 0.0, 0.25), (0.2, 0.2, 0.5))
    can = Cylinder((-0.3, 0.0, 0.0))
    frame = render(RenderScene(objects=(box, can)), pose, SMALL, noise=DepthNoise.none(), supersample=1)
    centre_px = SMALL.project(frame.to_camera([box.center, can.base]))
    u, v = np.round(centre_px[0]).astype(int)
    assert frame.labels[v, u] == 0
    assert frame.depth_true[v, u] == pytest.approx(1.5, abs=1e-5)  # the box top at z = 0.5
    u, v = np.round(centre_px[1]).astype(int)
    assert frame.labels[v, u] == 1
    assert frame.depth_true[v, u] == pytest.approx(2.0 - COKE_CAN_HEIGHT, abs=1e-5)


def test_cylinder_silhouette_width() -> None:
    # A can 1 m in front of a level camera: its silhouette is 2 r f / d_tangent pixels wide.
    pose = look_at((0, 0, 0.061), (1, 0, 0.061))
    frame = render(
        RenderScene(objects=(Cylinder((1.0, 0.0, 0.0)),), floor_z=None), pose, KINECT_V1,
        noise=DepthNoise.none(), supersample=1,
    )  # fmt: skip
    row = frame.labels[int(KINECT_V1.cy)]
    width = np.count_nonzero(row == 0)
    half_angle = np.arcsin(COKE_CAN_RADIUS / 1.0)
    expected = 2 * KINECT_V1.fx * np.tan(half_angle)
    assert abs(width - expected) <= 1.5


def test_noise_model() -> None:
    pose = look_at((0, 0, 2.0), (0, 0, 0), up=(1, 0, 0))
    noise = DepthNoise(edge_width=0, color_sigma=0.0)
    frame = render(RenderScene(), pose, SMALL, noise=noise, supersample=1, rng=0)
    err = frame.depth.astype(float) / 1000 - frame.depth_true
    sigma = noise.sigma_quad * 2.0**2
    assert np.std(err) == pytest.approx(np.sqrt(sigma**2 + 0.001**2 / 12), rel=0.05)
    assert abs(np.mean(err)) < 3e-4
    far = render(RenderScene(), look_at((0, 0, 6.0), (0, 0, 0), up=(1, 0, 0)), SMALL, noise=noise, rng=0)
    assert np.all(far.depth == 0)  # beyond max_range


def test_holes_at_depth_edges_only() -> None:
    pose = look_at((0, 0, 2.0), (0, 0, 0), up=(1, 0, 0))
    scene = RenderScene(objects=(Box((0, 0, 0.25), (0.4, 0.4, 0.5)),))
    frame = render(scene, pose, SMALL, noise=DepthNoise(sigma_quad=0.0), supersample=1, rng=0)
    holes = frame.depth == 0
    assert holes.any()
    obj = frame.labels == 0
    # Every hole touches the box's silhouette; the interior of the box top has none.
    import cv2

    border = cv2.dilate(obj.astype(np.uint8), np.ones((3, 3), np.uint8)) != cv2.erode(
        obj.astype(np.uint8), np.ones((3, 3), np.uint8)
    )
    assert np.all(border[holes])


def test_marker_corners_lie_on_the_surface() -> None:
    m = Marker((1.0, 0.5, 0.75), (0, 0, 1), size=0.2, cells=4, up=(1, 0, 0))
    corners = m.corners()
    assert corners.shape == (9, 3)
    np.testing.assert_allclose(corners[:, 2], 0.75)
    np.testing.assert_allclose(corners[4], m.center)


def test_tabletop_scene_and_seeding() -> None:
    scene = tabletop_scene(0.04)
    a, b = scene.objects
    assert isinstance(a, Cylinder) and isinstance(b, Cylinder)
    gap = np.linalg.norm(a.base - b.base) - 2 * COKE_CAN_RADIUS
    assert gap == pytest.approx(0.04)
    f1 = render(scene, robot_camera(), SMALL, rng=3, supersample=1)
    f2 = render(scene, robot_camera(), SMALL, rng=3, supersample=1)
    np.testing.assert_array_equal(f1.depth, f2.depth)
    np.testing.assert_array_equal(f1.color, f2.color)
    assert f1.color.dtype == np.uint8 and f1.depth.dtype == np.uint16
    assert {0, 1} <= set(np.unique(f1.labels).tolist())
    np.testing.assert_allclose(f1.world2camera @ f1.camera2world, np.eye(4), atol=1e-12)


def test_bad_arguments() -> None:
    with pytest.raises(InputError):
        render(RenderScene(), np.eye(3))
    with pytest.raises(InputError):
        render(RenderScene(), np.diag([2.0, 1, 1, 1]))
    with pytest.raises(InputError):
        tabletop_scene(-0.01)
    with pytest.raises(InputError):
        Cylinder((0, 0, 0), radius=0)
    with pytest.raises(InputError):
        Box((0, 0, 0), (1, 0, 1))


def test_ground_truth_candidates_are_the_visible_surfaces():
    from deixis.sim.render import render, robot_camera, tabletop_scene

    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    cands = frame.candidates()
    assert cands.labels == ("can A", "can B")
    for i, can in enumerate(frame.objects):
        pts = cands.object_points(i)
        assert pts.shape[0] > 100
        radial = np.linalg.norm(pts[:, :2] - can.base[:2], axis=1)
        on_side = pts[:, 2] < can.base[2] + can.height - 1e-3
        # Side points lie on the cylinder's surface (within 2 mm), facing the camera.
        assert np.all(np.abs(radial[on_side] - can.radius) < 2e-3)
        cam = frame.camera2world[:3, 3]
        facing = (pts[on_side, :2] - can.base[:2]) @ (cam[:2] - can.base[:2])
        assert np.all(facing > -1e-9)
    in_cam = frame.candidates("camera")
    assert np.allclose(frame.to_camera(cands.points), in_cam.points, atol=1e-6)
