"""Ray-cast RGB-D frames of a tabletop from the robot's viewpoint, with Kinect-like depth noise.

World frame: z up, metres (:mod:`deixis.geometry`). The camera follows the optical-frame convention (x
right, y down, z forward) and the pixel convention of :mod:`deixis.perception.intrinsics`;
``camera2world`` is its 4x4 pose. A :class:`RenderScene` holds the ground-truth *objects* (vertical
:class:`Cylinder` s such as coke cans, :class:`Box` es), *structures* that are not candidates (the
table, walls; also boxes), checkerboard :class:`Marker` s painted on surfaces (for the ground-truth
experiments of Sec. 6.1), and an optional infinite floor.

Depth model (:class:`DepthNoise`), after Kinect v1 measurements (Khoshelham and Elberink 2012,
Nguyen et al. 2012): Gaussian noise along the ray with ``sigma = sigma_quad * z^2`` (1.4 mm at 1 m),
quantisation to ``quantization`` metres (the 16-bit PNG's millimetres), no reading beyond
``[min_range, max_range]``, and *holes at depth edges*: pixels next to a depth jump larger than
``edge_jump + edge_rel * z`` get no reading, as the Kinect's projector shadow and its mixed pixels
leave there; ``edge_width`` pixels wide.

Colour: Lambertian shading under one directional light, averaged over ``supersample**2`` rays per pixel
(anti-aliased edges, so corner detection reaches sub-pixel accuracy), plus optional Gaussian noise.
Depth and labels come from the pixel-centre ray.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.perception.intrinsics import KINECT_V1, Intrinsics

__all__ = [
    "COKE_CAN_HEIGHT",
    "COKE_CAN_RADIUS",
    "Box",
    "Cylinder",
    "DepthNoise",
    "Marker",
    "RenderScene",
    "RenderedFrame",
    "look_at",
    "render",
    "robot_camera",
    "tabletop_scene",
]

COKE_CAN_RADIUS = 0.033
COKE_CAN_HEIGHT = 0.122

Color = tuple[int, int, int]


def _vec3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr


def _check_color(color: Color) -> Color:
    if len(color) != 3 or not all(0 <= int(c) <= 255 for c in color):
        raise InputError(f"colour must be three 0-255 values, got {color!r}")
    return (int(color[0]), int(color[1]), int(color[2]))


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder standing at ``base`` (bottom centre, world); ``radius``, ``height`` metres."""

    base: NDArray[np.float64]
    radius: float = COKE_CAN_RADIUS
    height: float = COKE_CAN_HEIGHT
    color: Color = (200, 20, 30)
    label: str = "can"

    def __post_init__(self) -> None:
        object.__setattr__(self, "base", _vec3(self.base, "cylinder base"))
        if not (self.radius > 0 and self.height > 0):
            raise InputError(f"cylinder radius and height must be positive, got {self.radius}, {self.height}")
        object.__setattr__(self, "color", _check_color(self.color))

    @property
    def center(self) -> NDArray[np.float64]:
        """The centre of the cylinder (half-way up its axis)."""
        out: NDArray[np.float64] = self.base + np.array([0.0, 0.0, self.height / 2])
        return out


