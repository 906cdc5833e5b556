"""Point cloud files: PLY (ASCII, binary little- and big-endian), PCD (ASCII, binary), labelled clouds.

Both cloud formats are read into a :class:`CloudFile`: points ``(n_points, 3)``, optional RGB colours
``(n_points, 3)`` uint8, every other scalar property in ``fields`` (e.g. a per-point ``object`` id,
``intensity``), and, for organized clouds, the grid ``shape`` ``(height, width)`` so that
:meth:`CloudFile.organized` gives back ``(height, width, 3)``. NaN points are kept (organized clouds
need them). The writers take extra per-point ``fields`` too (numbers; written as float or int).

PCD organisation is its ``WIDTH``/``HEIGHT`` header. PLY has no such notion; deixis writes a
``comment organized <width> <height>`` line and reads it back (other readers ignore comments).
PCD ``binary_compressed`` (LZF) is not supported and is reported as such.

Reading is strict, and a bad file is one :class:`~deixis.errors.DataFormatError` naming the file and
the line, point or property: a property or field given twice, counts that are not whole numbers
(``COUNT 0``), a body shorter than the header says, ASCII values that are not plain numbers
(:func:`deixis.parsing.strict_float`), integer properties holding fractions, points with an infinite
coordinate or one beyond :data:`~deixis.geometry.rays.MAX_COORDINATE`.

Labelled object clouds, what ``deixis segment`` writes and ``deixis resolve --objects`` reads, are
read by :func:`read_object_cloud` into :class:`~deixis.resolve.Candidates`: a ``.npz`` with ``points``
and per-point ids (read by :func:`read_npz`, which checks every array's size before allocating it and
never unpickles), or a PLY/PCD cloud with a per-point id property.
"""

from __future__ import annotations

import os
import re
import zipfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.outputs import write_bytes
from deixis.parsing import strict_float, strict_floats

if TYPE_CHECKING:
    from deixis.resolve.candidates import Candidates

__all__ = [
    "CloudFile",
    "read_cloud",
    "read_npz",
    "read_object_cloud",
    "read_pcd",
    "read_ply",
    "write_cloud",
    "write_pcd",
    "write_ply",
]

Encoding = Literal["binary", "ascii"]
_WHOLE = re.compile(r"[+-]?\d{1,18}", re.ASCII)
_LIMIT = f"±{MAX_COORDINATE:,.0f} m"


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
    with np.errstate(invalid="ignore"):
        far = np.isinf(pts) | (np.abs(pts) > MAX_COORDINATE)
    if np.any(far):  # what the readers refuse is not written either (and float32 would overflow)
        k = int(np.argwhere(far)[0][0])
        raise InputError(f"point {k} is not a position (infinite or beyond {_LIMIT}): {pts[k].tolist()}")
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
            if arr.size and (arr.min() < -(2**31) or arr.max() >= 2**31):
                raise InputError(f"field {name!r}: integers beyond int32 cannot be written")
            arr = arr.astype(np.int32)
        elif arr.dtype.kind == "f":
            with np.errstate(invalid="ignore"):
                if np.any(np.abs(arr) > np.finfo(np.float32).max):
                    raise InputError(f"field {name!r}: values beyond float32 cannot be written")
            arr = arr.astype(np.float32)
        else:
            raise InputError(f"field {name!r} must be numeric, got dtype {arr.dtype}")
        out[name] = arr
    return out


