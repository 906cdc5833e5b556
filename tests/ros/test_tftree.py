"""The TF tree against an independent computation: scipy's Rotation and Slerp, chains composed by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from deixis.errors import InputError
from deixis.ros.tftree import TFBuffer, TransformError, matrix_from_transform

S = 1_000_000_000  # ns per second
T0 = 1_700_000_000 * S


def _reference(translation: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """child2parent from scipy (which also takes quaternions as x, y, z, w)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    out[:3, 3] = translation
    return out


def _random_transform(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-3, 3, 3), Rotation.random(random_state=rng).as_quat()


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=40)
def test_a_chain_of_static_and_dynamic_links_is_their_product(seed: int) -> None:
    # map -> odom (dynamic) -> base_link (dynamic) -> camera_link (static) -> camera_optical (static),
    # and map -> table (static): a lookup from camera_optical to table crosses the common root.
    rng = np.random.default_rng(seed)
    buf = TFBuffer()
    links = {
        ("map", "odom"): False,
        ("odom", "base_link"): False,
        ("base_link", "camera_link"): True,
        ("camera_link", "camera_optical"): True,
        ("map", "table"): True,
    }
    ref = {}
    for (parent, child), static in links.items():
        t, q = _random_transform(rng)
        ref[child] = _reference(t, q)
        for k in range(3 if not static else 1):  # dynamic: the same transform at three stamps
            assert buf.set_transform(parent, child, T0 + k * S // 10, t, q, static=static)
    camera_in_map = ref["odom"] @ ref["base_link"] @ ref["camera_link"] @ ref["camera_optical"]
    expected = np.linalg.inv(ref["table"]) @ camera_in_map
    got = buf.lookup("table", "camera_optical", T0 + S // 20)
    np.testing.assert_allclose(got, expected, atol=1e-9)
    np.testing.assert_allclose(buf.lookup("camera_optical", "table", T0), np.linalg.inv(expected), atol=1e-9)
    # Frames on one branch: no detour through the root.
    np.testing.assert_allclose(
        buf.lookup("base_link", "camera_optical", T0), ref["camera_link"] @ ref["camera_optical"], atol=1e-9
    )
    np.testing.assert_allclose(buf.lookup("map", "map", T0), np.eye(4))


def test_dynamic_links_interpolate_like_slerp() -> None:
    rng = np.random.default_rng(3)
    buf = TFBuffer()
    stamps = [T0, T0 + S // 10, T0 + 3 * S // 10]
    rots = Rotation.random(3, random_state=rng)
    trans = rng.uniform(-2, 2, (3, 3))
    for stamp, r, t in zip(stamps, rots, trans, strict=True):
        buf.set_transform("odom", "base_link", stamp, t, r.as_quat())
    slerp = Slerp(np.array(stamps, dtype=np.float64) - T0, rots)
    for stamp in (T0, T0 + S // 20, T0 + S // 10, T0 + S // 4, T0 + 3 * S // 10):
        got = buf.lookup("odom", "base_link", stamp)
        k = np.searchsorted(stamps, stamp)
        k = min(max(k, 1), 2)
        ratio = (stamp - stamps[k - 1]) / (stamps[k] - stamps[k - 1])
        t_ref = trans[k - 1] + ratio * (trans[k] - trans[k - 1])
        np.testing.assert_allclose(got[:3, :3], slerp([stamp - T0]).as_matrix()[0], atol=1e-9)
        np.testing.assert_allclose(got[:3, 3], t_ref, atol=1e-12)


def test_no_extrapolation_and_the_latest_common_time() -> None:
    buf = TFBuffer()
    buf.set_transform("map", "odom", T0, (1, 0, 0), (0, 0, 0, 1))
    buf.set_transform("map", "odom", T0 + S, (2, 0, 0), (0, 0, 0, 1))
    buf.set_transform("odom", "base_link", T0 + S // 2, (0, 1, 0), (0, 0, 0, 1))
    buf.set_transform("odom", "base_link", T0 + 2 * S, (0, 3, 0), (0, 0, 0, 1))
    with pytest.raises(TransformError, match="does not extrapolate") as future:
        buf.lookup("map", "base_link", T0 + 3 * S // 2)  # map -> odom ends at T0 + 1 s
    assert future.value.kind == "future"
    with pytest.raises(TransformError) as past:
        buf.lookup("map", "base_link", T0 + S // 4)  # odom -> base_link starts at T0 + 0.5 s
    assert past.value.kind == "past"
    # Without a stamp: the newest time both links have, T0 + 1 s.
    assert buf.latest_common_time("map", "base_link") == T0 + S
    np.testing.assert_allclose(buf.lookup("map", "base_link")[:3, 3], [2.0, 1.0 + 2.0 / 3.0, 0.0])
    # One sample answers only at its own stamp (tf2).
    buf.set_transform("base_link", "arm", T0, (0, 0, 1), (0, 0, 0, 1))
    assert buf.can_transform("base_link", "arm", T0)
    assert not buf.can_transform("base_link", "arm", T0 + 1)


def test_static_transforms_hold_at_any_time_and_the_newest_replaces() -> None:
    buf = TFBuffer(cache_time=1.0)
    buf.set_transform("base_link", "camera_link", 0, (0.1, 0, 1.2), (0, 0, 0, 1), static=True)
    for stamp in (0, T0, T0 + 1000 * S, None):
        np.testing.assert_allclose(buf.lookup("base_link", "camera_link", stamp)[:3, 3], [0.1, 0, 1.2])
    buf.set_transform("base_link", "camera_link", 0, (0.2, 0, 1.2), (0, 0, 0, 1), static=True)
    np.testing.assert_allclose(buf.lookup("base_link", "camera_link", T0)[:3, 3], [0.2, 0, 1.2])
    assert buf.is_static("camera_link") is True and buf.parent("camera_link") == "base_link"


def test_the_cache_drops_old_transforms_and_ignores_repeats() -> None:
    buf = TFBuffer(cache_time=1.0)
    for k in range(30):
        assert buf.set_transform("odom", "base_link", T0 + k * S // 10, (k, 0, 0), (0, 0, 0, 1))
    # Kept: the last second behind the newest (T0 + 2.9 s), so from T0 + 1.9 s on.
    assert buf.can_transform("odom", "base_link", T0 + 19 * S // 10)
    with pytest.raises(TransformError) as err:
        buf.lookup("odom", "base_link", T0 + 18 * S // 10)
    assert err.value.kind == "past"
    assert not buf.set_transform("odom", "base_link", T0, (0, 0, 0), (0, 0, 0, 1))  # older than the cache
    assert not buf.set_transform("odom", "base_link", T0 + 2 * S, (9, 9, 9), (0, 0, 0, 1))  # repeated
    np.testing.assert_allclose(buf.lookup("odom", "base_link", T0 + 2 * S)[:3, 3], [20, 0, 0])
    # Out-of-order arrival within the cache is put in its place.
    assert buf.set_transform("odom", "base_link", T0 + 2 * S + S // 20, (100, 0, 0), (0, 0, 0, 1))
    np.testing.assert_allclose(buf.lookup("odom", "base_link", T0 + 2 * S + S // 20)[:3, 3], [100, 0, 0])


def test_memory_is_bounded() -> None:
    buf = TFBuffer(max_frames=3, max_samples=5)
    for k in range(20):
        buf.set_transform("odom", "base_link", T0 + k, (k, 0, 0), (0, 0, 0, 1))
    assert not buf.can_transform("odom", "base_link", T0 + 14)
    assert buf.can_transform("odom", "base_link", T0 + 15)
    assert buf.set_transform("a", "b", 0, (0, 0, 0), (0, 0, 0, 1), static=True)
    assert buf.set_transform("a", "c", 0, (0, 0, 0), (0, 0, 0, 1), static=True)
    assert not buf.set_transform("a", "d", 0, (0, 0, 0), (0, 0, 0, 1), static=True)
    assert buf.frames() == ("a", "b", "base_link", "c", "odom")


def test_missing_links_say_what_is_missing() -> None:
    buf = TFBuffer()
    buf.set_transform("map", "odom", T0, (0, 0, 0), (0, 0, 0, 1), static=True)
    buf.set_transform("openni_depth_frame", "head_1", T0, (0, 0, 0), (0, 0, 0, 1), static=True)
    with pytest.raises(TransformError, match="'nowhere' does not exist") as unknown:
        buf.lookup("map", "nowhere", T0)
    assert unknown.value.kind == "unknown frame"
    with pytest.raises(TransformError, match="not connected") as apart:
        buf.lookup("map", "head_1", T0)
    assert apart.value.kind == "not connected"
    # A leading slash (ROS 1 names) is the same frame.
    np.testing.assert_allclose(buf.lookup("/map", "odom", T0), np.eye(4))


def test_a_loop_of_parents_is_an_error_not_a_hang() -> None:
    buf = TFBuffer()
    buf.set_transform("a", "b", T0, (0, 0, 0), (0, 0, 0, 1), static=True)
    buf.set_transform("b", "c", T0, (0, 0, 0), (0, 0, 0, 1), static=True)
    buf.set_transform("c", "a", T0, (0, 0, 0), (0, 0, 0, 1), static=True)
    with pytest.raises(TransformError, match="loop") as err:
        buf.lookup("a", "b", T0)
    assert err.value.kind == "loop"


def test_a_new_parent_starts_a_new_history() -> None:
    buf = TFBuffer()
    buf.set_transform("odom", "base_link", T0, (1, 0, 0), (0, 0, 0, 1))
    buf.set_transform("map", "base_link", T0 + S, (2, 0, 0), (0, 0, 0, 1))
    assert buf.parent("base_link") == "map"
    assert not buf.can_transform("odom", "base_link", T0)


def test_bad_transforms_are_refused() -> None:
    buf = TFBuffer()
    for parent, child, t, q in (
        ("", "a", (0, 0, 0), (0, 0, 0, 1)),
        ("a", "a", (0, 0, 0), (0, 0, 0, 1)),
        ("a", "b", (np.nan, 0, 0), (0, 0, 0, 1)),
        ("a", "b", (0, 0, 0), (0, 0, 0, 0)),
        ("a", "b", (0, 0), (0, 0, 0, 1)),
    ):
        with pytest.raises(InputError):
            buf.set_transform(parent, child, T0, t, q)
    with pytest.raises(InputError, match="cache_time"):
        TFBuffer(cache_time=0.0)


def test_matrix_from_transform_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        t, q = _random_transform(rng)
        np.testing.assert_allclose(matrix_from_transform(t, q), _reference(t, q), atol=1e-12)