@dataclass(frozen=True)
class Box:
    """A box centred at ``center`` with edge lengths ``size`` (x, y, z before the ``yaw`` about z)."""

    center: NDArray[np.float64]
    size: NDArray[np.float64]
    yaw: float = 0.0
    color: Color = (60, 120, 200)
    label: str = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "box centre"))
        size = _vec3(self.size, "box size")
        if np.any(size <= 0):
            raise InputError(f"box size must be positive, got {size.tolist()}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "color", _check_color(self.color))

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Box axes as columns, in the world frame."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Marker:
    """A ``cells`` x ``cells`` black-and-white checkerboard painted on a surface.

    ``center`` lies on the surface, ``normal`` is the surface's, ``up`` orients the board's rows
    (projected onto the surface). :meth:`corners` gives the inner corners (where four squares meet),
    the points a Harris detector localises best.
    """

    center: NDArray[np.float64]
    normal: NDArray[np.float64]
    size: float = 0.12
    cells: int = 2
    up: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "marker centre"))
        n = _vec3(self.normal, "marker normal")
        if np.linalg.norm(n) < 1e-9:
            raise InputError("marker normal must be non-zero")
        n = n / np.linalg.norm(n)
        object.__setattr__(self, "normal", n)
        up = _vec3(self.up, "marker up")
        v = up - (up @ n) * n
        if np.linalg.norm(v) < 1e-6:
            v = np.array([1.0, 0.0, 0.0]) - n[0] * n
        object.__setattr__(self, "up", v / np.linalg.norm(v))
        if not self.size > 0 or self.cells < 2:
            raise InputError(f"marker needs size > 0 and at least 2 cells, got {self.size}, {self.cells}")

    @property
    def axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """In-plane unit axes ``(u, v)`` with ``v`` = up projected, ``u = v × n``."""
        v = self.up
        return np.cross(v, self.normal), v

    def corners(self) -> NDArray[np.float64]:
        """Inner corners ``(n_corners, 3)`` in the world frame, row by row."""
        u, v = self.axes
        cell = self.size / self.cells
        ticks = (np.arange(1, self.cells) - self.cells / 2) * cell
        return np.array([self.center + a * u + b * v for b in ticks[::-1] for a in ticks])


@dataclass(frozen=True)
class RenderScene:
    """What to render: candidate ``objects``, non-candidate ``structures``, ``markers``, a floor."""

    objects: tuple[Cylinder | Box, ...] = ()
    structures: tuple[Box, ...] = ()
    markers: tuple[Marker, ...] = ()
    floor_z: float | None = 0.0
    floor_color: Color = (150, 140, 120)
    light: tuple[float, float, float] = (0.3, 0.2, 1.0)