def _short(value: object, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _open(path: str | os.PathLike[str]) -> BinaryIO:
    p = Path(path)
    if p.is_dir():
        raise DataFormatError(f"{p}: is a folder, expected a cloud file")
    if not p.is_file():
        raise DataFormatError(f"{p}: cloud file not found")
    try:
        return p.open("rb")
    except OSError as err:
        raise DataFormatError(f"{p}: cannot open: {err.strerror or err}") from err


def _whole(text: str, where: str, *, minimum: int = 0) -> int:
    """A header count: decimal digits only (no ``1_000``, no ``-1``), at least ``minimum``."""
    if _WHOLE.fullmatch(text) is None or int(text) < minimum:
        raise DataFormatError(f"{where}: expected a whole number of at least {minimum}, got {_short(text)}")
    return int(text)


def _ascii_table(rows: Sequence[tuple[int, str]], names: Sequence[str], path: str) -> NDArray[np.float64]:
    """``(line, text)`` rows of exactly ``len(names)`` plain numbers each, as ``(n_rows, len(names))``."""
    width = len(names)
    tokens: list[str] = []
    for line, row in rows:
        values = row.split()
        if len(values) != width:
            shown = " ".join(names) if len(names) <= 12 else f"{' '.join(names[:12])} ..."
            raise DataFormatError(
                f"{path}: line {line}: expected {width} values ({shown}), got {len(values)}"
            )
        tokens.extend(values)
    try:
        flat = strict_floats(tokens)
    except ValueError:
        k = next(k for k, t in enumerate(tokens) if not _is_number(t))
        raise DataFormatError(
            f"{path}: line {rows[k // width][0]}, {names[k % width]!r}: not a number: {_short(tokens[k])}"
        ) from None
    return flat.reshape(len(rows), width)


def _is_number(text: str) -> bool:
    try:
        strict_float(text)
    except ValueError:
        return False
    return True


def _integral(values: NDArray[np.float64], dtype: str, name: str, path: str, where: str) -> NDArray[np.int64]:
    """ASCII values of an integer property: whole numbers within the range of ``dtype``."""
    info = np.iinfo(np.dtype(dtype))
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(values) | (values != np.round(values)) | (values < info.min) | (values > info.max)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise DataFormatError(
            f"{path}: {where} {k}, {name!r}: {float(values[k])!r} is not a whole number in "
            f"[{info.min}, {info.max}]"
        )
    return values.astype(np.int64)


def _check_points(points: NDArray[np.float64], path: str, what: str = "point") -> None:
    """NaN is allowed (no reading); infinity and coordinates beyond ``MAX_COORDINATE`` are not."""
    with np.errstate(invalid="ignore"):
        bad = np.isinf(points) | (np.abs(points) > MAX_COORDINATE)
    if np.any(bad):
        k, a = (int(v) for v in np.argwhere(bad)[0])
        raise DataFormatError(
            f"{path}: {what} {k}: {'xyz'[a]} = {float(points[k, a])!r} is not a position "
            f"(infinite or beyond {_LIMIT})"
        )


def _colors(channels: Sequence[NDArray[Any]], path: str, what: str = "point") -> NDArray[np.uint8]:
    """RGB from three numeric channels, clipped to [0, 255]; NaN is refused."""
    rgb = np.stack([np.asarray(c, dtype=np.float64) for c in channels], axis=1)
    if not np.all(np.isfinite(rgb)):
        k = int(np.flatnonzero(~np.all(np.isfinite(rgb), axis=1))[0])
        raise DataFormatError(f"{path}: {what} {k}: colour is NaN or infinite")
    return np.round(rgb.clip(0, 255)).astype(np.uint8)


# -- PLY -------------------------------------------------------------------------------------------

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


@dataclass
class _PlyElement:
    name: str
    count: int
    props: list[tuple[str, str]]  # (name, dtype) or ("list", description)
    line: int


def _ply_header(fh: BinaryIO, path: str) -> tuple[str, list[_PlyElement], tuple[int, int] | None, int]:
    """The format, the elements, the ``comment organized`` shape and the number of header lines."""
    if fh.readline().strip() != b"ply":
        raise DataFormatError(f"{path}: not a PLY file (first line is not 'ply')")
    fmt = None
    elements: list[_PlyElement] = []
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
        key, where = words[0], f"{path}: line {line_no}"
        if key == "end_header":
            break
        if key == "format":
            if fmt is not None:
                raise DataFormatError(f"{where}: a second 'format' line")
            if len(words) < 2 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise DataFormatError(f"{where}: unknown PLY format {_short(' '.join(words[1:]))}")
            fmt = words[1]
        elif key == "comment":
            if len(words) == 4 and words[1] == "organized":
                w, h = words[2], words[3]
                if _WHOLE.fullmatch(w) and _WHOLE.fullmatch(h) and int(w) > 0 and int(h) > 0:
                    shape = (int(h), int(w))
        elif key == "element":
            if len(words) != 3:
                raise DataFormatError(f"{where}: malformed element line (expected 'element NAME COUNT')")
            if any(e.name == words[1] for e in elements):
                raise DataFormatError(f"{where}: element {_short(words[1])} given twice")
            elements.append(_PlyElement(words[1], _whole(words[2], f"{where}: element count"), [], line_no))
        elif key == "property":
            if not elements:
                raise DataFormatError(f"{where}: property before any element")
            props = elements[-1].props
            if len(words) >= 2 and words[1] == "list":
                props.append(("list", " ".join(words[2:])))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                if any(n == words[2] for n, _ in props):
                    raise DataFormatError(
                        f"{where}: property {_short(words[2])} given twice in element {elements[-1].name!r}"
                    )
                props.append((words[2], _PLY_TYPES[words[1]]))
            else:
                raise DataFormatError(f"{where}: unknown property {_short(' '.join(words[1:]))}")
    if fmt is None:
        raise DataFormatError(f"{path}: PLY header has no 'format' line")
    return fmt, elements, shape, line_no


def read_ply(path: str | os.PathLike[str]) -> CloudFile:
    """Read the ``vertex`` element of a PLY file (ascii, binary_little_endian or binary_big_endian)."""
    where = str(path)
    with _open(path) as fh:
        fmt, elements, shape, header_lines = _ply_header(fh, where)
        body = fh.read()
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise DataFormatError(f"{where}: no 'vertex' element")
    before = elements[: elements.index(vertex)]
    props, count = vertex.props, vertex.count
    if any(n == "list" for n, _ in props):
        raise DataFormatError(f"{where}: list properties in the vertex element are not supported")
    names = [n for n, _ in props]
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise DataFormatError(f"{where}: vertex element has no {axis!r} property")
    cols: dict[str, NDArray[Any]]
    if fmt == "ascii":
        lines = body.decode("ascii", errors="replace").splitlines()
        skip = sum(e.count for e in before)
        numbered = [(header_lines + 1 + i, ln) for i, ln in enumerate(lines) if ln.strip()]
        rows = numbered[skip : skip + count]
        if len(rows) < count:
            raise DataFormatError(f"{where}: expected {count} vertices, found {len(rows)}")
        table = _ascii_table(rows, names, where)
        cols = {}
        for i, (n, t) in enumerate(props):
            kind = np.dtype(t).kind
            cols[n] = _integral(table[:, i], t, n, where, "vertex") if kind in "iu" else table[:, i]
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        offset = 0
        for e in before:
            if not e.count:
                continue
            if any(n == "list" for n, _ in e.props):
                raise DataFormatError(f"{where}: a list-valued element {e.name!r} precedes 'vertex'")
            offset += e.count * sum(np.dtype(t).itemsize for _, t in e.props)
        dtype = np.dtype([(n, order + t) for n, t in props])
        if len(body) < offset + count * dtype.itemsize:
            raise DataFormatError(f"{where}: truncated: expected {count} vertices of {dtype.itemsize} bytes")
        arr = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
        with np.errstate(invalid="ignore"):  # a signalling NaN (damaged bits) becomes a quiet one
            cols = {n: arr[n].astype(np.int64 if np.dtype(t).kind in "iu" else np.float64) for n, t in props}
    points = np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float64)
    _check_points(points, where, "vertex")
    colors = None
    used = {"x", "y", "z"}
    for r, g, b in (("red", "green", "blue"), ("r", "g", "b")):
        if r in cols and g in cols and b in cols:
            colors = _colors([cols[r], cols[g], cols[b]], where, "vertex")
            used |= {r, g, b}
            break
    extra = {n: v for n, v in cols.items() if n not in used}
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
    """Write points ``(n_points, 3)`` or ``(height, width, 3)`` (float32) to a PLY file.

    Optional RGB colours and extra per-point numeric ``fields`` (int32 or float32). ``encoding="binary"``
    writes ``binary_little_endian``.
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
        write_bytes(path, [head, arr.tobytes()])
        return
    write_bytes(path, [head, _ascii_rows(pts.astype(np.float32), col, extra)])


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

_MAX_PCD_COUNT = 1 << 16  # PCL's largest descriptors (FPFH, VFH) have a few hundred
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4",
              ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("U", 8): "u8", ("I", 8): "i8"}  # fmt: skip


@dataclass
class _PcdField:
    name: str  # "_" padding fields are renamed " pad<i>" (no real name holds a space)
    dtype: str
    count: int


def _pcd_header(fh: BinaryIO, path: str) -> tuple[dict[str, list[str]], dict[str, int], int]:
    """The header's values by key, the line of each key, and the number of header lines."""
    header: dict[str, list[str]] = {}
    lines: dict[str, int] = {}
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
            raise DataFormatError(f"{path}: line {line_no}: unknown PCD header key {_short(words[0])}")
        if words[0] in header:
            raise DataFormatError(f"{path}: line {line_no}: {words[0]} given twice")
        header[words[0]] = words[1:]
        lines[words[0]] = line_no
        if words[0] == "DATA":
            return header, lines, line_no


