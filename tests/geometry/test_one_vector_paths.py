"""The one-vector paths (one ray, one hand frame, in Python floats) against the batched numpy code.

A resolve reads one ray and builds one hand frame per gesture; those now skip numpy's per-call
overhead. They must give what the batched code gives, refuse what it refuses, and hand the vertical
fallback to it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import GeometryError, InputError
from deixis.geometry import hand_frames
from deixis.geometry.rays import Ray, RaySpec, unit
from deixis.skeleton.pose import Pose

from strategies import unit_vectors

UP = np.array([0.0, 0.0, 1.0])


@given(unit_vectors(), unit_vectors())
def test_one_gravity_frame_equals_the_batched_one(d, up):
    one = hand_frames(d, up)
    batched = hand_frames(d[None, :], up)[0]
    np.testing.assert_allclose(one, batched, rtol=0, atol=1e-15)


@pytest.mark.parametrize("tilt", [0.0, 1e-12, 1e-10, -1e-10])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_vertical_ray_takes_the_batched_fallback(tilt, sign):
    d = np.array([tilt, 0.0, sign])
    one = hand_frames(d, UP)
    assert np.array_equal(one, hand_frames(d[None, :], UP)[0])
    assert np.allclose(one.T @ one, np.eye(3), atol=1e-12)


@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3).filter(lambda v: any(v)))
def test_unit_of_one_array_equals_the_general_path(v):
    if np.linalg.norm(v) < 1e-12:
        return
    np.testing.assert_allclose(unit(np.array(v)), unit([v])[0], rtol=0, atol=2e-16)


@pytest.mark.parametrize(
    ("vector", "message"),
    [
        ([np.nan, 0.0, 1.0], "NaN or infinite"),
        ([np.inf, 0.0, 1.0], "NaN or infinite"),
        ([1e200, 1e200, 0.0], "NaN or infinite"),  # the norm overflows
        ([0.0, 0.0, 0.0], "zero length"),
        ([1e-13, 0.0, 0.0], "zero length"),
    ],
)
def test_unit_of_one_array_refuses_what_the_general_path_refuses(vector, message):
    for value in (np.array(vector), [vector]):
        with pytest.raises(GeometryError, match=message):
            unit(value, "up vector")


def test_a_ray_from_points_of_another_shape_is_refused():
    with pytest.raises(GeometryError, match=r"expected two positions of shape \(3,\)"):
        Ray.from_points(np.zeros((2, 3)), np.ones((2, 3)))


def _pose() -> Pose:
    return Pose(
        {
            "right_elbow": [0.0, -0.2, 1.2],
            "right_hand": [0.3, -0.2, 1.3],
            "left_elbow": [0.0, 0.2, 1.2],
            "left_hand": [0.1, 0.3, 1.0],
            "head": [0.0, 0.0, 1.7],
        }
    )


def test_a_pose_reads_each_ray_once_and_shares_it_read_only():
    pose = _pose()
    ray = pose.ray("elbow-hand", "right")
    assert pose.ray("elbow-hand", "right") is ray
    np.testing.assert_allclose(ray.direction, np.array([0.3, 0.0, 0.1]) / np.hypot(0.3, 0.1))
    for arr in (ray.origin, ray.direction):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0
    assert not np.allclose(pose.ray("elbow-hand", "left").direction, ray.direction)
    assert np.allclose(pose.ray(RaySpec.parse("head-hand"), "right").origin, [0.3, -0.2, 1.3])
    assert pose.ray("elbow-hand", "right").direction[0] == ray.direction[0]


def test_a_missing_joint_is_refused_every_time_not_cached():
    pose = Pose({"right_hand": [0.3, -0.2, 1.3]})
    for _ in range(2):
        with pytest.raises(InputError, match="right_elbow"):
            pose.ray("elbow-hand", "right")


def test_a_joint_replaced_after_a_ray_was_read_gives_the_new_ray():
    # The joint arrays are read-only, but the mapping is a dict: a caller may replace an entry. The
    # cached ray must not outlive the joint it was read from.
    pose = _pose()
    before = pose.ray("elbow-hand", "right")
    hand = next(j for j in pose.joints if j.value == "right_hand")
    pose.joints[hand] = np.array([0.0, -0.2, 1.6])  # type: ignore[index]
    after = pose.ray("elbow-hand", "right")
    assert after is not before
    expected = Ray.from_points(pose.joint("elbow", "right"), np.array([0.0, -0.2, 1.6]))
    np.testing.assert_array_equal(after.direction, expected.direction)
    assert pose.ray("elbow-hand", "right") is after
