"""Point cloud files: PLY (ASCII, binary little- and big-endian) and PCD (ASCII, binary).

Both formats are read into a :class:`CloudFile`: points ``(n_points, 3)``, optional RGB colours
``(n_points, 3)`` uint8, every other scalar property in ``fields`` (e.g. a per-point ``object`` id,
``intensity``), and, for organized clouds, the grid ``shape`` ``(height, width)`` so that
:meth:`CloudFile.organized` gives back ``(height, width, 3)``. NaN points are kept (organized clouds
need them). The writers take extra per-point ``fields`` too (numbers; written as float or int).

PCD organisation is its ``WIDTH``/``HEIGHT`` header. PLY has no such notion; deixis writes a
``comment organized <width> <height>`` line and reads it back (other readers ignore comments).
PCD ``binary_compressed`` (LZF) is not supported and is reported as such.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError

__all__ = ["CloudFile", "read_cloud", "read_pcd", "read_ply", "write_cloud", "write_pcd", "write_ply"]

Encoding = Literal["binary", "ascii"]


@dataclass(frozen=True)
class CloudFile:
    """A cloud as stored in a file. ``shape`` is ``(height, width)`` for organized clouds, else None."""

    points: NDArray[np.float64]
    colors: NDArray[np.uint8] | None = None
    shape: tuple[int, int] | None = None
    fields: dict[str, NDArray[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"expected points of shape (n_points, 3), got {pts.shape}")
        object.__setattr__(self, "points", pts)
        if self.colors is not None:
            col = np.asarray(self.colors)
            if col.shape != pts.shape:
                raise InputError(f"expected colours of shape {pts.shape}, got {col.shape}")
            object.__setattr__(self, "colors", col.astype(np.uint8))
        if self.shape is not None and self.shape[0] * self.shape[1] != pts.shape[0]:
            raise InputError(f"organized shape {self.shape} does not hold {pts.shape[0]} points")
        for name, values in self.fields.items():
            if np.shape(values) != (pts.shape[0],):
                raise InputError(
                    f"field {name!r} must have one value per point, got shape {np.shape(values)}"
                )

    def organized(self) -> NDArray[np.float64]:
        """The points as ``(height, width, 3)``; raises :class:`InputError` for unorganized clouds."""
        if self.shape is None:
            raise InputError("this cloud is not organized (no width x height grid)")
        return self.points.reshape(*self.shape, 3)


def _flatten(
    points: ArrayLike, colors: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.uint8] | None, tuple[int, int] | None]:
    pts = np.asarray(points, dtype=np.float64)
    shape: tuple[int, int] | None = None
    if pts.ndim == 3 and pts.shape[2] == 3:
        shape = (pts.shape[0], pts.shape[1])
        pts = pts.reshape(-1, 3)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"expected points of shape (n_points, 3) or (height, width, 3), got {pts.shape}")
    col = None
    if colors is not None:
        c = np.asarray(colors)
        if c.ndim == 3:
            c = c.reshape(-1, c.shape[-1])
        if c.shape != pts.shape:
            raise InputError(f"expected one RGB colour per point, shape {pts.shape}, got {c.shape}")
        col = np.clip(c, 0, 255).astype(np.uint8)
    return pts, col, shape


def _check_fields(fields: Mapping[str, ArrayLike] | None, n: int) -> dict[str, NDArray[Any]]:
    out: dict[str, NDArray[Any]] = {}
    for name, values in (fields or {}).items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or name in (
            "x",
            "y",
            "z",
            "rgb",
            "red",
            "green",
            "blue",
        ):
            raise InputError(f"invalid extra field name {name!r}")
        arr = np.asarray(values).reshape(-1)
        if arr.shape != (n,):
            raise InputError(f"field {name!r} must have {n} values, got {arr.shape[0]}")
        if arr.dtype.kind in "biu":
            arr = arr.astype(np.int32)
        elif arr.dtype.kind == "f":
            arr = arr.astype(np.float32)
        else:
            raise InputError(f"field {name!r} must be numeric, got dtype {arr.dtype}")
        out[name] = arr
    return out


def atomic_write_bytes(path: str | os.PathLike[str], chunks: list[bytes]) -> None:
    """Write ``chunks`` to ``path`` through a temporary file in the same directory and a rename.

    The file gets the usual ``0o666 & ~umask`` permissions (``mkstemp`` alone would leave 0600).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            for chunk in chunks:
                fh.write(chunk)
        mask = os.umask(0)
        os.umask(mask)
        Path(tmp).chmod(0o666 & ~mask)
        Path(tmp).replace(target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _open(path: str | os.PathLike[str]) -> BinaryIO:
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: cloud file not found")
    try:
        return p.open("rb")
    except OSError as err:
        raise DataFormatError(f"{p}: cannot open: {err}") from err


# -- PLY -------------------------------------------------------------------------------------------

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def read_ply(path: str | os.PathLike[str]) -> CloudFile:
    """Read the ``vertex`` element of a PLY file (ascii, binary_little_endian or binary_big_endian)."""
    with _open(path) as fh:
        if fh.readline().strip() != b"ply":
            raise DataFormatError(f"{path}: not a PLY file (first line is not 'ply')")
        fmt = None
        elements: list[tuple[str, int, list[tuple[str, str]]]] = []
        shape: tuple[int, int] | None = None
        line_no = 1
        while True:
            raw = fh.readline()
            line_no += 1
            if not raw:
                raise DataFormatError(f"{path}: header has no 'end_header' line")
            words = raw.decode("ascii", errors="replace").split()
            if not words:
                continue
            key = words[0]
            if key == "end_header":
                break
            if key == "format":
                if len(words) < 2 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                    raise DataFormatError(
                        f"{path}: line {line_no}: unknown PLY format {' '.join(words[1:])!r}"
                    )
                fmt = words[1]
            elif key == "comment":
                if len(words) == 4 and words[1] == "organized":
                    try:
                        shape = (int(words[3]), int(words[2]))
                    except ValueError:
                        shape = None
            elif key == "element":
                try:
                    elements.append((words[1], int(words[2]), []))
                except (IndexError, ValueError):
                    raise DataFormatError(f"{path}: line {line_no}: malformed element line") from None
            elif key == "property":
                if not elements:
                    raise DataFormatError(f"{path}: line {line_no}: property before any element")
                if len(words) >= 2 and words[1] == "list":
                    elements[-1][2].append(("list", " ".join(words[2:])))
                elif len(words) == 3 and words[1] in _PLY_TYPES:
                    elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
                else:
                    raise DataFormatError(f"{path}: line {line_no}: unknown property {' '.join(words[1:])!r}")
        if fmt is None:
            raise DataFormatError(f"{path}: PLY header has no 'format' line")
        body = fh.read()
    for name, count, props in elements:
        if name == "vertex":
            break
        if count and fmt != "ascii":
            if any(p[0] == "list" for p in props):
                raise DataFormatError(f"{path}: a list-valued element {name!r} precedes 'vertex'")
            body = body[count * sum(np.dtype(t).itemsize for _, t in props) :]
    else:
        raise DataFormatError(f"{path}: no 'vertex' element")
    if any(p[0] == "list" for p in props):
        raise DataFormatError(f"{path}: list properties in the vertex element are not supported")
    names = [p[0] for p in props]
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise DataFormatError(f"{path}: vertex element has no {axis!r} property")
    if fmt == "ascii":
        lines = body.decode("ascii", errors="replace").splitlines()
        skip = sum(c for n, c, _ in elements[: elements.index((name, count, props))])
        rows = [ln for ln in lines[skip:] if ln.strip()][:count]
        if len(rows) < count:
            raise DataFormatError(f"{path}: expected {count} vertices, found {len(rows)}")
        try:
            table = np.array([r.split()[: len(names)] for r in rows], dtype=np.float64)
        except ValueError as err:
            raise DataFormatError(f"{path}: malformed vertex row: {err}") from err
        if table.shape != (count, len(names)):
            raise DataFormatError(f"{path}: every vertex row must have {len(names)} values")
        cols = {n: table[:, i] for i, n in enumerate(names)}
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(n, order + t) for n, t in props])
        if len(body) < count * dtype.itemsize:
            raise DataFormatError(f"{path}: truncated: expected {count} vertices of {dtype.itemsize} bytes")
        arr = np.frombuffer(body, dtype=dtype, count=count)
        cols = {n: arr[n].astype(np.float64) for n in names}
    points = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
    colors = None
    used = {"x", "y", "z"}
    for r, g, b in (("red", "green", "blue"), ("r", "g", "b")):
        if r in cols and g in cols and b in cols:
            colors = np.stack([cols[r], cols[g], cols[b]], axis=1).clip(0, 255).astype(np.uint8)
            used |= {r, g, b}
            break
    kinds = dict(props)
    extra = {
        n: (v.astype(np.int64) if np.dtype(kinds[n]).kind in "iu" else v)
        for n, v in cols.items()
        if n not in used
    }
    if shape is not None and shape[0] * shape[1] != count:
        shape = None
    return CloudFile(points, colors, shape, extra)