def _pcd_fields(header: dict[str, list[str]], lines: dict[str, int], path: str) -> list[_PcdField]:
    if "FIELDS" not in header or not header["FIELDS"]:
        raise DataFormatError(f"{path}: PCD header has no FIELDS")
    names = header["FIELDS"]
    n = len(names)
    sizes = header.get("SIZE", [])
    types = header.get("TYPE", [])
    counts = header.get("COUNT", ["1"] * n)
    if not (len(sizes) == len(types) == len(counts) == n):
        raise DataFormatError(
            f"{path}: FIELDS, SIZE, TYPE and COUNT must have the same length, got {n}, {len(sizes)}, "
            f"{len(types)}, {len(counts)}"
        )
    out = []
    for i, (name, size, kind, count) in enumerate(zip(names, sizes, types, counts, strict=True)):
        if name != "_" and name in names[:i]:
            raise DataFormatError(f"{path}: line {lines['FIELDS']}: field {_short(name)} given twice")
        where = f"{path}: line {lines.get('COUNT', lines['FIELDS'])}: COUNT of field {_short(name)}"
        c = _whole(count, where, minimum=1)
        if c > _MAX_PCD_COUNT:
            raise DataFormatError(f"{where}: {c} values per point; at most {_MAX_PCD_COUNT} are read")
        s = _whole(size, f"{path}: line {lines.get('SIZE', 0)}: SIZE of field {_short(name)}", minimum=1)
        if (kind, s) not in _PCD_TYPES:
            raise DataFormatError(
                f"{path}: unsupported PCD field type {_short(kind)}{s} for field {_short(name)}"
            )
        out.append(_PcdField(name if name != "_" else f" pad{i}", _PCD_TYPES[(kind, s)], c))
    for axis in ("x", "y", "z"):
        if axis not in names:
            raise DataFormatError(f"{path}: PCD has no {axis!r} field")
    return out


