"""Scenes: grouped storage, candidates for the resolver, scene.npz files, frames, overlays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.geometry.planes import Plane
from deixis.perception.intrinsics import Intrinsics
from deixis.perception.objects import RejectedSegment, Scene
from deixis.perception.overlay import draw_overlay
from deixis.resolve import Candidates

K = Intrinsics(50.0, 50.0, 9.5, 7.5, 20, 16)
PLANE = Plane([0.0, -1.0, 0.0], 0.5)  # a floor 0.5 m below the camera


def _scene() -> Scene:
    rng = np.random.default_rng(0)
    a = rng.normal([0.0, 0.4, 2.0], 0.01, size=(6, 3))
    b = rng.normal([0.3, 0.45, 2.0], 0.01, size=(4, 3))
    pixels = np.r_[np.arange(6) + 20, np.arange(4) + 100]
    rejected = (RejectedSegment(5000, (0.0, -0.5, 3.0), (2.0, 1.0, 1.2), 1.3, (0, 0, 19, 10), "too large"),)
    return Scene.from_groups(
        np.concatenate([a, b]), [0, 6, 10], plane=PLANE, pixels=pixels, image_shape=(16, 20), intrinsics=K,
        labels=["cup", None], rejected=rejected, meta={"n_valid": 300},
    )  # fmt: skip


def test_objects_are_views_with_statistics() -> None:
    scene = _scene()
    assert scene.ids == ("obj0", "obj1") and len(scene) == 2
    a = scene.object("obj0")
    assert a.n_points == 6 and a.label == "cup"
    np.testing.assert_allclose(a.centroid, scene.points[:6].mean(axis=0), rtol=1e-6)
    # Height above the floor y = 0.5 (up is -y): 0.5 - y.
    assert a.height == pytest.approx(float(np.max(0.5 - scene.points[:6, 1])), abs=1e-6)
    assert a.bbox == (0, 1, 5, 1)
    assert scene.object(1).bbox == (0, 5, 3, 5)
    with pytest.raises(InputError, match="no object 'x'"):
        scene.object("x")
    with pytest.raises(ValueError, match="read-only"):
        scene.points[0, 0] = 1.0


def test_to_candidates() -> None:
    cands = _scene().to_candidates()
    assert isinstance(cands, Candidates)
    assert cands.ids == ("obj0", "obj1") and cands.labels == ("cup", None)
    np.testing.assert_array_equal(cands.offsets, [0, 6, 10])
    empty = Scene.from_groups(np.zeros((0, 3)), [0])
    with pytest.raises(InputError, match="no objects"):
        empty.to_candidates()


def test_save_load_round_trip(tmp_path: Path) -> None:
    scene = _scene()
    path = tmp_path / "sub" / "scene.npz"
    scene.save(path)
    back = Scene.load(path)
    np.testing.assert_array_equal(back.points, scene.points)
    np.testing.assert_array_equal(back.offsets, scene.offsets)
    assert back.plane is not None and scene.plane is not None
    np.testing.assert_array_equal(back.plane.normal, scene.plane.normal)
    assert back.plane.offset == scene.plane.offset
    assert back.intrinsics == K and back.image_shape == (16, 20)
    assert back.ids == scene.ids and [o.label for o in back.objects] == ["cup", None]
    assert back.rejected == scene.rejected
    assert back.meta == {"n_valid": "300"}
    for o, p in zip(back.objects, scene.objects, strict=True):
        np.testing.assert_allclose(o.extent, p.extent)
        assert o.bbox == p.bbox
    assert back.to_dict()["n_objects"] == 2
    assert not list(path.parent.glob(".*tmp"))


def test_load_bad_files(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not found"):
        Scene.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(DataFormatError, match="not a readable npz"):
        Scene.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(DataFormatError, match="not a deixis scene"):
        Scene.load(tmp_path / "other.npz")


def test_transformed_to_world() -> None:
    scene = _scene()
    rot = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera optical frame -> z-up world
    t = np.array([0.0, 0.0, 0.5])
    world = scene.transformed(rot, t)
    assert world.frame == "world" and world.plane is not None
    np.testing.assert_allclose(world.plane.normal, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(
        world.plane.signed_distance(world.points), PLANE.signed_distance(scene.points), atol=1e-6
    )
    np.testing.assert_allclose(world.objects[1].centroid, rot @ scene.objects[1].centroid + t)


def test_label_image_and_overlay() -> None:
    scene = _scene()
    img = scene.label_image()
    assert img.shape == (16, 20) and np.count_nonzero(img == 0) == 6 and np.count_nonzero(img == 1) == 4
    base = np.full((16, 20, 3), 100, np.uint8)
    cloud = np.full((16, 20, 3), np.nan, np.float32)
    cloud[15] = [0.0, 0.5, 2.0]  # on the floor
    out = draw_overlay(base, scene, cloud=cloud)
    assert out.shape == base.shape and out.dtype == np.uint8
    assert not np.array_equal(out[15, 10], base[15, 10])  # tinted plane
    with pytest.raises(InputError):
        draw_overlay(np.zeros((4, 4, 3), np.uint8), scene)
    unorganized = Scene.from_groups(scene.points, scene.offsets, plane=PLANE)
    with pytest.raises(InputError, match="unorganized"):
        unorganized.label_image()


def test_invalid_groups() -> None:
    with pytest.raises(InputError, match="offsets"):
        Scene.from_groups(np.zeros((3, 3)), [0, 2])
    with pytest.raises(InputError, match="offsets"):
        Scene.from_groups(np.zeros((3, 3)), [0, 0, 3])
    with pytest.raises(InputError, match="finite"):
        Scene.from_groups(np.full((3, 3), np.nan), [0, 3])


def test_saved_scene_feeds_the_resolver_reader(tmp_path: Path) -> None:
    from deixis.perception.io import read_object_cloud

    scene = _scene()
    scene.save(tmp_path / "scene.npz")
    cands = read_object_cloud(tmp_path / "scene.npz")
    assert set(cands.ids) == {"obj0", "obj1"}
    assert dict(zip(cands.ids, cands.labels, strict=True))["obj0"] == "cup"
    scene.write_cloud(tmp_path / "scene.ply")
    from_ply = read_object_cloud(tmp_path / "scene.ply")
    assert len(from_ply) == 2 and sorted(np.diff(from_ply.offsets).tolist()) == [4, 6]