def write_ply(
    path: str | os.PathLike[str],
    points: ArrayLike,
    colors: ArrayLike | None = None,
    *,
    encoding: Encoding = "binary",
    fields: Mapping[str, ArrayLike] | None = None,
) -> None:
    """Write points ``(n_points, 3)`` or ``(height, width, 3)`` (float32), optional RGB colours and
    extra per-point numeric ``fields`` (int32 or float32). ``encoding="binary"`` writes
    ``binary_little_endian``.
    """
    pts, col, shape = _flatten(points, colors)
    extra = _check_fields(fields, pts.shape[0])
    fmt = "binary_little_endian" if encoding == "binary" else "ascii"
    if encoding not in ("binary", "ascii"):
        raise InputError(f"unknown encoding {encoding!r}; expected 'binary' or 'ascii'")
    header = ["ply", f"format {fmt} 1.0", "comment written by deixis"]
    if shape is not None:
        header.append(f"comment organized {shape[1]} {shape[0]}")
    header += [f"element vertex {pts.shape[0]}", "property float x", "property float y", "property float z"]
    dtypes: list[tuple[str, str]] = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if col is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        dtypes += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    for name, values in extra.items():
        header.append(f"property {'int' if values.dtype.kind == 'i' else 'float'} {name}")
        dtypes.append((name, "<i4" if values.dtype.kind == "i" else "<f4"))
    header.append("end_header")
    head = ("\n".join(header) + "\n").encode("ascii")
    if encoding == "binary":
        arr = np.empty(pts.shape[0], dtype=dtypes)
        arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        if col is not None:
            arr["red"], arr["green"], arr["blue"] = col[:, 0], col[:, 1], col[:, 2]
        for name, values in extra.items():
            arr[name] = values
        atomic_write_bytes(path, [head, arr.tobytes()])
        return
    atomic_write_bytes(path, [head, _ascii_rows(pts.astype(np.float32), col, extra)])


