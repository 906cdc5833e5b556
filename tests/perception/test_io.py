"""PLY and PCD clouds: round trips in every encoding, organized clouds, foreign files, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.perception.io import read_cloud, read_object_cloud, write_cloud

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


# -- hostile files (issue 8) --------------------------------------------------------------------------------
def _ply(tmp_path: Path, encoding: str) -> Path:
    path = tmp_path / f"c_{encoding}.ply"
    write_cloud(path, POINTS[:4], COLORS[:4], encoding=encoding, fields={"object": np.arange(4)})  # type: ignore[arg-type]
    return path


def _pcd(tmp_path: Path, encoding: str) -> Path:
    path = tmp_path / f"c_{encoding}.pcd"
    write_cloud(path, POINTS[:4], COLORS[:4], encoding=encoding, fields={"object": np.arange(4)})  # type: ignore[arg-type]
    return path


def _edit_header(path: Path, old: bytes, new: bytes) -> None:
    data = path.read_bytes()
    assert old in data
    path.write_bytes(data.replace(old, new, 1))


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_a_ply_property_given_twice(tmp_path: Path, encoding: str) -> None:
    # Before: binary raised numpy's ValueError, ASCII silently kept the last one.
    path = _ply(tmp_path, encoding)
    _edit_header(path, b"property float y\n", b"property float y\nproperty float y\n")
    with pytest.raises(DataFormatError, match=r"line \d+: property 'y' given twice in element 'vertex'"):
        read_cloud(path)


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_a_pcd_field_given_twice(tmp_path: Path, encoding: str) -> None:
    path = _pcd(tmp_path, encoding)
    _edit_header(path, b"FIELDS x y z", b"FIELDS x y x")
    with pytest.raises(DataFormatError, match="field 'x' given twice"):
        read_cloud(path)


@pytest.mark.parametrize("count", [b"0", b"-1", b"1_0", b"\xef\xbc\x91"])
@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_pcd_count_that_is_not_a_count(tmp_path: Path, encoding: str, count: bytes) -> None:
    path = _pcd(tmp_path, encoding)
    _edit_header(path, b"COUNT 1 1 1", b"COUNT " + count + b" 1 1")
    with pytest.raises(DataFormatError, match="COUNT of field 'x': expected a whole number of at least 1"):
        read_cloud(path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (b"element vertex 4", b"element vertex -1", "element count: expected a whole number"),
        (b"element vertex 4", b"element vertex 99999999", "truncated|expected 99999999 vertices"),
        (b"format", b"format ascii 1.0\nformat", "a second 'format' line"),
    ],
)
def test_ply_counts(tmp_path: Path, old: bytes, new: bytes, match: str) -> None:
    for encoding in ("binary", "ascii"):
        path = _ply(tmp_path, encoding)
        _edit_header(path, old, new)
        with pytest.raises(DataFormatError, match=match):
            read_cloud(path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (b"POINTS 4", b"POINTS -1", "POINTS: expected a whole number"),
        (b"POINTS 4", b"POINTS 5", r"POINTS 5 is not WIDTH x HEIGHT"),
        (b"WIDTH 4", b"WIDTH 4\nWIDTH 4", "WIDTH given twice"),
    ],
)
def test_pcd_header_numbers(tmp_path: Path, old: bytes, new: bytes, match: str) -> None:
    path = _pcd(tmp_path, "binary")
    _edit_header(path, old, new)
    with pytest.raises(DataFormatError, match=match):
        read_cloud(path)


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
@pytest.mark.parametrize("value", ["0_5", "1e400", "nan ", "１"])
def test_ascii_values_are_plain_numbers(tmp_path: Path, suffix: str, value: str) -> None:
    path = tmp_path / f"v{suffix}"
    write_cloud(path, POINTS[:2], encoding="ascii")
    lines = path.read_text().splitlines()
    cells = lines[-1].split()
    cells[0] = value.strip() if value != "nan " else "nan"
    lines[-1] = " ".join(cells)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if value == "nan ":  # NaN points are kept: organized clouds need them
        assert np.isnan(read_cloud(path).points[1, 0])
        return
    with pytest.raises(DataFormatError, match=r"line \d+, 'x': not a number"):
        read_cloud(path)


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_absurd_and_infinite_points(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"far{suffix}"
    write_cloud(path, POINTS[:3], encoding="ascii")
    text = path.read_text().splitlines()
    for bad in ("1e200", "inf"):
        cells = text[-1].split()
        cells[1] = bad
        path.write_text("\n".join([*text[:-1], " ".join(cells)]) + "\n")
        with pytest.raises(DataFormatError, match=r"(point|vertex) 2: y = .* is not a position"):
            read_cloud(path)
    with pytest.raises(InputError, match="not a position"):
        write_cloud(tmp_path / "w.ply", [[0.0, 1e200, 0.0]])


def test_ascii_integer_property_with_a_fraction_or_nan(tmp_path: Path) -> None:
    path = _ply(tmp_path, "ascii")
    lines = path.read_text().splitlines()
    cells = lines[-1].split()
    for bad in ("1.5", "nan", "300"):
        cells[3] = bad  # red, a uchar
        lines[-1] = " ".join(cells)
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(DataFormatError, match=r"vertex 3, 'red': .* is not a whole number in \[0, 255\]"):
            read_cloud(path)


def test_a_signalling_nan_in_a_binary_cloud_is_a_nan_point(tmp_path: Path) -> None:
    # Bit flips can make a signalling NaN; converting it must not raise numpy's "invalid value" warning.
    for maker in (_ply, _pcd):
        path = maker(tmp_path, "binary")
        data = bytearray(path.read_bytes())
        start = (
            data.index(b"end_header\n") + 11 if path.suffix == ".ply" else data.index(b"DATA binary\n") + 12
        )
        data[start : start + 4] = np.array([0x7F800001], dtype="<u4").tobytes()
        path.write_bytes(bytes(data))
        assert np.isnan(read_cloud(path).points[0, 0])


def test_pcl_writes_ascii_rgb_as_an_integer(tmp_path: Path) -> None:
    text = (
        "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\n"
        f"POINTS 2\nDATA ascii\n0 0 1 {(255 << 16) | (128 << 8) | 7}\n0 0 2 0\n"
    )
    (tmp_path / "pcl.pcd").write_text(text)
    back = read_cloud(tmp_path / "pcl.pcd")
    assert back.colors is not None and back.colors.tolist() == [[255, 128, 7], [0, 0, 0]]


def test_an_empty_list_element_before_the_vertices(tmp_path: Path) -> None:
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement face 0\nproperty list uchar int vertex_indices\n"
        b"element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    (tmp_path / "f.ply").write_bytes(header + np.array([1, 2, 3], "<f4").tobytes())
    assert read_cloud(tmp_path / "f.ply").points.tolist() == [[1.0, 2.0, 3.0]]


def test_a_folder_in_place_of_a_cloud(tmp_path: Path) -> None:
    (tmp_path / "c.ply").mkdir()
    with pytest.raises(DataFormatError, match="is a folder"):
        read_cloud(tmp_path / "c.ply")


# -- labelled object clouds (.npz) ---------------------------------------------------------------------------
def _npz(tmp_path: Path, **arrays: object) -> Path:
    path = tmp_path / "objects.npz"
    base = {"points": POINTS[:6].astype(np.float64), "ids": np.array([1, 1, 1, 2, 2, 2])}
    np.savez(path, **{**base, **arrays})  # type: ignore[arg-type]
    return path


def test_object_cloud_known_answer(tmp_path: Path) -> None:
    path = _npz(tmp_path, names=np.array(["cup"]), name_ids=np.array(["2"]))
    cands = read_object_cloud(path)
    assert cands.ids == ("1", "2") and cands.labels == (None, "cup")
    assert np.diff(cands.offsets).tolist() == [3, 3]


def test_nan_object_ids_are_refused_not_an_object(tmp_path: Path) -> None:
    # Before: NaN ids became object -9223372036854775808, which could win the decision.
    path = _npz(tmp_path, ids=np.array([1.0, 1.0, np.nan, 2.0, 2.0, 2.0]))
    with pytest.raises(DataFormatError, match=r"array 'ids': entry 2 is nan, not a whole-number id"):
        read_object_cloud(path)
    path = _npz(tmp_path, ids=np.array([1.0, 1.0, 1.5, 2.0, 2.0, 2.0]))
    with pytest.raises(DataFormatError, match=r"entry 2 is 1\.5"):
        read_object_cloud(path)


@pytest.mark.parametrize("key", ["ids", "names", "name_ids"])
def test_zero_dimensional_arrays(tmp_path: Path, key: str) -> None:
    arrays: dict[str, object] = {"names": np.array(["cup"]), "name_ids": np.array(["1"])}
    arrays[key] = np.array("1")
    path = _npz(tmp_path, **arrays)
    with pytest.raises(DataFormatError, match=rf"array '{key}': expected a 1-d array, got shape \(\)"):
        read_object_cloud(path)


@pytest.mark.parametrize("cut", [0.3, 0.6, 0.95])
def test_a_truncated_npz(tmp_path: Path, cut: float) -> None:
    path = _npz(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(DataFormatError) as err:
        read_object_cloud(path)
    assert str(err.value).startswith(str(path))


def test_a_bit_flipped_compressed_npz(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    np.savez_compressed(path, points=POINTS.astype(np.float64), ids=np.arange(50) % 3)
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0x10  # inside the deflated points: a CRC or zlib error
    path.write_bytes(bytes(data))
    with pytest.raises(DataFormatError, match=r"objects\.npz: "):
        read_object_cloud(path)


def test_an_npz_header_asking_for_terabytes(tmp_path: Path) -> None:
    path = _npz(tmp_path)
    data = path.read_bytes()
    old = b"'shape': (6, 3)"
    assert old in data
    path.write_bytes(data.replace(old, b"'shape': (9999999999999, 3)".ljust(len(old))[: len(old)], 1))
    with pytest.raises(DataFormatError, match=r"objects\.npz"):
        read_object_cloud(path)


def test_pickles_and_complex_points_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "objects.npz"
    np.savez(path, points=np.zeros((2, 3), dtype=complex), ids=np.array([1, 2]))
    with pytest.raises(DataFormatError, match="expected points of shape"):
        read_object_cloud(path)
    np.savez(path, points=np.zeros((2, 3)), ids=np.array([{"a": 1}, 2], dtype=object))
    with pytest.raises(DataFormatError, match="pickles are never loaded"):
        read_object_cloud(path)


def test_mutated_clouds_are_read_or_refused(tmp_path: Path) -> None:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from strategies import mutated, read_or_refuse

    seeds = {p.name: p.read_bytes() for p in (_ply(tmp_path, "ascii"), _ply(tmp_path, "binary"))}
    seeds |= {p.name: p.read_bytes() for p in (_pcd(tmp_path, "ascii"), _pcd(tmp_path, "binary"))}
    seeds["o.npz"] = _npz(tmp_path).read_bytes()

    @settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(name=st.sampled_from(sorted(seeds)), data=st.data())
    def check(name: str, data: st.DataObject) -> None:
        path = tmp_path / "m" / name
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(data.draw(mutated(seeds[name], ("property float x", "COUNT 0 1 1 1 1"))))
        cands = read_or_refuse(read_object_cloud, path)
        if cands is not None:
            assert np.all(np.isfinite(cands.points)) and "-9223372036854775808" not in cands.ids

    check()