def _unpack_rgb(values: NDArray[Any], kind: str, ascii: bool, path: str) -> NDArray[np.uint8]:
    """PCL's packed ``0x00RRGGBB`` colour from an ``rgb``/``rgba`` field as read."""
    if kind == "f" and not ascii and values.dtype == np.float32:
        packed = values.view(np.uint32)
    elif kind == "f":
        # ASCII: deixis writes the float whose bits hold the colour (a tiny number, or 0); PCL writes the
        # bits as an unsigned integer. Whole numbers are the latter.
        v = np.asarray(values, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            whole = v == np.round(v)
            bad = ~np.isfinite(v) | (v < 0) | (v >= 2.0**32) | (~whole & (v > np.finfo(np.float32).max))
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(f"{path}: point {k}: {float(v[k])!r} is not a packed rgb colour")
        as_int = np.where(whole, v, 0.0).astype(np.uint32)
        as_bits = np.where(whole, 0.0, v).astype(np.float32).view(np.uint32)
        packed = np.where(whole, as_int, as_bits)
    else:
        ints: NDArray[Any] = np.asarray(values)
        if ascii:
            ints = _integral(np.asarray(ints, dtype=np.float64), "u4", "rgb", path, "point")
        packed = ints.astype(np.int64).astype(np.uint32)
    return np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)