@dataclass(frozen=True)
class DepthNoise:
    """The Kinect-like depth model of the module docstring; :meth:`none` for exact depth."""

    sigma_quad: float = 1.4e-3
    quantization: float = 0.001
    min_range: float = 0.4
    max_range: float = 4.5
    edge_jump: float = 0.02
    edge_rel: float = 0.02
    edge_width: int = 1
    color_sigma: float = 1.5

    @classmethod
    def none(cls) -> DepthNoise:
        """No noise, no holes at edges, no colour noise (depth still quantised to millimetres)."""
        return cls(sigma_quad=0.0, edge_width=0, color_sigma=0.0, min_range=0.0, max_range=20.0)


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered RGB-D frame and its ground truth.

    ``color`` ``(h, w, 3)`` uint8 RGB; ``depth`` ``(h, w)`` uint16 millimetres (0 = no reading);
    ``depth_true`` ``(h, w)`` float32 metres without noise or holes (0 = nothing hit); ``labels``
    ``(h, w)`` int32: index into ``objects``, ``-2`` structure, ``-3`` floor, ``-1`` nothing;
    ``camera2world`` 4x4.
    """

    color: NDArray[np.uint8]
    depth: NDArray[np.uint16]
    depth_true: NDArray[np.float32]
    labels: NDArray[np.int32]
    intrinsics: Intrinsics
    camera2world: NDArray[np.float64]
    objects: tuple[Cylinder | Box, ...]
    scene: RenderScene

    @property
    def world2camera(self) -> NDArray[np.float64]:
        """The inverse of ``camera2world``."""
        out = np.eye(4)
        rot = self.camera2world[:3, :3]
        out[:3, :3] = rot.T
        out[:3, 3] = -rot.T @ self.camera2world[:3, 3]
        return out

    def candidates(self, frame: str = "world", *, noisy: bool = False) -> Any:
        """The ground-truth objects as :class:`deixis.resolve.Candidates`.

        Each object's points as the camera sees them (its visible surface, one point per pixel), in the
        ``world`` or ``camera`` frame, ids ``"0", "1", ...`` (index into :attr:`objects`) and the objects'
        labels.

        ``noisy`` uses the noisy, quantised depth instead of the exact one.
        """
        from deixis.perception.cloud import cloud_from_depth
        from deixis.resolve.candidates import Candidates

        if frame not in ("world", "camera"):
            raise InputError(f"frame must be 'world' or 'camera', got {frame!r}")
        depth = self.depth if noisy else self.depth_true
        cloud = cloud_from_depth(depth, self.intrinsics).reshape(-1, 3).astype(np.float64)
        labels = self.labels.reshape(-1)
        keep = (labels >= 0) & np.all(np.isfinite(cloud), axis=1)
        pts, ids = cloud[keep], labels[keep]
        if frame == "world":
            c2w = self.camera2world
            pts = pts @ c2w[:3, :3].T + c2w[:3, 3]
        names = {str(i): obj.label for i, obj in enumerate(self.objects)}
        return Candidates.from_labelled_cloud(pts, ids, names)

    def to_camera(self, points: ArrayLike) -> NDArray[np.float64]:
        """World points ``(..., 3)`` in the camera frame."""
        w2c = self.world2camera
        out: NDArray[np.float64] = np.asarray(points, dtype=np.float64) @ w2c[:3, :3].T + w2c[:3, 3]
        return out


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> NDArray[np.float64]:
    """``camera2world`` (4x4) of an optical-frame camera at ``eye`` looking at ``target``."""
    e = _vec3(eye, "eye")
    z = _vec3(target, "target") - e
    if np.linalg.norm(z) < 1e-9:
        raise InputError("eye and target coincide")
    z /= np.linalg.norm(z)
    u = _vec3(up, "up")
    x = np.cross(z, u)
    if np.linalg.norm(x) < 1e-9:
        raise InputError("the camera looks straight along up; give another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, y, z, e
    return out


# -- the kernel -------------------------------------------------------------------------------------

_kernel: Any = None
#: The ray tracer, a module global (not a closure variable of ``_compile``) so that numba's cache key of
#: ``render_kernel`` stays the same from process to process and the cached kernel is found.
trace: Any = None


def _compile() -> Any:
    global trace
    import numba

    @numba.njit(cache=True, nogil=True)  # type: ignore[untyped-decorator,unused-ignore]
    def trace(o, d, boxes, cyls, floor):  # type: ignore[no-untyped-def]
        """Nearest hit of the ray o + t d: (t, primitive id, nx, ny, nz).

        id: box i, n_box + cylinder j, -3 floor, -1 nothing.
        """
        best = np.inf
        pid = -1
        nx = ny = nz = 0.0
        eps = 1e-9
        if floor[0] > 0.5 and abs(d[2]) > 1e-12:
            t = (floor[1] - o[2]) / d[2]
            if t > eps and t < best:
                best, pid, nx, ny, nz = t, -3, 0.0, 0.0, 1.0
        nb = boxes.shape[0]
        for b in range(nb):
            # box row: center(3), axes columns R (9, row-major), half(3)
            ox = o[0] - boxes[b, 0]
            oy = o[1] - boxes[b, 1]
            oz = o[2] - boxes[b, 2]
            tmin = -np.inf
            tmax = np.inf
            axis = -1
            sign = 1.0
            for a in range(3):
                rx = boxes[b, 3 + a]
                ry = boxes[b, 6 + a]
                rz = boxes[b, 9 + a]
                oa = rx * ox + ry * oy + rz * oz
                da = rx * d[0] + ry * d[1] + rz * d[2]
                h = boxes[b, 12 + a]
                if abs(da) < 1e-15:
                    if oa < -h or oa > h:
                        tmin = np.inf
                        break
                    continue
                t1 = (-h - oa) / da
                t2 = (h - oa) / da
                s = -1.0
                if t1 > t2:
                    t1, t2 = t2, t1
                    s = 1.0
                if t1 > tmin:
                    tmin = t1
                    axis = a
                    sign = s
                tmax = min(tmax, t2)
            if tmin <= tmax and tmin > eps and tmin < best and axis >= 0:
                best = tmin
                pid = b
                nx = sign * boxes[b, 3 + axis]
                ny = sign * boxes[b, 6 + axis]
                nz = sign * boxes[b, 9 + axis]
        nc = cyls.shape[0]
        for c in range(nc):
            # cylinder row: base(3), radius, height (vertical axis)
            ox = o[0] - cyls[c, 0]
            oy = o[1] - cyls[c, 1]
            oz = o[2] - cyls[c, 2]
            r = cyls[c, 3]
            hh = cyls[c, 4]
            a2 = d[0] * d[0] + d[1] * d[1]
            if a2 > 1e-15:
                b2 = 2.0 * (ox * d[0] + oy * d[1])
                c2 = ox * ox + oy * oy - r * r
                disc = b2 * b2 - 4.0 * a2 * c2
                if disc >= 0.0:
                    sq = np.sqrt(disc)
                    for t in ((-b2 - sq) / (2.0 * a2), (-b2 + sq) / (2.0 * a2)):
                        if t > eps and t < best:
                            zz = oz + t * d[2]
                            if 0.0 <= zz <= hh:
                                best = t
                                pid = nb + c
                                nx = (ox + t * d[0]) / r
                                ny = (oy + t * d[1]) / r
                                nz = 0.0
                                break
            if abs(d[2]) > 1e-15:
                for cap in (0.0, hh):
                    t = (cap - oz) / d[2]
                    if t > eps and t < best:
                        px = ox + t * d[0]
                        py = oy + t * d[1]
                        if px * px + py * py <= r * r:
                            best = t
                            pid = nb + c
                            nx = 0.0
                            ny = 0.0
                            nz = 1.0 if cap > 0.0 else -1.0
        return best, pid, nx, ny, nz

    @numba.njit(cache=True, nogil=True)  # type: ignore[untyped-decorator,unused-ignore]
    def render_kernel(  # type: ignore[no-untyped-def]
        h, w, fx, fy, cx, cy, rot, eye, ss, boxes, cyls, floor, colors, markers, light, depth, label, rgb
    ):
        o = eye.copy()
        d = np.empty(3)
        inv = 1.0 / ss
        for i in range(h):
            for j in range(w):
                acc0 = acc1 = acc2 = 0.0
                for si in range(ss + 1):
                    for sj in range(ss):
                        if si == ss:  # the centre ray, for depth and labels only
                            if sj > 0:
                                break
                            du = 0.0
                            dv = 0.0
                        else:
                            du = (sj + 0.5) * inv - 0.5
                            dv = (si + 0.5) * inv - 0.5
                        xc = (j + du - cx) / fx
                        yc = (i + dv - cy) / fy
                        for a in range(3):
                            d[a] = rot[a, 0] * xc + rot[a, 1] * yc + rot[a, 2]
                        t, pid, nx, ny, nz = trace(o, d, boxes, cyls, floor)
                        if si == ss:
                            if pid == -1:
                                depth[i, j] = 0.0
                                label[i, j] = -1
                            else:
                                depth[i, j] = t  # the z of the camera frame, since d_cam has z = 1
                                label[i, j] = pid
                            continue
                        if pid == -1:
                            r0 = g0 = b0 = 0.0
                        else:
                            k = pid if pid >= 0 else colors.shape[0] - 1
                            r0 = colors[k, 0]
                            g0 = colors[k, 1]
                            b0 = colors[k, 2]
                            px = o[0] + t * d[0]
                            py = o[1] + t * d[1]
                            pz = o[2] + t * d[2]
                            for m in range(markers.shape[0]):
                                qx = px - markers[m, 0]
                                qy = py - markers[m, 1]
                                qz = pz - markers[m, 2]
                                off = qx * markers[m, 3] + qy * markers[m, 4] + qz * markers[m, 5]
                                if abs(off) > 1e-4:
                                    continue
                                a_u = qx * markers[m, 6] + qy * markers[m, 7] + qz * markers[m, 8]
                                a_v = qx * markers[m, 9] + qy * markers[m, 10] + qz * markers[m, 11]
                                half = markers[m, 12]
                                if abs(a_u) > half or abs(a_v) > half:
                                    continue
                                cell = 2.0 * half / markers[m, 13]
                                parity = (
                                    int(np.floor((a_u + half) / cell)) + int(np.floor((a_v + half) / cell))
                                ) % 2
                                val = 0.92 if parity == 0 else 0.06
                                r0 = g0 = b0 = val
                            # Lambert, light and normal in the world frame; the normal faces the camera.
                            if nx * d[0] + ny * d[1] + nz * d[2] > 0:
                                nx, ny, nz = -nx, -ny, -nz
                            lam = max(0.0, nx * light[0] + ny * light[1] + nz * light[2])
                            s = 0.45 + 0.55 * lam
                            r0 *= s
                            g0 *= s
                            b0 *= s
                        acc0 += r0
                        acc1 += g0
                        acc2 += b0
                n = ss * ss
                rgb[i, j, 0] = acc0 / n
                rgb[i, j, 1] = acc1 / n
                rgb[i, j, 2] = acc2 / n

    return render_kernel


def _pack(scene: RenderScene) -> tuple[NDArray[np.float64], ...]:
    boxes_list: list[Box] = [o for o in scene.objects if isinstance(o, Box)] + list(scene.structures)
    cyl_list = [o for o in scene.objects if isinstance(o, Cylinder)]
    boxes = np.zeros((len(boxes_list), 15))
    for i, b in enumerate(boxes_list):
        boxes[i, :3] = b.center
        boxes[i, 3:12] = b.rotation.reshape(-1)  # row-major: row a holds the a-th world coordinate
        boxes[i, 12:15] = b.size / 2
    # The kernel reads axis a's world components as (boxes[3 + a], boxes[6 + a], boxes[9 + a]),
    # i.e. column a of the rotation stored row-major: exactly the box axis a.
    cyls = np.zeros((len(cyl_list), 5))
    for i, c in enumerate(cyl_list):
        cyls[i] = (*c.base, c.radius, c.height)
    colors = (
        np.array(
            [b.color for b in boxes_list] + [c.color for c in cyl_list] + [scene.floor_color],
            dtype=np.float64,
        ).reshape(-1, 3)
        / 255.0
    )
    markers = np.zeros((len(scene.markers), 14))
    for i, m in enumerate(scene.markers):
        u, v = m.axes
        markers[i] = (*m.center, *m.normal, *u, *v, m.size / 2, m.cells)
    floor = np.array([0.0 if scene.floor_z is None else 1.0, scene.floor_z or 0.0])
    light = np.asarray(scene.light, dtype=np.float64)
    light = light / np.linalg.norm(light)
    return boxes, cyls, colors, markers, floor, light


def _edge_holes(z: NDArray[np.float64], noise: DepthNoise) -> NDArray[np.bool_]:
    """Pixels within ``edge_width`` of a depth jump (module docstring)."""
    valid = z > 0
    zz = np.where(valid, z, 0.0)
    thr = noise.edge_jump + noise.edge_rel * zz
    edge = np.zeros(z.shape, dtype=bool)
    for axis in (0, 1):
        diff = np.abs(np.diff(zz, axis=axis))
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis] = slice(0, -1)
        b[axis] = slice(1, None)
        jump = (diff > np.maximum(thr[tuple(a)], thr[tuple(b)])) | (valid[tuple(a)] != valid[tuple(b)])
        edge[tuple(a)] |= jump
        edge[tuple(b)] |= jump
    if noise.edge_width > 1:
        import cv2

        kernel = np.ones((2 * noise.edge_width - 1, 2 * noise.edge_width - 1), dtype=np.uint8)
        edge = cv2.dilate(edge.astype(np.uint8), kernel).astype(bool)
    return edge & valid


def render(
    scene: RenderScene,
    camera2world: ArrayLike,
    intrinsics: Intrinsics = KINECT_V1,
    *,
    noise: DepthNoise = DepthNoise(),
    supersample: int = 2,
    rng: np.random.Generator | int | None = None,
) -> RenderedFrame:
    """Ray-cast ``scene`` seen from ``camera2world`` (see the module docstring)."""
    global _kernel
    pose = np.asarray(camera2world, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise InputError(f"camera2world must be a finite 4x4 matrix, got shape {pose.shape}")
    rot = pose[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6):
        raise InputError("camera2world's rotation is not orthonormal")
    if supersample < 1:
        raise InputError(f"supersample must be >= 1, got {supersample}")
    gen = np.random.default_rng(rng)
    if _kernel is None:
        _kernel = _compile()
    boxes, cyls, colors, markers, floor, light = _pack(scene)
    h, w = intrinsics.height, intrinsics.width
    z = np.zeros((h, w))
    pid = np.zeros((h, w), dtype=np.int64)
    rgb = np.zeros((h, w, 3))
    k = intrinsics
    _kernel(
        h, w, k.fx, k.fy, k.cx, k.cy, np.ascontiguousarray(rot), pose[:3, 3].copy(), int(supersample),
        boxes, cyls, floor, colors, markers, light, z, pid, rgb,
    )  # fmt: skip
    # Labels: kernel ids are boxes (objects first, then structures), then cylinders.
    box_objects = [i for i, o in enumerate(scene.objects) if isinstance(o, Box)]
    cyl_objects = [i for i, o in enumerate(scene.objects) if isinstance(o, Cylinder)]
    lut = np.array(box_objects + [-2] * len(scene.structures) + cyl_objects, dtype=np.int32)
    labels = np.where(pid >= 0, lut[np.clip(pid, 0, max(len(lut) - 1, 0))] if lut.size else -1, pid).astype(
        np.int32
    )
    depth_true = z.astype(np.float32)
    measured = z.copy()
    if noise.sigma_quad > 0:
        measured = measured + gen.normal(size=z.shape) * noise.sigma_quad * z**2
    measured[(z < noise.min_range) | (z > noise.max_range)] = 0.0
    if noise.edge_width > 0:
        measured[_edge_holes(z, noise)] = 0.0
    q = noise.quantization if noise.quantization > 0 else 0.001
    mm = np.clip(np.round(measured / q) * q * 1000.0, 0, 65535)
    depth = np.where(measured > 0, mm, 0).astype(np.uint16)
    color = rgb * 255.0
    if noise.color_sigma > 0:
        color = color + gen.normal(scale=noise.color_sigma, size=color.shape)
    color_u8 = np.clip(np.round(color), 0, 255).astype(np.uint8)
    return RenderedFrame(color_u8, depth, depth_true, labels, intrinsics, pose, scene.objects, scene)


def robot_camera(
    eye: ArrayLike = (0.0, 0.0, 1.4), target: ArrayLike = (0.9, 0.0, 0.7)
) -> NDArray[np.float64]:
    """The robot's Kinect for :func:`tabletop_scene`: 1.4 m up at the origin, looking at the table."""
    return look_at(eye, target)