def _ascii_rows(
    pts: NDArray[np.float32], col: NDArray[np.uint8] | None, extra: dict[str, NDArray[Any]]
) -> bytes:
    text = [" ".join(f"{v:.9g}" for v in p) for p in pts.tolist()]
    if col is not None:
        text = [f"{t} {c[0]} {c[1]} {c[2]}" for t, c in zip(text, col.tolist(), strict=True)]
    for values in extra.values():
        fmt = "{}" if values.dtype.kind == "i" else "{:.9g}"
        text = [f"{t} {fmt.format(v)}" for t, v in zip(text, values.tolist(), strict=True)]
    return ("\n".join(text) + ("\n" if text else "")).encode("ascii")


# -- PCD -------------------------------------------------------------------------------------------

_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")


def _pcd_dtype(size: int, kind: str, path: str | os.PathLike[str]) -> str:
    table = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4",
             ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("U", 8): "<u8", ("I", 8): "<i8"}  # fmt: skip
    if (kind, size) not in table:
        raise DataFormatError(f"{path}: unsupported PCD field type {kind}{size}")
    return table[(kind, size)]


def read_pcd(path: str | os.PathLike[str]) -> CloudFile:
    """Read a PCD file (``DATA ascii`` or ``binary``) with ``x y z`` and optional ``rgb``/``rgba``."""
    with _open(path) as fh:
        header: dict[str, list[str]] = {}
        line_no = 0
        while True:
            raw = fh.readline()
            line_no += 1
            if not raw:
                raise DataFormatError(f"{path}: PCD header has no DATA line")
            text = raw.decode("ascii", errors="replace").strip()
            if not text or text.startswith("#"):
                continue
            words = text.split()
            if words[0] not in _PCD_KEYS:
                raise DataFormatError(f"{path}: line {line_no}: unknown PCD header key {words[0]!r}")
            header[words[0]] = words[1:]
            if words[0] == "DATA":
                break
        body = fh.read()
    try:
        names = header["FIELDS"]
        sizes = [int(s) for s in header.get("SIZE", [])]
        types = header.get("TYPE", [])
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(names))]
        width = int(header["WIDTH"][0])
        height = int(header.get("HEIGHT", ["1"])[0])
        n = int(header.get("POINTS", [str(width * height)])[0])
    except (KeyError, IndexError, ValueError) as err:
        raise DataFormatError(f"{path}: malformed PCD header ({err})") from err
    if not (len(sizes) == len(types) == len(counts) == len(names)):
        raise DataFormatError(f"{path}: FIELDS, SIZE, TYPE and COUNT must have the same length")
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise DataFormatError(f"{path}: PCD has no {axis!r} field")
    data_kind = header["DATA"][0] if header["DATA"] else ""
    columns: list[tuple[str, str, int]] = [
        (f, _pcd_dtype(s, t, path), c) for f, s, t, c in zip(names, sizes, types, counts, strict=True)
    ]
    if data_kind == "binary":
        dtype = np.dtype([(f if f != "_" else f"_pad{i}", t, (c,)) for i, (f, t, c) in enumerate(columns)])
        if len(body) < n * dtype.itemsize:
            raise DataFormatError(f"{path}: truncated: expected {n} points of {dtype.itemsize} bytes")
        arr = np.frombuffer(body, dtype=dtype, count=n)

        def col(name: str) -> NDArray[np.generic]:
            return np.asarray(arr[name][:, 0])

    elif data_kind == "ascii":
        rows = [ln for ln in body.decode("ascii", errors="replace").splitlines() if ln.strip()]
        if len(rows) < n:
            raise DataFormatError(f"{path}: expected {n} points, found {len(rows)} rows")
        width_total = sum(counts)
        try:
            table = np.array([r.split()[:width_total] for r in rows[:n]], dtype=np.float64)
        except ValueError as err:
            raise DataFormatError(f"{path}: malformed PCD data row: {err}") from err
        if n and table.shape != (n, width_total):
            raise DataFormatError(f"{path}: every data row must have {width_total} values")
        starts = np.concatenate([[0], np.cumsum(counts)])

        def col(name: str) -> NDArray[np.generic]:
            i = names.index(name)
            values = table[:, starts[i]] if n else np.zeros(0)
            if columns[i][1].lstrip("<")[0] in "ui" and name in ("rgb", "rgba"):
                return values.astype(np.uint32)
            return values

    elif data_kind == "binary_compressed":
        raise DataFormatError(
            f"{path}: PCD 'binary_compressed' data is not supported; save as binary or ascii"
        )
    else:
        raise DataFormatError(f"{path}: unknown PCD DATA kind {data_kind!r}")
    points = np.stack([np.asarray(col(a), dtype=np.float64) for a in ("x", "y", "z")], axis=1)
    colors = None
    for key in ("rgb", "rgba"):
        if key in names:
            raw_col = col(key)
            if raw_col.dtype.kind == "f":
                packed = np.asarray(raw_col, dtype=np.float32).view(np.uint32)
            else:
                packed = np.asarray(raw_col).astype(np.uint32)
            colors = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(
                np.uint8
            )
            break
    extra: dict[str, NDArray[Any]] = {}
    for name, kind, count in columns:
        if name in ("x", "y", "z", "rgb", "rgba", "_") or count != 1:
            continue
        values = np.asarray(col(name))
        extra[name] = values.astype(np.int64) if kind.lstrip("<")[0] in "ui" else values.astype(np.float64)
    shape = (height, width) if height > 1 and height * width == n else None
    return CloudFile(points, colors, shape, extra)


