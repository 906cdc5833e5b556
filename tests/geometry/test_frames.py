import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from deixis.errors import GeometryError, InputError
from deixis.geometry import angles_from_points, hand_frames

from strategies import non_vertical, rotations, unit_vectors

UP = np.array([0.0, 0.0, 1.0])


@given(unit_vectors(), st.sampled_from(["gravity", "axis-angle"]))
def test_frames_are_proper_rotations(d, frame):
    rot = hand_frames(d, UP, frame=frame)
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(rot), 1.0, atol=1e-9)
    assert np.allclose(rot[:, 2], d, atol=1e-9)


@given(non_vertical())
def test_gravity_frame_x_is_horizontal_and_to_the_right(d):
    rot = hand_frames(d, UP)
    x, y = rot[:, 0], rot[:, 1]
    assert abs(np.dot(x, UP)) < 1e-9
    assert np.dot(y, UP) <= 1e-12  # y points down (or is horizontal for a vertical-ish ray)
    # "right" of a forward direction f under up u is f x u.
    assert np.allclose(x, np.cross(d, UP) / np.linalg.norm(np.cross(d, UP)), atol=1e-9)


def test_gravity_frame_vertical_ray_falls_back_without_nan():
    for d in (UP, -UP):
        rot = hand_frames(d, UP)
        assert np.all(np.isfinite(rot))
        assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)


@given(unit_vectors().filter(lambda d: d[2] > -0.999))
def test_axis_angle_frame_matches_scipy(d):
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    angle = np.arctan2(np.linalg.norm(axis), np.dot(z, d))  # arccos loses the angle of near-z rays
    if np.linalg.norm(axis) < 1e-12:
        expected = np.eye(3)
    else:
        expected = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    assert np.allclose(hand_frames(d, frame="axis-angle"), expected, atol=1e-9)


def test_axis_angle_pointing_at_the_camera_is_defined():
    rot = hand_frames([0.0, 0.0, -1.0], frame="axis-angle")
    assert np.allclose(rot, np.diag([1.0, -1.0, -1.0]))


def test_batched_frames_equal_single_frames():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(5, 4, 3))
    batched = hand_frames(d, UP)
    for idx in np.ndindex(5, 4):
        assert np.allclose(batched[idx], hand_frames(d[idx], UP))


@given(non_vertical(), st.floats(0.1, 5.0))
def test_target_on_the_ray_has_zero_angles(d, t):
    origin = np.array([0.3, -0.2, 1.1])
    rot = hand_frames(d, UP)
    angles, front = angles_from_points(origin + t * d, origin, rot)
    assert front
    assert np.allclose(angles, 0.0, atol=1e-9)


@given(non_vertical(margin=0.05), st.floats(0.01, 0.5))
def test_moving_the_target_right_makes_theta_positive_and_down_makes_psi_positive(d, s):
    origin = np.zeros(3)
    rot = hand_frames(d, UP)
    right = np.cross(d, UP) / np.linalg.norm(np.cross(d, UP))
    (th, ps), _ = angles_from_points(2 * d + s * right, origin, rot)
    assert th > 0 and abs(ps) < 1e-9
    down = np.cross(d, right)
    (th, ps), _ = angles_from_points(2 * d + s * down, origin, rot)
    assert ps > 0 and abs(th) < 1e-9


@given(non_vertical(margin=0.05), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_mirror_symmetry_flips_theta(d, a, b):
    """Mirroring the scene through a vertical plane containing the ray flips theta and keeps psi."""
    rot = hand_frames(d, UP)
    origin = np.array([0.0, 0.0, 1.0])
    p = origin + 2 * d + a * rot[:, 0] + b * rot[:, 1]
    n = rot[:, 0]  # the mirror plane's normal: horizontal and perpendicular to the ray
    mirror = np.eye(3) - 2 * np.outer(n, n)
    (th, ps), _ = angles_from_points(p, origin, rot)
    d2 = mirror @ d
    (th2, ps2), _ = angles_from_points(origin + mirror @ (p - origin), origin, hand_frames(d2, UP))
    assert np.isclose(th2, -th, atol=1e-9) and np.isclose(ps2, ps, atol=1e-9)


@given(rotations(), non_vertical(margin=0.05))
def test_angles_are_invariant_under_rigid_motion_of_the_whole_scene(rot_w, d):
    origin = np.array([0.2, 0.1, 1.3])
    pts = np.array([[2.0, 0.3, 0.7], [1.0, -0.4, 1.0], [3.0, 1.0, 2.0]])
    a1, f1 = angles_from_points(pts, origin, hand_frames(d, UP))
    t = np.array([1.0, -2.0, 0.5])
    up2 = rot_w @ UP
    a2, f2 = angles_from_points(pts @ rot_w.T + t, rot_w @ origin + t, hand_frames(rot_w @ d, up2))
    clear = np.abs((pts - origin) @ d) > 1e-6  # points exactly beside the hand may flip by rounding
    assert np.allclose(a1[clear], a2[clear], atol=1e-9)
    assert np.array_equal(f1[clear], f2[clear])


def test_points_behind_the_hand_are_flagged():
    _, front = angles_from_points(
        [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], np.zeros(3), hand_frames([1.0, 0.0, 0.0])
    )
    assert front.tolist() == [False, True]


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(GeometryError, match="zero length"):
        hand_frames([0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match="NaN"):
        hand_frames([np.nan, 0.0, 1.0])
    with pytest.raises(InputError, match="shape"):
        hand_frames([1.0, 0.0])
    with pytest.raises(InputError, match="unknown hand frame"):
        hand_frames([1.0, 0.0, 0.0], frame="bogus")  # type: ignore[arg-type]
