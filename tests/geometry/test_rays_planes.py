import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import GeometryError, InputError
from deixis.geometry import Plane, Ray, RaySpec, intersect_rays_plane

from strategies import unit_vectors


def test_ray_from_points_origin_is_the_hand():
    ray = Ray.from_points([0.0, 0.0, 1.0], [0.3, 0.0, 1.0])
    assert np.allclose(ray.origin, [0.3, 0.0, 1.0])
    assert np.allclose(ray.direction, [1.0, 0.0, 0.0])


def test_zero_length_ray_is_rejected_with_its_name():
    with pytest.raises(GeometryError, match="elbow-hand ray has zero length"):
        Ray.from_points([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], name="elbow-hand ray")


@pytest.mark.parametrize(
    ("text", "pair"),
    [
        ("elbow-hand", ("elbow", "hand")),
        ("head-hand", ("head", "hand")),
        ("eye-index", ("eye", "index_tip")),
        ("shoulder-index_tip", ("shoulder", "index_tip")),
        ("right_elbow->right_hand", ("right_elbow", "right_hand")),
    ],
)
def test_ray_spec_parsing(text, pair):
    spec = RaySpec.parse(text)
    assert (spec.from_joint, spec.to_joint) == pair


def test_ray_spec_rejects_nonsense():
    with pytest.raises(InputError, match="cannot parse ray"):
        RaySpec.parse("hand")


@given(unit_vectors().filter(lambda d: abs(d[2]) > 0.05), st.floats(-3, 3))
def test_ray_plane_intersection_lies_on_the_plane(d, height):
    plane = Plane(np.array([0.0, 0.0, 1.0]), -height)
    o = np.array([0.1, 0.2, 1.0])
    pts, t = intersect_rays_plane(o, d, plane, allow_behind=True)
    assert np.isclose(plane.signed_distance(pts), 0.0, atol=1e-9)
    assert np.allclose(pts, o + t * d)


def test_parallel_ray_and_behind_give_nan():
    plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    pts, t = intersect_rays_plane(
        [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], plane
    )
    assert np.all(np.isnan(t))
    assert np.all(np.isnan(pts))


def test_plane_rejects_zero_normal():
    with pytest.raises(GeometryError):
        Plane(np.zeros(3), 1.0)


def test_plane_basis_is_orthonormal_and_in_plane():
    plane = Plane.from_point_normal([0, 0, 1], [1.0, 1.0, 0.0])
    b = plane.basis()
    assert np.allclose(b @ b.T, np.eye(2))
    assert np.allclose(b @ plane.normal, 0.0)
