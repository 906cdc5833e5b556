import numpy as np
import pytest

from deixis.errors import InputError
from deixis.resolve import Candidates


def test_from_labelled_cloud_groups_and_drops_background_and_nan():
    pts = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [np.nan, 0, 0], [3, 3, 3]], dtype=float)
    ids = np.array([2, 1, 2, 1, -1])
    c = Candidates.from_labelled_cloud(pts, ids, {"1": "cup"})
    assert c.ids == ("1", "2")
    assert c.labels == ("cup", None)
    assert np.allclose(c.object_points(1), [[0, 0, 0], [2, 2, 2]])
    assert np.allclose(c.centroids, [[1, 1, 1], [1, 1, 1]])


def test_min_per_object_returns_value_and_point():
    c = Candidates.from_objects([("a", [[0, 0, 0], [1, 0, 0]]), ("b", [[2, 0, 0], [3, 0, 0], [4, 0, 0]])])
    mins, where = c.min_per_object(np.array([5.0, 1.0, 3.0, 0.5, 0.5]))
    assert mins.tolist() == [1.0, 0.5]
    assert where.tolist() == [1, 3]


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Candidates.from_points([], np.zeros((0, 3))), "no candidates"),
        (lambda: Candidates.from_points(["a", "a"], np.zeros((2, 3))), "appears more than once"),
        (lambda: Candidates.from_points(["a"], [[np.nan, 0, 0]]), "target 'a' has a NaN"),
        (
            lambda: Candidates.from_objects([("cup", np.full((3, 3), np.nan))]),
            "object 'cup' has no valid points",
        ),
        (lambda: Candidates.from_objects([("cup", np.zeros((0, 3)))]), "object 'cup' has no valid points"),
        (lambda: Candidates.from_points(["a"], [[0, 0]]), "shape"),
        (lambda: Candidates.from_labelled_cloud(np.zeros((2, 3)), [-1, -1]), "no labelled object points"),
    ],
)
def test_bad_candidates(build, message):
    with pytest.raises(InputError, match=message):
        build()
