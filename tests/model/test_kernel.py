"""The fast kernel of the angular model against its numpy reference, and the model's two paths."""

import numpy as np
import pytest

from deixis.geometry import hand_frames
from deixis.model import AngularErrorModel
from deixis.model.kernel import angular_distances, angular_distances_numpy
from deixis.skeleton import Pose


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