def write_pcd(
    path: str | os.PathLike[str],
    points: ArrayLike,
    colors: ArrayLike | None = None,
    *,
    encoding: Encoding = "binary",
    fields: Mapping[str, ArrayLike] | None = None,
) -> None:
    """Write points ``(n_points, 3)`` or organized ``(height, width, 3)`` as PCD v0.7 (float32).

    Colours are packed into PCL's ``rgb`` float field; extra numeric ``fields`` are written as ``I 4``
    (integers) or ``F 4``.
    """
    pts, col, shape = _flatten(points, colors)
    extra = _check_fields(fields, pts.shape[0])
    if encoding not in ("binary", "ascii"):
        raise InputError(f"unknown encoding {encoding!r}; expected 'binary' or 'ascii'")
    height, width = shape if shape is not None else (1, pts.shape[0])
    names = ["x", "y", "z"] + (["rgb"] if col is not None else []) + list(extra)
    types = ["F"] * (len(names) - len(extra)) + ["I" if v.dtype.kind == "i" else "F" for v in extra.values()]
    header = [
        "# .PCD v0.7 - Point Cloud Data file format (written by deixis)",
        "VERSION 0.7",
        "FIELDS " + " ".join(names),
        "SIZE " + " ".join(["4"] * len(names)),
        "TYPE " + " ".join(types),
        "COUNT " + " ".join(["1"] * len(names)),
        f"WIDTH {width}",
        f"HEIGHT {height}",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {pts.shape[0]}",
        f"DATA {encoding}",
    ]
    head = ("\n".join(header) + "\n").encode("ascii")
    packed = None
    if col is not None:
        packed = (
            (col[:, 0].astype(np.uint32) << 16)
            | (col[:, 1].astype(np.uint32) << 8)
            | col[:, 2].astype(np.uint32)
        )
    if encoding == "binary":
        arr = np.empty(
            pts.shape[0], dtype=[(n, "<i4" if t == "I" else "<f4") for n, t in zip(names, types, strict=True)]
        )
        arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        if packed is not None:
            arr["rgb"] = packed.view(np.float32)
        for name, values in extra.items():
            arr[name] = values
        atomic_write_bytes(path, [head, arr.tobytes()])
        return
    rows = [" ".join(f"{v:.9g}" for v in p) for p in pts.astype(np.float32).tolist()]
    if packed is not None:
        # PCL writes a float-typed rgb field in ASCII as the float whose bits hold the colour.
        floats = packed.view(np.float32)
        rows = [f"{r} {f!r}" for r, f in zip(rows, floats.tolist(), strict=True)]
    for values in extra.values():
        fmt = "{}" if values.dtype.kind == "i" else "{:.9g}"
        rows = [f"{r} {fmt.format(v)}" for r, v in zip(rows, values.tolist(), strict=True)]
    atomic_write_bytes(path, [head, ("\n".join(rows) + ("\n" if rows else "")).encode("ascii")])


# -- dispatch ---------------------------------------------------------------------------------------

_SUFFIX = re.compile(r"\.(ply|pcd)$", re.IGNORECASE)


def _kind(path: str | os.PathLike[str]) -> str:
    match = _SUFFIX.search(str(path))
    if match is None:
        raise DataFormatError(f"{path}: unknown cloud format; expected a .ply or .pcd file")
    return match.group(1).lower()


def read_cloud(path: str | os.PathLike[str]) -> CloudFile:
    """Read a ``.ply`` or ``.pcd`` file."""
    return read_ply(path) if _kind(path) == "ply" else read_pcd(path)


def write_cloud(
    path: str | os.PathLike[str],
    points: ArrayLike,
    colors: ArrayLike | None = None,
    *,
    encoding: Encoding = "binary",
    fields: Mapping[str, ArrayLike] | None = None,
) -> None:
    """Write a ``.ply`` or ``.pcd`` file, chosen by the suffix."""
    if _kind(path) == "ply":
        write_ply(path, points, colors, encoding=encoding, fields=fields)
    else:
        write_pcd(path, points, colors, encoding=encoding, fields=fields)
