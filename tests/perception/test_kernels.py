"""The perception kernels against plain numpy/scipy references (random scenes, Hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from deixis.perception import kernels
from deixis.perception.cloud import cloud_from_depth_numpy
from deixis.perception.intrinsics import Intrinsics

K = Intrinsics(100.0, 110.0, 15.3, 11.7, 31, 23)
PLANE = np.array([0.0, -1.0, 0.0, 0.0])  # y = 0, up = -y: height = -y
FRAME = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def _scene(seed: int, h: int = 19, w: int = 23) -> np.ndarray:
    """Blocks of object pixels at random heights and depths over a floor, some holes: the joins are
    clear-cut (neighbours are 1 mm or at least 20 cm apart), so no test sits on a tolerance edge."""
    rng = np.random.default_rng(seed)
    cloud = np.zeros((h, w, 3), dtype=np.float32)
    cloud[..., 0] = np.arange(w)[None, :] * 0.001
    cloud[..., 2] = 2.0
    for _ in range(rng.integers(1, 7)):
        i0, j0 = rng.integers(0, h), rng.integers(0, w)
        i1, j1 = i0 + rng.integers(1, 8), j0 + rng.integers(1, 10)
        cloud[i0:i1, j0:j1, 1] = -rng.choice([0.05, 0.5, 1.5, 2.5])
        cloud[i0:i1, j0:j1, 2] = rng.choice([1.0, 1.5, 2.5])
    cloud[rng.random((h, w)) < 0.05] = np.nan
    return cloud


def _reference_components(
    flat: np.ndarray, width: int, low: float, high: float, jump_abs: float, jump_quad: float
) -> tuple[np.ndarray, np.ndarray]:
    """Object mask and component label per pixel (by first pixel, -1 elsewhere), from the explicit
    pixel graph and scipy."""
    p = flat.astype(np.float64)
    hgt = p @ PLANE[:3] + PLANE[3]
    obj = (hgt > low) & (hgt <= high)
    n = flat.shape[0]
    tol = jump_abs + jump_quad * p[:, 2] ** 2
    idx = np.arange(n)
    edges = []
    for step, ok in ((1, idx % width > 0), (width, idx >= width)):
        a = idx[ok]
        b = a - step
        close = np.sum((p[a] - p[b]) ** 2, axis=1) < tol[a] ** 2
        keep = obj[a] & obj[b] & close
        edges.append(np.stack([a[keep], b[keep]]))
    e = np.concatenate(edges, axis=1)
    graph = coo_matrix((np.ones(e.shape[1]), (e[0], e[1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    label = np.where(obj, comp, -1)
    return obj, label


@given(st.integers(0, 2**32 - 1), st.sampled_from([np.inf, 1.0]))
@settings(max_examples=40, deadline=None)
def test_label_runs_match_the_pixel_graph(seed: int, stats_height: float) -> None:
    cloud = _scene(seed)
    h, w, _ = cloud.shape
    flat = cloud.reshape(-1, 3)
    n = h * w
    labels, parent, comp = (np.empty(n, np.int32) for _ in range(3))
    starts, lens, low = (np.empty(n, np.int64) for _ in range(3))
    sums, lo, hi = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    n_runs, n_pix = kernels.label_runs(
        flat, w, PLANE, FRAME, 0.01, 0.02, 2.0, 0.01, 0.005, labels, parent, starts, lens, low, sums, lo, hi,
        stats_height,
    )  # fmt: skip
    counts, counts_low = np.empty(n, np.int64), np.empty(n, np.int64)
    csum, clo, chi = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    bbox = np.empty((n, 4), np.int64)
    k = kernels.merge_runs(
        n_runs, w, parent, comp, starts, lens, low, sums, lo, hi, FRAME, np.zeros(3),
        counts, counts_low, csum, clo, chi, bbox,
    )  # fmt: skip
    obj, ref = _reference_components(flat, w, 0.02, 2.0, 0.01, 0.005)
    assert n_pix == obj.sum()
    # Label codes: run numbers on object pixels, -1 invalid, -2 plane, -3 excluded.
    assert np.all((labels >= 0) == obj)
    p = flat.astype(np.float64)
    hgt = -p[:, 1]
    assert np.all(labels[np.isnan(p[:, 2])] == -1)
    assert np.all(labels[np.abs(hgt) <= 0.01] == -2)
    # The same partition of the object pixels, components numbered by their first pixel.
    pix_comp = np.full(n, -1)
    for r in range(n_runs):
        pix_comp[starts[r] : starts[r] + lens[r]] = comp[r]
    assert k == len(np.unique(ref[obj]))
    first = {c: i for i, c in reversed(list(enumerate(ref))) if c >= 0}
    order = sorted(first, key=first.__getitem__)
    expected = np.full(n, -1)
    for number, c in enumerate(order):
        expected[ref == c] = number
    np.testing.assert_array_equal(pix_comp, expected)
    # Statistics against numpy, component by component.
    rows, cols = np.divmod(np.arange(n), w)
    q = p @ FRAME.T
    for c in range(k):
        m = expected == c
        ml = m & (hgt <= stats_height)
        assert counts[c] == m.sum() and counts_low[c] == ml.sum()
        np.testing.assert_allclose(csum[c], p[ml].sum(axis=0), rtol=1e-12, atol=1e-12)
        assert chi[c, 2] == hgt[m].max()
        if ml.any():
            np.testing.assert_allclose(clo[c], [q[ml, 0].min(), q[ml, 1].min(), hgt[ml].min()], atol=1e-12)
            np.testing.assert_allclose(chi[c, :2], [q[ml, 0].max(), q[ml, 1].max()], atol=1e-12)
        assert tuple(bbox[c]) == (cols[m].min(), rows[m].min(), cols[m].max(), rows[m].max())


def _reference_select(
    counts: np.ndarray, sums: np.ndarray, lo: np.ndarray, hi: np.ndarray, bbox: np.ndarray, merge: bool
) -> tuple[list[list[int]], list[tuple[int, int]], int]:
    """The object rules spelled out with sets: (members of each object, left to right), rejected
    (component, shape bits or -1 for merged groups), silently dropped count."""
    min_points, max_extent, max_height, max_bottom, min_top = 10, 1.0, 1.0, 0.06, 0.03

    def bits(lo_: np.ndarray, hi_: np.ndarray) -> int:
        ext = hi_ - lo_
        wide = int(max(ext[0], ext[1]) > max_extent)
        return wide + 2 * int(hi_[2] > max_height) + 4 * int(lo_[2] > max_bottom)

    k = len(counts)
    shape = [bits(lo[c], hi[c]) for c in range(k)]
    rejected = [(c, shape[c]) for c in range(k) if counts[c] >= min_points and shape[c]]
    need = max(1, min_points // 2) if merge else min_points
    cand = [c for c in range(k) if shape[c] == 0 and counts[c] >= need]
    groups = [{c} for c in cand]
    if merge:
        changed = True
        while changed:
            changed = False
            for a in range(len(groups)):
                for b in range(a + 1, len(groups)):
                    if any(
                        min(hi[x, 0], hi[y, 0]) - max(lo[x, 0], lo[y, 0]) > 0
                        and min(hi[x, 1], hi[y, 1]) - max(lo[x, 1], lo[y, 1]) > 0
                        for x in groups[a]
                        for y in groups[b]
                    ):
                        groups[a] |= groups.pop(b)
                        changed = True
                        break
                if changed:
                    break
    members = sorted((sorted(g) for g in groups), key=lambda g: g[0])
    objects = []
    small = sum(int(counts[c] < min_points) for c in range(k))
    for g in members:
        n = counts[g].sum()
        glo, ghi = lo[g].min(axis=0), hi[g].max(axis=0)
        if n < min_points:
            continue
        small += int(not ghi[2] >= min_top)
        if bits(glo, ghi):
            rejected.append((g[0], -1))
        elif ghi[2] >= min_top:
            objects.append((sums[g].sum(axis=0)[0] / n, g))
    objects.sort(key=lambda t: t[0])
    return [g for _, g in objects], rejected, small


@given(st.integers(0, 2**32 - 1), st.booleans())
@settings(max_examples=60, deadline=None)
def test_select_objects_matches_the_rules(seed: int, merge: bool) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 25))
    counts = rng.integers(1, 40, k).astype(np.int64)
    sums = rng.normal(size=(k, 3)) * counts[:, None]
    lo = np.stack([rng.uniform(-1, 1, k), rng.uniform(-1, 1, k), rng.uniform(0.01, 0.1, k)], axis=1)
    size = rng.choice([0.05, 0.2, 1.5], size=(k, 2))
    hi = np.stack([lo[:, 0] + size[:, 0], lo[:, 1] + size[:, 1], lo[:, 2] + rng.uniform(0, 1.2, k)], axis=1)
    bbox = rng.integers(0, 50, (k, 4)).astype(np.int64)
    flags, object_of, o_counts, o_sums, o_lo, o_hi, o_box, too_large, n_small = kernels.select_objects(
        counts, sums, lo, hi, bbox, 10, 5, 1.0, 1.0, 0.06, 0.03, merge
    )
    objects, rejected, small = _reference_select(counts, sums, lo, hi, bbox, merge)
    assert n_small == small
    got_rejected = [(int(c), int(flags[c])) for c in np.flatnonzero((flags != 0) & (counts >= 10))]
    got_rejected += [(int(c), -1) for c in too_large]
    assert got_rejected == rejected
    assert len(o_counts) == len(objects)
    for o, g in enumerate(objects):
        assert np.flatnonzero(object_of == o).tolist() == g
        assert o_counts[o] == counts[g].sum()
        np.testing.assert_array_equal(o_sums[o], sums[g].sum(axis=0))
        np.testing.assert_array_equal(o_lo[o], lo[g].min(axis=0))
        np.testing.assert_array_equal(o_hi[o], hi[g].max(axis=0))
        np.testing.assert_array_equal(o_box[o], [*bbox[g, :2].min(axis=0), *bbox[g, 2:].max(axis=0)])
    assigned = [c for g in objects for c in g]
    assert np.all(object_of[np.isin(np.arange(k), assigned, invert=True)] == -1)


@given(st.integers(0, 2**32 - 1), st.sampled_from([np.uint16, np.float32]))
@settings(max_examples=25, deadline=None)
def test_cloud_and_moments_in_one_sweep(seed: int, dtype: type) -> None:
    rng = np.random.default_rng(seed)
    d = rng.integers(300, 5000, size=(K.height, K.width)).astype(np.uint16)
    d[rng.random(d.shape) < 0.1] = 0
    scale = 0.001
    if dtype is np.float32:
        d, scale = (d / 1000).astype(np.float32), 1.0
    plane = np.array([0.0, -0.6, -0.8, 2.0])
    ref = -plane[3] * plane[:3]
    out = np.empty((K.height * K.width, 3), np.float32)
    out2 = np.empty_like(out)
    moments = np.zeros(11)
    n_in = kernels.depth_to_cloud_moments(
        d, scale, K.fx, K.fy, K.cx, K.cy, 0.1, 10.0, plane, 0.3, ref, out, moments
    )
    n_valid = kernels.depth_to_cloud(d, scale, K.fx, K.fy, K.cx, K.cy, 0.1, 10.0, out2)
    np.testing.assert_array_equal(out, out2)  # the same cloud, bit for bit
    z = d.astype(np.float64) * scale
    np.testing.assert_allclose(out.reshape(d.shape + (3,)), cloud_from_depth_numpy(d, K), rtol=1e-6)
    assert moments[10] == n_valid == np.count_nonzero((z >= 0.1) & (z <= 10.0))
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    p = np.stack([z * (u - K.cx) / K.fx, z * (v - K.cy) / K.fy, z], axis=-1).reshape(-1, 3)
    p = p[((z >= 0.1) & (z <= 10.0)).ravel()]
    inl = p[np.abs(p @ plane[:3] + plane[3]) <= 0.3] - ref
    assert n_in == moments[0] == len(inl)
    second = [inl[:, a] * inl[:, b] for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
    np.testing.assert_allclose(moments[1:4], inl.sum(axis=0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(moments[4:10], [s.sum() for s in second], rtol=1e-9, atol=1e-9)


@given(st.integers(0, 2**32 - 1), st.sampled_from([np.uint16, np.float32, np.float64]))
@settings(max_examples=25, deadline=None)
def test_pixel_samples_are_the_cloud_values(seed: int, dtype: type) -> None:
    from deixis.perception.cloud import cloud_from_depth, points_at_pixels

    rng = np.random.default_rng(seed)
    d = rng.integers(0, 5000, size=(K.height, K.width)).astype(np.uint16)
    d[rng.random(d.shape) < 0.3] = 0
    scale = 0.001
    if dtype is not np.uint16:
        d, scale = (d / 1000).astype(dtype), 1.0
    cloud = cloud_from_depth(d, K).reshape(-1, 3)
    pixels = rng.integers(0, d.size, 200)
    pts, ok = points_at_pixels(d, pixels, K, scale)
    want = cloud[pixels]
    assert np.array_equal(ok, np.isfinite(want[:, 2]))
    assert np.array_equal(pts[ok], want[ok].astype(np.float64))  # bit for bit
    out = np.empty((50, 3))
    got = kernels.sample_pixels(d, pixels, scale, K.fx, K.fy, K.cx, K.cy, 0.1, 10.0, out)
    assert got == min(50, int(ok.sum()))
    assert np.array_equal(out[:got], pts[ok][:got])


@given(st.integers(0, 2**32 - 1), st.sampled_from([np.uint16, np.float32]))
@settings(max_examples=25, deadline=None)
def test_the_band_sweep_and_the_refit_over_its_blocks(seed: int, dtype: type) -> None:
    from deixis.perception.planes import _BAND_OFFSET, _BAND_SLOPE, _reach

    k = Intrinsics(120.0, 125.0, 70.2, 20.4, 150, 41)  # rows of 64 + 64 + 22 pixels
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    floor = 1.2 / ((v - k.cy) / k.fy * 0.8 + 0.6)  # on the hypothesis below
    on_floor = (v > rng.integers(0, k.height)) & (u < rng.integers(0, k.width))
    d = np.round(np.where(on_floor, floor, rng.uniform(0.6, 0.9, floor.shape)) * 1000)  # and a box in front
    d[rng.random(d.shape) < 0.1] = 0
    d = d.astype(np.uint16)
    scale = 0.001
    if dtype is np.float32:
        d, scale = (d / 1000).astype(np.float32), 1.0
    p0 = np.array([0.0, -0.8, -0.6, 1.2])  # the hypothesis
    ref = -p0[3] * p0[:3]
    threshold = 0.02
    band = np.array([threshold + _BAND_OFFSET, _BAND_SLOPE])
    out, out2 = np.empty((d.size, 3), np.float32), np.empty((d.size, 3), np.float32)
    m, m2 = np.zeros(11), np.zeros(11)
    near = np.empty((k.height, 3), dtype=np.bool_)
    args = (d, scale, k.fx, k.fy, k.cx, k.cy, 0.1, 10.0, p0, threshold, ref)
    n = kernels.depth_to_cloud_moments_band(*args, out, m, band, near)
    assert n == kernels.depth_to_cloud_moments(*args, out2, m2)
    assert np.array_equal(out, out2, equal_nan=True) and np.array_equal(m, m2)  # the same sweep, bit for bit
    z = d.astype(np.float64) * scale
    with np.errstate(invalid="ignore"):
        p = np.stack([z * (u - k.cx) / k.fx, z * (v - k.cy) / k.fy, z], axis=-1)
        p[~((z >= 0.1) & (z <= 10.0))] = np.nan
        dist = np.abs(p @ p0[:3] + p0[3])
        close = dist <= band[0] + band[1] * z
    margin = np.abs(dist - (band[0] + band[1] * z)) > 1e-9  # not on the band's edge, to rounding
    want = [[close[i, a : a + 64].any() for a in (0, 64, 128)] for i in range(k.height)]
    edge = [[not margin[i, a : a + 64].all() for a in (0, 64, 128)] for i in range(k.height)]
    assert np.array_equal(near | np.array(edge), np.array(want) | np.array(edge))
    # A refit plane that moved less than the band allows finds all its inliers in the marked blocks.
    reach = _reach(k, d.shape)
    turn = rng.normal(size=3)
    turn *= 0.9 * _BAND_SLOPE / reach / np.linalg.norm(turn)
    normal = (p0[:3] + turn) / np.linalg.norm(p0[:3] + turn)
    p1 = np.array([*normal, p0[3] + rng.uniform(-0.9, 0.9) * _BAND_OFFSET])
    if np.linalg.norm(p1[:3] - p0[:3]) * reach > 0.99 * _BAND_SLOPE:
        return
    r1 = -p1[3] * p1[:3]
    full, part = np.zeros(11), m.copy()
    n_full = kernels.plane_moments(out, p1, threshold, r1, full)
    assert kernels.plane_moments_blocks(out, k.width, p1, threshold, r1, part, near) == n_full
    np.testing.assert_allclose(part[:10], full[:10], rtol=1e-12, atol=1e-12)
    assert part[10] == m[10]  # left as it was
    # Only the marked blocks count.
    keep = np.repeat(near, 64, axis=1)[:, : k.width].reshape(-1)
    flat = out.astype(np.float64)
    with np.errstate(invalid="ignore"):
        inl = keep & (np.abs(flat @ p0[:3] + p0[3]) <= 0.5)
    wide = np.zeros(11)
    assert kernels.plane_moments_blocks(out, k.width, p0, 0.5, ref, wide, near) == np.count_nonzero(inl)
    np.testing.assert_allclose(wide[1:4], (flat[inl] - ref).sum(axis=0), rtol=1e-9, atol=1e-9)
