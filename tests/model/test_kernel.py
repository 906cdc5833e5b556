"""The angular model's kernel against its float64 reference: the error bound, branch cuts, backends."""

import math

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.geometry import hand_frames
from deixis.model import AngularErrorModel, kernel
from deixis.model.kernel import (
    ANGLE_ERROR_BOUND,
    LEFT_EXTRA,
    NUMPY_MAX_POINTS,
    POLYNOMIAL_ERROR,
    angular_distances,
    angular_distances_numpy,
    atan2_f32,
    backend_for,
    distance_error_bound,
    nearest_points,
)
from deixis.resolve import Candidates, ResolverConfig, resolve
from deixis.skeleton import Pose

U = 2.0**-24
COVARIANCES = {
    "diagonal": (np.diag(np.deg2rad([6.6, 10.9]) ** 2), "mahalanobis"),
    "correlated": (np.array([[0.01, 0.006], [0.006, 0.02]]), "mahalanobis"),
    "paper": (np.diag(np.deg2rad([6.6, 10.9]) ** 2), "paper"),
    "tight": (np.diag(np.deg2rad([0.05, 0.3]) ** 2), "mahalanobis"),
}


def _branch_cut_pairs() -> tuple[np.ndarray, np.ndarray]:
    """``(y, x)`` float32 on and next to atan2's special lines: the axes, both signed zeros, |y| = |x|."""
    mags = np.array([0.0, 1e-30, 1e-7, 0.3, 1.0, 7.0, 1e7, 1e30], dtype=np.float32)
    ys, xs = [], []
    for a in mags:
        for b in mags:
            for sy in (1.0, -1.0):
                for sx in (1.0, -1.0):
                    ys.append(np.float32(sy) * a)
                    xs.append(np.float32(sx) * b)
    diag = np.float32(0.7)
    below, above = np.nextafter(diag, np.float32(0)), np.nextafter(diag, np.float32(1))
    for d in (below, diag, above):  # |y| = |x| and its float32 neighbours: where the reduction swaps
        for sy in (1.0, -1.0):
            for sx in (1.0, -1.0):
                ys.append(np.float32(sy) * d)
                xs.append(np.float32(sx) * diag)
    return np.array(ys, dtype=np.float32), np.array(xs, dtype=np.float32)


def test_atan2_f32_keeps_its_bound_on_ten_million_directions_and_the_branch_cuts() -> None:
    rng = np.random.default_rng(12)
    worst_right = worst_left = 0.0
    n_total = 0
    for _ in range(50):
        angle = rng.uniform(-math.pi, math.pi, 200_000)
        r = np.exp(rng.uniform(-20, 20, angle.size))  # radii from 2e-9 to 5e8
        y = (r * np.sin(angle)).astype(np.float32)
        x = (r * np.cos(angle)).astype(np.float32)
        want = np.arctan2(y.astype(np.float64), x.astype(np.float64))
        err = np.abs(atan2_f32(y, x).astype(np.float64) - want)
        right = x >= 0
        worst_right = max(worst_right, float(err[right].max()))
        worst_left = max(worst_left, float(err[~right].max()))
        n_total += angle.size
    y, x = _branch_cut_pairs()
    got = atan2_f32(y, x)
    want = np.arctan2(y.astype(np.float64), x.astype(np.float64))
    # On the cuts, the same signed values as IEEE atan2: +-0, +-pi/2, +-pi by the signs of the zeros.
    exact = (y == 0) | (x == 0)
    assert np.array_equal(np.signbit(got[exact]), np.signbit(want[exact]))
    err_cuts = np.abs(got.astype(np.float64) - want)
    right = np.signbit(x) == 0
    worst_right = max(worst_right, float(err_cuts[right].max()))
    worst_left = max(worst_left, float(err_cuts[~right].max()))
    # Inputs already float32: the polynomial's error and the quotient's rounding (u / 2).
    assert n_total >= 10_000_000
    assert worst_right <= POLYNOMIAL_ERROR + 0.5 * U
    assert worst_left <= POLYNOMIAL_ERROR + LEFT_EXTRA + 0.5 * U
    # The bound is not vacuous: the polynomial is a float32 one.
    assert worst_right > 1e-8


