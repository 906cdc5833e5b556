import numpy as np
import pytest

from deixis.errors import InputError
from deixis.geometry import hand_frames
from deixis.model import AngularErrorModel
from deixis.resolve import Candidates
from deixis.resolve.kernel import angular_distances, angular_distances_numpy
from deixis.skeleton import Pose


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


@pytest.mark.parametrize("metric", ["mahalanobis", "paper"])
def test_numba_kernel_matches_numpy_reference(metric):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(5000, 3)) + [2.0, 0.0, 1.0]
    origin = np.array([0.3, 0.1, 1.2])
    rot = hand_frames(np.array([1.0, 0.2, -0.3]), (0, 0, 1))
    mean = np.array([0.05, -0.1])
    cov = np.array([[0.01, 0.002], [0.002, 0.02]]) if metric == "mahalanobis" else np.diag([0.01, 0.02])
    fast = angular_distances(pts, origin, rot, mean, cov, metric)
    ref = angular_distances_numpy(pts, origin, rot, mean, cov, metric)
    assert np.array_equal(np.isinf(fast), np.isinf(ref))
    finite = np.isfinite(ref)
    assert np.allclose(fast[finite], ref[finite], rtol=1e-10, atol=1e-12)


def test_large_cloud_path_equals_small_cloud_path():
    pose = Pose({"right_elbow": [0, 0, 1.2], "right_hand": [0.3, 0, 1.2]})
    m = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(10000, 3)) + [2, 0, 1]
    big = m.distances(pose, pts)  # numba path (>= 4096 points)
    small = np.concatenate([m.distances(pose, chunk) for chunk in np.array_split(pts, 10)])
    assert np.allclose(big[np.isfinite(big)], small[np.isfinite(small)])
