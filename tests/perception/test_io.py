"""PLY and PCD clouds: round trips in every encoding, organized clouds, foreign files, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError
from deixis.perception.io import read_cloud, write_cloud

RNG = np.random.default_rng(0)
POINTS = RNG.normal(size=(50, 3)).astype(np.float32)
COLORS = RNG.integers(0, 256, size=(50, 3)).astype(np.uint8)


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
@pytest.mark.parametrize("encoding", ["binary", "ascii"])
@pytest.mark.parametrize("with_color", [False, True])
def test_round_trip(tmp_path: Path, suffix: str, encoding: str, with_color: bool) -> None:
    path = tmp_path / f"c{suffix}"
    write_cloud(path, POINTS, COLORS if with_color else None, encoding=encoding)  # type: ignore[arg-type]
    back = read_cloud(path)
    np.testing.assert_array_equal(back.points.astype(np.float32), POINTS)
    if with_color:
        assert back.colors is not None
        np.testing.assert_array_equal(back.colors, COLORS)
    else:
        assert back.colors is None
    assert back.shape is None


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_organized_with_nan(tmp_path: Path, suffix: str, encoding: str) -> None:
    cloud = RNG.normal(size=(4, 5, 3)).astype(np.float32)
    cloud[1, 2] = np.nan
    path = tmp_path / f"o{suffix}"
    write_cloud(path, cloud, encoding=encoding)  # type: ignore[arg-type]
    back = read_cloud(path)
    assert back.shape == (4, 5)
    np.testing.assert_array_equal(back.organized().astype(np.float32), cloud)


def test_foreign_ply_big_endian_with_faces_and_extra_properties(tmp_path: Path) -> None:
    header = (
        "ply\nformat binary_big_endian 1.0\ncomment made elsewhere\nelement vertex 2\n"
        "property double x\nproperty double y\nproperty double z\nproperty float intensity\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    dtype = np.dtype(
        [("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("i", ">f4"), ("r", "u1"), ("g", "u1"), ("b", "u1")]
    )
    rows = np.array([(1.0, 2.0, 3.0, 0.5, 10, 20, 30), (4.0, 5.0, 6.0, 0.1, 40, 50, 60)], dtype=dtype)
    (tmp_path / "f.ply").write_bytes(header.encode() + rows.tobytes() + b"\x03\x00\x00\x00\x00")
    back = read_cloud(tmp_path / "f.ply")
    np.testing.assert_array_equal(back.points, [[1, 2, 3], [4, 5, 6]])
    assert back.colors is not None
    np.testing.assert_array_equal(back.colors, [[10, 20, 30], [40, 50, 60]])


def test_pcl_ascii_with_packed_rgb(tmp_path: Path) -> None:
    packed = np.array([(255 << 16) | (128 << 8) | 7], dtype=np.uint32).view(np.float32)[0]
    text = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
        f"WIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n0.5 1.5 2.5 {float(packed)!r}\n"
    )
    (tmp_path / "p.pcd").write_text(text)
    back = read_cloud(tmp_path / "p.pcd")
    np.testing.assert_allclose(back.points, [[0.5, 1.5, 2.5]])
    assert back.colors is not None and back.colors.tolist() == [[255, 128, 7]]


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("a.ply", b"nope\n", "not a PLY"),
        ("b.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "no 'y'"),
        ("c.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
                  b"property float y\nproperty float z\nend_header\n\x00\x00", "truncated"),
        ("d.ply", b"ply\nformat ascii 1.0\nelement vertex 1\n", "end_header"),
        ("e.pcd", b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\n"
                  b"POINTS 1\nDATA binary_compressed\n", "binary_compressed"),
        ("f.pcd", b"VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
                  b"DATA ascii\n1 2\n", "no 'z'"),
        ("g.pcd", b"BOGUS 1\n", "unknown PCD header key"),
        ("h.xyz", b"", "unknown cloud format"),
    ],
)  # fmt: skip
def test_bad_files(tmp_path: Path, name: str, content: bytes, match: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(DataFormatError, match=match) as info:
        read_cloud(path)
    assert str(info.value).startswith(str(path))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not found"):
        read_cloud(tmp_path / "missing.ply")


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_extra_fields(tmp_path: Path, suffix: str, encoding: str) -> None:
    ids = np.arange(50) % 3
    weight = np.linspace(0, 1, 50).astype(np.float32)
    path = tmp_path / f"f{suffix}"
    write_cloud(path, POINTS, COLORS, encoding=encoding, fields={"object": ids, "weight": weight})  # type: ignore[arg-type]
    back = read_cloud(path)
    np.testing.assert_array_equal(back.fields["object"], ids)
    assert back.fields["object"].dtype.kind == "i"
    np.testing.assert_array_equal(back.fields["weight"].astype(np.float32), weight)
    assert back.colors is not None


def test_bad_extra_fields(tmp_path: Path) -> None:
    from deixis.errors import InputError

    with pytest.raises(InputError, match="invalid extra field"):
        write_cloud(tmp_path / "a.ply", POINTS, fields={"x": np.zeros(50)})
    with pytest.raises(InputError, match="must have 50"):
        write_cloud(tmp_path / "a.ply", POINTS, fields={"w": np.zeros(3)})
    with pytest.raises(InputError, match="numeric"):
        write_cloud(tmp_path / "a.ply", POINTS, fields={"w": np.array(["a"] * 50)})