def _hand_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Hand-frame directions: uniform on the sphere, and concentrated on theta = 0, +-45 deg and 90 deg."""
    d = rng.normal(size=(n, 3))
    quarter = n // 4
    d[:quarter, 0] *= 1e-6  # x ~ 0: theta's sign changes
    d[quarter : 2 * quarter, 0] = (
        np.abs(d[quarter : 2 * quarter, 2])
        * rng.choice([-1, 1], quarter)
        * (1 + rng.normal(0, 1e-7, quarter))
    )  # |x| ~ z: the reduction swaps
    d[2 * quarter : 3 * quarter, 2] *= 1e-6  # z ~ 0: angles near +-90 deg, and the front/behind cut
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(COVARIANCES))
def test_numba_distances_keep_the_bound_on_ten_million_directions(case: str) -> None:
    cov, metric = COVARIANCES[case]
    rng = np.random.default_rng(sum(map(ord, case)))
    mean = np.array([-0.066, 0.197])
    n_total = 0
    worst_ratio = 0.0
    chunks, size = (50 if case == "diagonal" else 10), 200_000
    for _ in range(chunks):
        origin = rng.uniform(-2, 2, 3)
        rot = hand_frames(rng.normal(size=3), (0.0, 0.0, 1.0))
        h = _hand_directions(rng, size) * rng.uniform(0.05, 5.0, (size, 1))
        pts = (origin + h @ rot.T).astype(np.float32)
        fast = angular_distances(pts, origin, rot, mean, cov, metric, backend="numba")
        # float64 numpy (the reference's formulas, to 1e-12: test_numpy_backend_is_the_reference).
        ref = angular_distances(pts, origin, rot, mean, cov, metric, backend="numpy")
        assert np.array_equal(np.isinf(fast), np.isinf(ref))
        finite = np.isfinite(ref)
        bound = distance_error_bound(cov, mean, metric, ref[finite]) + 1e-12 * (1 + ref[finite])
        ratio = np.abs(fast[finite] - ref[finite]) / bound
        worst_ratio = max(worst_ratio, float(ratio.max()))
        n_total += pts.shape[0]
    assert n_total >= (10_000_000 if case == "diagonal" else 2_000_000)
    assert worst_ratio <= 1.0


def test_exact_branch_cuts_in_the_hand_frame() -> None:
    # Identity frame at the origin: hand-frame coordinates are the points, so the cuts are hit exactly.
    z = np.float32(0.8)
    pts = np.array(
        [
            [0.0, 0.0, z],  # on the ray
            [-0.0, 0.0, z],
            [z, 0.0, z],  # |x| = z: theta = 45 deg
            [-z, -z, z],
            [1.0, 0.0, 1e-30],  # z -> 0+: theta -> 90 deg, still in front
            [1.0, 0.0, 0.0],  # z = 0: not in front
            [1.0, 0.0, -0.0],
            [0.0, 0.0, -1.0],  # behind
            [0.0, 0.0, 1e-38],
        ],
        dtype=np.float32,
    )
    cov = np.diag([0.01, 0.02])
    mean = np.zeros(2)
    fast = angular_distances(pts, np.zeros(3), np.eye(3), mean, cov, backend="numba")
    ref = angular_distances_numpy(pts.astype(np.float64), np.zeros(3), np.eye(3), mean, cov)
    assert np.array_equal(np.isinf(fast), np.isinf(ref))
    assert list(np.isinf(ref)) == [False, False, False, False, False, True, True, True, False]
    finite = np.isfinite(ref)
    assert np.all(np.abs(fast[finite] - ref[finite]) <= distance_error_bound(cov, mean, distance=ref[finite]))
    assert fast[0] == 0.0 and fast[1] == 0.0


@pytest.mark.parametrize("metric", ["mahalanobis", "paper"])
def test_numpy_backend_is_the_reference(metric: str) -> None:
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(20_000, 3)) + [2.0, 0.0, 1.0]
    origin = np.array([0.3, 0.1, 1.2])
    rot = hand_frames(np.array([1.0, 0.2, -0.3]), (0, 0, 1))
    mean = np.array([0.05, -0.1])
    cov = np.array([[0.01, 0.002], [0.002, 0.02]]) if metric == "mahalanobis" else np.diag([0.01, 0.02])
    fast = angular_distances(pts, origin, rot, mean, cov, metric, backend="numpy")
    ref = angular_distances_numpy(pts, origin, rot, mean, cov, metric)
    assert np.array_equal(np.isinf(fast), np.isinf(ref))
    finite = np.isfinite(ref)
    assert np.allclose(fast[finite], ref[finite], rtol=1e-12, atol=1e-12)


def _objects(rng: np.random.Generator, sizes: list[int]) -> tuple[np.ndarray, np.ndarray]:
    centres = rng.uniform([0.6, -0.8, 0.7], [1.4, 0.8, 0.9], (len(sizes), 3))
    pts = np.concatenate([c + rng.normal(0, 0.03, (s, 3)) for c, s in zip(centres, sizes, strict=True)])
    return pts.astype(np.float32), np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("threads", [1, 3])
def test_nearest_points_is_the_minimum_of_the_per_point_distances(backend: str, threads: int) -> None:
    rng = np.random.default_rng(5)
    # Objects of one point, of fewer points than a lane block, and of many blocks (across thread ranges).
    sizes = [1, 5, 16, 17, 700, 40_000, 3, 90_000, 2, 513]
    pts, off = _objects(rng, sizes)
    origin = np.array([2.0, 0.1, 1.3])
    rot = hand_frames(np.array([-1.0, 0.0, -0.4]), (0, 0, 1))
    mean, cov = np.array([-0.066, 0.197]), np.diag(np.deg2rad([6.6, 10.9]) ** 2)
    d, where = nearest_points(pts, off, origin, rot, mean, cov, backend=backend, threads=threads)  # type: ignore[arg-type]
    per_point = angular_distances(pts, origin, rot, mean, cov, backend=backend)  # type: ignore[arg-type]
    ref = angular_distances_numpy(pts.astype(np.float64), origin, rot, mean, cov)
    ref_min = np.minimum.reduceat(ref, off[:-1])
    bound = distance_error_bound(cov, mean, distance=ref_min)
    assert np.all(np.abs(d - ref_min) <= bound + 1e-12)
    # The point named is the object's, and as near as the bound allows; on the same backend, its first.
    assert np.all((where >= off[:-1]) & (where < off[1:]))
    assert np.all(ref[where] <= ref_min + 2 * bound + 1e-12)
    same_min = np.minimum.reduceat(per_point, off[:-1])
    assert np.array_equal(d, same_min) if backend == "numpy" else np.allclose(d, same_min, rtol=1e-6)
    if backend == "numpy":
        spans = zip(off[:-1], off[1:], d, strict=True)
        first = [int(a + np.flatnonzero(per_point[a:b] == m)[0]) for a, b, m in spans]
        assert list(where) == first


def test_threads_give_the_same_answer_as_one() -> None:
    rng = np.random.default_rng(8)
    pts, off = _objects(rng, [100_000, 7, 60_000, 1, 40_000])
    args = (np.array([2.0, 0.0, 1.3]), hand_frames(np.array([-1.0, 0.0, -0.4]), (0, 0, 1)))
    stats = (np.array([0.01, 0.02]), np.diag([0.02, 0.03]))
    one = nearest_points(pts, off, *args, *stats, backend="numba", threads=1)
    two = nearest_points(pts, off, *args, *stats, backend="numba", threads=2)
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])
    d1 = angular_distances(pts, *args, *stats, backend="numba", threads=1)
    d4 = angular_distances(pts, *args, *stats, backend="numba", threads=4)
    assert np.array_equal(d1, d4)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_an_object_wholly_behind_the_hand_is_inf_at_its_first_point(backend: str) -> None:
    behind = np.array([[-1.0, 0.0, 0.0], [-2.0, 0.1, 0.0]], dtype=np.float32)
    ahead = np.array([[1.0, 0.0, 0.0]] * 5000, dtype=np.float32)
    pts = np.concatenate([ahead, behind, ahead])
    off = np.array([0, 5000, 5002, 10002])
    rot = hand_frames(np.array([1.0, 0.0, 0.0]), (0, 0, 1))
    d, where = nearest_points(pts, off, np.zeros(3), rot, np.zeros(2), np.eye(2) * 0.01, backend=backend)  # type: ignore[arg-type]
    assert np.isinf(d[1]) and where[1] == 5000
    assert d[0] == d[2] == 0.0 and where[0] == 0 and where[2] == 5002


def test_float64_points_and_read_only_arrays_score_alike() -> None:
    rng = np.random.default_rng(2)
    pts32, off = _objects(rng, [3000, 5000])
    pts64 = pts32.astype(np.float64)
    frozen = pts32.copy()
    frozen.flags.writeable = False
    args = (np.array([2.0, 0.0, 1.3]), hand_frames(np.array([-1.0, 0.0, -0.4]), (0, 0, 1)))
    stats = (np.array([0.01, 0.02]), np.diag([0.02, 0.03]))
    a = nearest_points(pts32, off, *args, *stats, backend="numba")
    b = nearest_points(pts64, off, *args, *stats, backend="numba")
    c = nearest_points(frozen, off, *args, *stats, backend="numba")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[0], c[0]) and np.array_equal(a[1], c[1])


def test_backend_choice() -> None:
    assert backend_for(10) == "numpy"
    assert backend_for(NUMPY_MAX_POINTS - 1) == "numpy"
    assert backend_for(10, "numba") == "numba"
    assert backend_for(10**9) == "numba"
    kernel.load()  # once numba is loaded, large clouds use it
    assert backend_for(NUMPY_MAX_POINTS) == "numba"
    with pytest.raises(InputError, match="unknown backend"):
        backend_for(10, "cuda")  # type: ignore[arg-type]


def test_bad_inputs_are_input_errors() -> None:
    rot, cov = np.eye(3), np.eye(2)
    with pytest.raises(InputError, match="shape"):
        angular_distances(np.zeros((4, 2)), np.zeros(3), rot, np.zeros(2), cov)
    with pytest.raises(InputError, match="offsets"):
        nearest_points(np.zeros((4, 3)), [0, 2, 2, 4], np.zeros(3), rot, np.zeros(2), cov)
    with pytest.raises(InputError, match="positive definite"):
        angular_distances(np.zeros((4, 3)), np.zeros(3), rot, np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(InputError, match="threads"):
        kernel.set_threads(0)


def test_the_bound_grows_with_distance_and_with_a_tighter_model() -> None:
    cov = np.diag(np.deg2rad([6.6, 10.9]) ** 2)
    near, far = distance_error_bound(cov, distance=[1.0, 10.0])
    assert 0 < near < far < 1e-4
    assert distance_error_bound(cov / 100) > distance_error_bound(cov)
    assert ANGLE_ERROR_BOUND < 3e-7


def test_large_cloud_path_equals_small_cloud_path() -> None:
    pose = Pose({"right_elbow": [0, 0, 1.2], "right_hand": [0.3, 0, 1.2]})
    m = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(10000, 3)) + [2, 0, 1]
    big = m.distances(pose, pts)  # the kernel (>= NUMPY_MAX_POINTS points)
    small = np.concatenate([m.distances(pose, chunk) for chunk in np.array_split(pts, 10)])
    assert np.array_equal(np.isinf(big), np.isinf(small))
    finite = np.isfinite(small)
    bound = distance_error_bound(m.covariance_, m.mean_, distance=small[finite])
    assert np.all(np.abs(big[finite] - small[finite]) <= bound)


def test_resolve_decides_as_the_per_point_minimum() -> None:
    pose = Pose({"right_elbow": [2.0, 0.2, 1.4], "right_hand": [1.7, 0.15, 1.2]})
    m = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    rng = np.random.default_rng(4)
    pts, off = _objects(rng, [30_000, 20_000, 25_000])
    cands = Candidates(("a", "b", "c"), pts, off, (None, None, None))
    for backend_loaded in (False, True):
        if backend_loaded:
            kernel.load()
        got = resolve(m, pose, cands, arm="right", config=ResolverConfig())
        d_ref = cands.min_per_object(m.distances(pose, pts.astype(np.float64)))[0]
        order = np.argsort(d_ref)
        assert [c.id for c in got.candidates] == [cands.ids[i] for i in order]
        assert np.allclose([c.distance for c in got.candidates], d_ref[order], rtol=1e-5)