def read_pcd(path: str | os.PathLike[str]) -> CloudFile:
    """Read a PCD file (``DATA ascii`` or ``binary``) with ``x y z`` and optional ``rgb``/``rgba``."""
    where = str(path)
    with _open(path) as fh:
        header, lines, header_lines = _pcd_header(fh, where)
        body = fh.read()
    fields = _pcd_fields(header, lines, where)

    def value(key: str, default: str | None = None) -> str:
        """The first word after ``key`` ("" when the line has none); ``default`` when there is no line."""
        if key not in header:
            if default is None:
                raise DataFormatError(f"{where}: PCD header has no {key}")
            return default
        return header[key][0] if header[key] else ""

    width = _whole(value("WIDTH"), f"{where}: WIDTH")
    height = _whole(value("HEIGHT", "1"), f"{where}: HEIGHT", minimum=1)
    n = width * height
    points_n = _whole(value("POINTS", str(n)), f"{where}: POINTS")
    if points_n != n:
        raise DataFormatError(f"{where}: POINTS {points_n} is not WIDTH x HEIGHT = {width} x {height}")
    data_kind = value("DATA")
    if data_kind == "binary_compressed":
        raise DataFormatError(
            f"{where}: PCD 'binary_compressed' data is not supported; save as binary or ascii"
        )
    cols: dict[str, NDArray[Any]] = {}
    if data_kind == "binary":
        dtype = np.dtype([(f.name, "<" + f.dtype, (f.count,)) for f in fields])
        if len(body) < n * dtype.itemsize:
            raise DataFormatError(f"{where}: truncated: expected {n} points of {dtype.itemsize} bytes")
        arr = np.frombuffer(body, dtype=dtype, count=n)
        for f in fields:
            column = arr[f.name][:, 0]
            if column.dtype.kind == "f" and f.name not in ("rgb", "rgba"):
                with np.errstate(invalid="ignore"):  # a signalling NaN (damaged bits) becomes a quiet one
                    column = column.astype(np.float64)
            cols[f.name] = np.asarray(column)
    elif data_kind == "ascii":
        text = body.decode("ascii", errors="replace").splitlines()
        numbered = [(header_lines + 1 + i, ln) for i, ln in enumerate(text) if ln.strip()]
        if len(numbered) < n:
            raise DataFormatError(f"{where}: expected {n} points, found {len(numbered)} rows")
        names = [
            f"{f.name.strip()}[{k}]" if f.count > 1 else f.name.strip()
            for f in fields
            for k in range(f.count)
        ]
        table = _ascii_table(numbered[:n], names, where)
        start = 0
        for f in fields:
            values: NDArray[Any] = table[:, start]
            start += f.count
            if np.dtype(f.dtype).kind in "iu" and f.name not in ("rgb", "rgba"):
                values = _integral(values, f.dtype, f.name, where, "point")
            cols[f.name] = values
    else:
        raise DataFormatError(f"{where}: unknown PCD DATA kind {_short(data_kind)}")
    points = np.stack([np.asarray(cols[a], dtype=np.float64) for a in ("x", "y", "z")], axis=1)
    _check_points(points, where)
    colors = None
    kinds = {f.name: np.dtype(f.dtype).kind for f in fields}
    for key in ("rgb", "rgba"):
        if key in cols:
            colors = _unpack_rgb(cols[key], kinds[key], data_kind == "ascii", where)
            break
    extra: dict[str, NDArray[Any]] = {}
    for f in fields:
        if f.name in ("x", "y", "z", "rgb", "rgba") or f.name.startswith(" ") or f.count != 1:
            continue
        values = np.asarray(cols[f.name])
        extra[f.name] = values.astype(np.int64) if kinds[f.name] in "iu" else values.astype(np.float64)
    shape = (height, width) if height > 1 else None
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
        write_bytes(path, [head, arr.tobytes()])
        return
    rows = [" ".join(f"{v:.9g}" for v in p) for p in pts.astype(np.float32).tolist()]
    if packed is not None:
        # PCL writes a float-typed rgb field in ASCII as the float whose bits hold the colour.
        floats = packed.view(np.float32)
        rows = [f"{r} {f!r}" for r, f in zip(rows, floats.tolist(), strict=True)]
    for values in extra.values():
        fmt = "{}" if values.dtype.kind == "i" else "{:.9g}"
        rows = [f"{r} {fmt.format(v)}" for r, v in zip(rows, values.tolist(), strict=True)]
    write_bytes(path, [head, ("\n".join(rows) + ("\n" if rows else "")).encode("ascii")])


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


