"""Rays from absurd coordinates: a clear GeometryError, not a direction lost to overflow."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import GeometryError
from deixis.geometry.rays import MAX_COORDINATE, Ray, unit


def test_coordinates_near_1e200_are_not_a_zero_length_ray() -> None:
    # Before: the difference overflowed, the direction became 0 and the message said "zero length".
    with pytest.raises(GeometryError, match=r"a joint coordinate of 1e\+200 m is beyond the ±1,000,000 m"):
        Ray.from_points([1e200, 0.0, 1.0], [1e200, 1.0, 1.0])


def test_the_bound_itself_is_a_position() -> None:
    ray = Ray.from_points([MAX_COORDINATE, 0.0, 0.0], [MAX_COORDINATE - 1.0, 0.0, 0.0])
    assert np.allclose(ray.direction, [-1.0, 0.0, 0.0])


def test_unit_of_a_vector_whose_norm_overflows() -> None:
    with pytest.raises(GeometryError, match="NaN or infinite"):
        unit([1e200, 1e200, 0.0])