# -- the experiment's scene -------------------------------------------------------------------------


def tabletop_scene(
    separation: float | None = 0.1,
    *,
    table_center: ArrayLike = (0.9, 0.0),
    table_size: tuple[float, float] = (0.8, 1.2),
    table_height: float = 0.75,
    extra: tuple[Cylinder | Box, ...] = (),
    markers: tuple[Marker, ...] = (),
    wall_x: float | None = None,
) -> RenderScene:
    """A table with two coke cans ``separation`` metres apart (the gap between their surfaces).

    Side by side along the world y axis at the table's centre (the paper's Sec. 8 setup); ``None`` for no
    cans.

    The table top (5 cm thick) is at ``table_height``; four legs; an optional wall at ``x = wall_x``.
    Objects: the left can (``-y``... from the robot at the origin looking along +x, the can on the
    image's right is at ``-y``) then the right one; ``extra`` objects follow.
    """
    tc = np.asarray(table_center, dtype=np.float64)
    top = Box(
        np.array([tc[0], tc[1], table_height - 0.025]),
        np.array([table_size[0], table_size[1], 0.05]),
        color=(170, 120, 80),
        label="table",
    )
    leg_size = np.array([0.05, 0.05, table_height - 0.05])
    legs = tuple(
        Box(
            np.array(
                [
                    tc[0] + sx * (table_size[0] / 2 - 0.05),
                    tc[1] + sy * (table_size[1] / 2 - 0.05),
                    leg_size[2] / 2,
                ]
            ),
            leg_size,
            color=(120, 90, 60),
            label="leg",
        )
        for sx in (-1, 1)
        for sy in (-1, 1)
    )
    structures: tuple[Box, ...] = (top, *legs)
    if wall_x is not None:
        structures += (
            Box(
                np.array([wall_x + 0.05, 0.0, 1.25]),
                np.array([0.1, 6.0, 2.5]),
                color=(215, 210, 200),
                label="wall",
            ),
        )
    objects: tuple[Cylinder | Box, ...] = ()
    if separation is not None:
        if not separation >= 0:
            raise InputError(f"separation must be >= 0 metres, got {separation}")
        offset = COKE_CAN_RADIUS + separation / 2
        objects = (
            Cylinder(np.array([tc[0], tc[1] - offset, table_height]), label="can A"),
            Cylinder(np.array([tc[0], tc[1] + offset, table_height]), label="can B"),
        )
    return RenderScene(objects=objects + tuple(extra), structures=structures, markers=markers)