# -- .npz and labelled object clouds -------------------------------------------------------------------

#: A ``.npz`` member larger than this (uncompressed) is refused before it is read (1 GiB).
MAX_NPZ_MEMBER = 1 << 30


def _npz_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: str) -> NDArray[Any]:
    where = f"{path}: array {info.filename.removesuffix('.npy')!r}"
    if info.flag_bits & 0x1:
        raise DataFormatError(f"{where}: encrypted")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise DataFormatError(f"{where}: compression method {info.compress_type} (numpy writes 0 or 8)")
    if info.file_size > MAX_NPZ_MEMBER:
        raise DataFormatError(f"{where}: {info.file_size} bytes, more than the {MAX_NPZ_MEMBER} allowed")
    with zf.open(info) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise DataFormatError(f"{where}: .npy format version {version} is not read")
        if dtype.hasobject:
            raise DataFormatError(f"{where}: holds Python objects (pickles are never loaded)")
        count = 1
        for dim in shape:
            count *= int(dim)
        size = count * dtype.itemsize
        if size > info.file_size:
            raise DataFormatError(f"{where}: the header says {shape} of {dtype}, more than the file holds")
        data = fh.read(size)
    if len(data) != size:
        raise DataFormatError(f"{where}: truncated")
    arr = np.frombuffer(data, dtype=dtype, count=count)
    return arr.reshape(shape, order="F" if fortran else "C")


def read_npz(path: str | os.PathLike[str], names: Iterable[str] | None = None) -> dict[str, NDArray[Any]]:
    """The arrays of a ``.npz`` file (only ``names``, those present, when given), read-only.

    Unlike ``numpy.load`` it never unpickles, checks each array's size against the archive before
    allocating it, and turns every sign of damage (a truncated or bit-flipped archive, a bad ``.npy``
    header, a CRC mismatch) into one :class:`DataFormatError` naming the file.
    """
    p = Path(path)
    if p.is_dir():
        raise DataFormatError(f"{p}: is a folder, expected a .npz file")
    if not p.is_file():
        raise DataFormatError(f"{p}: no such file")
    wanted = None if names is None else set(names)
    try:
        with zipfile.ZipFile(p) as zf:
            out = {}
            for info in zf.infolist():
                key = info.filename.removesuffix(".npy")
                if (wanted is None or key in wanted) and key not in out:
                    out[key] = _npz_member(zf, info, str(p))
            return out
    except zipfile.BadZipFile as err:
        raise DataFormatError(f"{p}: not a readable .npz (zip) file: {err}") from None
    except NotImplementedError as err:  # zipfile's "zip file version 9.9", "compression method 99"
        raise DataFormatError(f"{p}: not a .npz file numpy writes ({err})") from None
    except (zlib.error, EOFError, OSError) as err:
        raise DataFormatError(f"{p}: damaged .npz file ({type(err).__name__}: {err})") from None
    except ValueError as err:  # numpy's .npy header parser, a bad seek
        raise DataFormatError(f"{p}: damaged .npz file ({err})") from None


def _texts(values: NDArray[Any], what: str) -> NDArray[np.str_]:
    """Ids as text: strings, bytes (ASCII), integers, or floats that are whole numbers."""
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise DataFormatError(f"{what}: expected a 1-d array, got shape {arr.shape}")
    kind = arr.dtype.kind
    if kind == "U":
        return arr.astype(str)
    if kind == "S":
        try:
            return np.char.decode(arr, "ascii").astype(str)
        except UnicodeDecodeError:
            raise DataFormatError(f"{what}: bytes that are not ASCII") from None
    if kind in "iu":
        return arr.astype(str)
    if kind == "f":
        with np.errstate(invalid="ignore"):
            arr = arr.astype(np.float64)
            bad = ~np.isfinite(arr) | (arr != np.round(arr)) | (np.abs(arr) > 2.0**53)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(f"{what}: entry {k} is {float(arr[k])!r}, not a whole-number id")
        return arr.astype(np.int64).astype(str)
    raise DataFormatError(f"{what}: expected ids as texts or whole numbers, got dtype {arr.dtype}")


_ID_FIELDS = ("label", "object", "id", "ids", "labels", "instance")


def read_object_cloud(path: str | os.PathLike[str], *, background: tuple[str, ...] = ("-1",)) -> Candidates:
    """Objects from a labelled cloud: ``.npz``, ``.ply`` or ``.pcd`` with a per-point object id.

    ``.npz``: ``points`` ``(n, 3)`` and per-point ids ``ids`` (or ``labels``, ``label``, ``object``),
    optionally ``names`` with ``name_ids`` (1-d, as long) labelling objects; ``scene.npz`` written by
    ``deixis segment`` is such a file. PLY/PCD: ``x, y, z`` and an integer property named one of
    ``label, object, id, ids, labels, instance``. Ids in ``background`` (and empty ids) are not
    objects; NaN points are dropped; ids must be texts or whole numbers (a NaN id is an error, not an
    object).
    """
    from deixis.resolve.candidates import Candidates

    p = Path(path)
    suffix = p.suffix.lower()
    names: dict[str, str] = {}
    if suffix == ".npz":
        data = read_npz(p, ("points", "ids", "labels", "label", "object", "names", "name_ids"))
        if "points" not in data:
            raise DataFormatError(f"{p}: missing array 'points' (n, 3)")
        raw = data["points"]
        if raw.dtype.kind not in "iuf" or raw.ndim != 2 or raw.shape[1] != 3:
            raise DataFormatError(
                f"{p}: expected points of shape (n, 3) numbers, got {raw.shape} {raw.dtype}"
            )
        with np.errstate(invalid="ignore"):  # a signalling NaN (damaged bits) becomes a quiet one
            points = raw.astype(np.float64)
        key: str | None = next((k for k in ("ids", "labels", "label", "object") if k in data), None)
        if key is None:
            raise DataFormatError(f"{p}: missing per-point object ids ('ids' or 'labels')")
        ids = _texts(data[key], f"{p}: array {key!r}")
        if "names" in data and "name_ids" in data:
            label_ids = _texts(data["name_ids"], f"{p}: array 'name_ids'")
            labels = _texts(data["names"], f"{p}: array 'names'")
            if label_ids.shape != labels.shape:
                raise DataFormatError(f"{p}: {label_ids.size} name_ids but {labels.size} names")
            names = dict(zip(label_ids.tolist(), labels.tolist(), strict=True))
    elif suffix in (".ply", ".pcd"):
        cloud = read_cloud(p)
        points = cloud.points
        key = next((k for k in _ID_FIELDS if k in cloud.fields), None)
        if key is None:
            raise DataFormatError(
                f"{p}: no per-point object id property (expected one of {', '.join(_ID_FIELDS)})"
            )
        ids = _texts(cloud.fields[key], f"{p}: property {key!r}")
    else:
        raise DataFormatError(f"{p}: unknown cloud format {suffix!r}; expected .npz, .ply or .pcd")
    if ids.shape[0] != points.shape[0]:
        raise DataFormatError(f"{p}: {points.shape[0]} points but {ids.shape[0]} object ids")
    _check_points(points, str(p))
    try:
        return Candidates.from_labelled_cloud(points, ids, names, ignore=("", *background))
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from None
