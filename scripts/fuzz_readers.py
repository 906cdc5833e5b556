"""A seeded fuzz campaign through every reader of deixis: mutated inputs may only end in a DeixisError.

Usage::

    .venv/bin/python scripts/fuzz_readers.py --n 10000 [--seed 0] [--only ply-ascii ...] [--keep DIR]

For every reader a valid input is made by the project's own writers and simulator (never from
``../shared``), then ``--n`` mutated copies of it are read: bit flips, overwritten bytes, truncation,
duplicated and deleted slices and lines, hostile tokens (huge integers, ``1e400``, NaN, deep nesting,
a byte-order mark, rich markup, ``0_277414``, full-width digits, ``COUNT 0``...), empty files, binary
garbage and folders in place of files. Each input is read with warnings turned into errors and a
time limit; it ends in one of three ways:

- accepted: the reader returned (and the result passed a sanity check: positions finite or NaN,
  within the coordinate bound);
- ``DeixisError``: refused with a clear message, as it should be;
- foreign: any other exception, a numpy warning, a time-out or a failed sanity check: a bug. The
  places that raised them (innermost frame and innermost deixis frame) are listed.

The table is the figure of ``docs/FORMATS.md``. Exit status 1 when any input was foreign.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from deixis.errors import DeixisError
from deixis.geometry.rays import MAX_COORDINATE

ROOT = Path(__file__).resolve().parents[1]


# -- the readers and their seeds ----------------------------------------------------------------------
@dataclass
class Target:
    """A reader and a folder of valid files for it.

    ``make`` writes them into a folder and returns the path to read and the files a mutation may change.
    """

    name: str
    make: Callable[[Path], tuple[Path, list[Path]]]
    read: Callable[[Path], Any]
    check: Callable[[Any], str | None] = lambda result: None
    tokens: tuple[str, ...] = ()  # format-specific hostile lines or tokens


def _stream(people: int = 2, seconds: float = 0.2, *, every_joint: bool = False) -> Any:
    """Simulated people pointing, with the joints a pointing ray needs (small seeds read fast)."""
    from deixis.gesture.synthetic import Segment, scripted_stream
    from deixis.skeleton.joints import Joint
    from deixis.skeleton.stream import SkeletonStream, Track

    keep = (Joint.HEAD, Joint.RIGHT_SHOULDER, Joint.RIGHT_ELBOW, Joint.RIGHT_HAND, Joint.LEFT_HAND)
    tracks = []
    for k in range(people):
        script = [Segment("rest", seconds / 2), Segment("point", seconds / 2, target=(2.0, 0.5 - k, 0.8))]
        stream, _ = scripted_stream(script, rate=30, start=1.7e9 + 0.01 * k, person_id=str(k + 1))
        tr = stream.tracks[0]
        if every_joint:
            tracks.append(tr)
            continue
        cols = [tr.index(j) for j in keep]
        conf = np.round(np.linspace(0.5, 1.0, len(tr) * len(keep)).reshape(len(tr), len(keep)), 3)
        tracks.append(Track(tr.person, tr.time, keep, tr.positions[:, cols], conf))
    return SkeletonStream(tuple(tracks), frame="openni_depth_frame")


def _check_stream(stream: Any) -> str | None:
    for track in stream.tracks:
        pos = track.positions
        if np.any(np.isinf(pos)) or np.any(np.abs(np.nan_to_num(pos)) > MAX_COORDINATE):
            return f"person {track.person!r}: a position is infinite or beyond the bound"
        if not np.all(np.isfinite(track.time)):
            return f"person {track.person!r}: a time is not finite"
    return None


def _check_candidates(cands: Any) -> str | None:
    pts = cands.points
    if not np.all(np.isfinite(pts)) or np.any(np.abs(pts) > MAX_COORDINATE):
        return "a candidate point is not finite or beyond the bound"
    return None


def _check_objects(cands: Any) -> str | None:
    """As :func:`_check_candidates`, and no object id that is a NaN cast to an integer."""
    if "-9223372036854775808" in cands.ids:
        return "an object id is -9223372036854775808 (a NaN id cast to int64)"
    return _check_candidates(cands)


def _check_cloud(cloud: Any) -> str | None:
    pts = cloud.points
    if np.any(np.isinf(pts)) or np.any(np.abs(np.nan_to_num(pts)) > MAX_COORDINATE):
        return "a cloud point is infinite or beyond the bound"
    return None


def _make_csv(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.skeleton.readers.csv import write_csv

    path = folder / "rec.csv"
    write_csv(_stream(), path, confidence=True)
    return path, [path]


def _make_jsonl(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.skeleton.readers.jsonl import write_jsonl

    path = folder / "rec.jsonl"
    write_jsonl(_stream(), path)
    return path, [path]


def _make_azure(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.skeleton.trackers import get_tracker

    azure = get_tracker("azure_kinect")
    stream = _stream(seconds=0.1)
    frames = []
    for i, t in enumerate(stream.times):
        bodies = []
        for tr in stream.tracks:
            k = int(np.searchsorted(tr.time, t))
            if k >= len(tr) or tr.time[k] != t:
                continue
            pos = [
                (tr.positions[k, tr.index(j)] * 1000).tolist() if j in tr.joints else [0.0, 0.0, 0.0]
                for j in azure.joints
            ]
            levels = [2 if j in tr.joints else 0 for j in azure.joints]
            bodies.append(
                {"body_id": int(tr.person), "joint_positions": pos, "joint_confidence_levels": levels}
            )
        frames.append({"frame_id": i, "timestamp_usec": round((t - 1.7e9) * 1e6), "bodies": bodies})
    doc = {"k4abt_sdk_version": "1.1.2", "joint_names": list(azure.names), "frames": frames}
    path = folder / "body.json"
    path.write_text(json.dumps(doc, indent=1))
    return path, [path]


def _make_bag(version: int, storage: str, single: bool) -> Callable[[Path], tuple[Path, list[Path]]]:
    def make(folder: Path) -> tuple[Path, list[Path]]:
        from deixis.skeleton.readers.rosbag import write_tf_bag

        name = "rec.bag" if version == 1 else "rec"
        path = folder / name
        write_tf_bag(_stream(people=1, seconds=0.1), path, version=version, storage=storage)  # type: ignore[arg-type]
        if version == 1:
            return path, [path]
        files = sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
        if single:
            (storage_file,) = (p for p in files if p.suffix in (".db3", ".mcap"))
            return storage_file, [storage_file]
        return path, files

    return make


def _read_skeleton(path: Path) -> Any:
    from deixis.skeleton.readers import read_skeleton

    return read_skeleton(path)


def _athcc_files(folder: Path) -> Path:
    """An ATHCC-layout folder (participants, targets, endpoints, one raw trajectory) of a simulated person.

    The person points in Unity's frame: ``(x, y, z)_unity = (-y, z, x)_ros``.
    """
    from deixis.skeleton.joints import Joint

    stream = _stream(people=1, seconds=0.2, every_joint=True)
    tr = stream.tracks[0]
    markers = {
        "indexfinger": Joint.RIGHT_INDEX_TIP,
        "hand": Joint.RIGHT_HAND,
        "forearm": Joint.RIGHT_ELBOW,
        "upperarm": Joint.RIGHT_SHOULDER,
        "rightShoulder": Joint.RIGHT_SHOULDER,
        "hmd": Joint.HEAD,
        "leftShoulder": Joint.LEFT_SHOULDER,
    }

    def unity(p: Any) -> list[float]:
        return [float(-p[1]), float(p[2]), float(p[0])]

    header = ["time"] + [f"{m}.{a}" for m in markers for a in "XYZ"]
    rows = []
    for i in range(len(tr)):
        values = [tr.time[i] - tr.time[0]]
        for joint in markers.values():
            values += unity(tr.positions[i, tr.index(joint)])
        rows.append(",".join(f"{v:.6f}" for v in values))
    (folder / "raw_data" / "1").mkdir(parents=True)
    (folder / "endpoints").mkdir()
    trajectory = folder / "raw_data" / "1" / "collection_1.csv"
    trajectory.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")
    (folder / "endpoints" / "participants.csv").write_text(
        "pid,handedness,height,forearmLength,forearmMarkerDist,indexFingerLength,upperarmLength\n"
        "1,right,1.75,0.26,0.12,0.08,0.30\n"
    )
    (folder / "endpoints" / "targets.csv").write_text(
        "pid,cid,target.X,target.Y,target.Z\n1,1,-0.5,0.8,2.0\n1,2,0.5,0.8,2.0\n"
    )
    end = rows[-1].split(",", 1)[1]
    (folder / "endpoints" / "collections.csv").write_text(
        "pid,cid," + ",".join(header) + f"\n1,1,0.2,{end}\n1,2,0.3,{end}\n"
    )
    return trajectory


def _make_athcc_trajectory(folder: Path) -> tuple[Path, list[Path]]:
    trajectory = _athcc_files(folder)
    return trajectory, [
        trajectory,
        folder / "endpoints" / "participants.csv",
        folder / "endpoints" / "targets.csv",
    ]


def _make_athcc_endpoints(folder: Path) -> tuple[Path, list[Path]]:
    _athcc_files(folder)
    ends = folder / "endpoints"
    return folder, [ends / "collections.csv", ends / "participants.csv", ends / "targets.csv"]


def _read_athcc_endpoints(path: Path) -> Any:
    from deixis.data.convert import convert_athcc

    return convert_athcc(path)


def _make_joints(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.sim.people import SyntheticPerson

    path = folder / "joints.json"
    path.write_text(json.dumps(SyntheticPerson().point_at(np.array([2.0, 0.3, 0.8])).to_dict(), indent=2))
    return path, [path]


def _read_joints(path: Path) -> Any:
    from deixis.resolve.io import read_joints_json

    return read_joints_json(path)


def _make_targets(folder: Path) -> tuple[Path, list[Path]]:
    path = folder / "targets.csv"
    path.write_text("id,x,y,z,label\n1,2.0,0.3,0.75,cup\n2,2.0,-0.2,0.75,bowl\n3,2.5,0.0,0.75,\n")
    return path, [path]


def _read_targets(path: Path) -> Any:
    from deixis.resolve.io import read_targets_csv

    return read_targets_csv(path)


def _cloud() -> tuple[Any, Any, Any]:
    rng = np.random.default_rng(0)
    points = np.concatenate(
        [rng.normal([1.0, 0.1, 0.8], 0.02, (6, 3)), rng.normal([1.0, -0.3, 0.8], 0.02, (6, 3))]
    )
    colors = rng.integers(0, 256, (12, 3)).astype(np.uint8)
    ids = np.repeat([1, 2], 6)
    return points, colors, ids


def _make_cloud(suffix: str, encoding: str) -> Callable[[Path], tuple[Path, list[Path]]]:
    def make(folder: Path) -> tuple[Path, list[Path]]:
        from deixis.perception.io import write_cloud

        points, colors, ids = _cloud()
        path = folder / f"objects{suffix}"
        write_cloud(path, points, colors, encoding=encoding, fields={"object": ids, "weight": ids * 0.5})  # type: ignore[arg-type]
        return path, [path]

    return make


def _read_cloud_objects(path: Path) -> Any:
    from deixis.perception.io import read_cloud, read_object_cloud

    problem = _check_cloud(read_cloud(path))
    if problem:
        raise AssertionError(problem)
    return read_object_cloud(path)


def _make_objects_npz(folder: Path) -> tuple[Path, list[Path]]:
    points, _, ids = _cloud()
    path = folder / "objects.npz"
    np.savez(path, points=points, ids=ids, names=np.array(["can", "cup"]), name_ids=np.array(["1", "2"]))
    return path, [path]


def _make_scene_npz(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.perception.objects import Scene

    points, _, _ = _cloud()
    path = folder / "scene.npz"
    Scene.from_groups(points, [0, 6, 12], ids=["obj0", "obj1"], labels=["cup", None]).save(path)
    return path, [path]


def _read_object_cloud(path: Path) -> Any:
    from deixis.perception.io import read_object_cloud

    return read_object_cloud(path)


def _make_intrinsics(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.perception.intrinsics import KINECT_V1, save_intrinsics

    path = folder / "camera.json"
    save_intrinsics(path, KINECT_V1)
    open3d = folder / "open3d.json"
    k = KINECT_V1.matrix.T.reshape(-1).tolist()  # Open3D's column-major form
    open3d.write_text(json.dumps({"width": 640, "height": 480, "intrinsic_matrix": k}))
    return folder, [path, open3d]


def _read_intrinsics(folder: Path) -> Any:
    from deixis.perception.intrinsics import load_intrinsics

    return load_intrinsics(folder / "camera.json"), load_intrinsics(folder / "open3d.json")


def _make_trials(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.data.trials import FILES, TrialsDataset, TrialsMeta, write_trials
    from deixis.sim.people import SyntheticPerson
    from deixis.skeleton.joints import Joint

    targets = {"T0": np.array([2.0, 0.5, 0.8]), "T1": np.array([2.0, -0.5, 0.8])}
    rows: dict[str, list[Any]] = {"subject": [], "trial": [], "t": [], "target": []}
    joints: dict[Joint, list[Any]] = {j: [] for j in (Joint.HEAD, Joint.RIGHT_ELBOW, Joint.RIGHT_HAND)}
    for s in range(2):
        person = SyntheticPerson(height=1.7 + 0.05 * s)
        for k, (tid, p) in enumerate(targets.items()):
            pose = person.point_at(p)
            for f in range(2):  # two frames per trial
                rows["subject"].append(f"s{s}")
                rows["trial"].append(str(k))
                rows["t"].append(k + 0.1 * f)
                rows["target"].append(tid)
                for j in joints:
                    joints[j].append(pose.joints[j])
    ds = TrialsDataset(
        np.array(rows["subject"]),
        np.array(rows["trial"]),
        np.array(rows["t"]),
        np.array(rows["target"]),
        {j: np.stack(v) for j, v in joints.items()},
        targets,
        TrialsMeta(source="simulated (fuzz)", subjects=("s0", "s1"), notes=("two frames per trial",)),
        {"T0": 0.05},
    )
    out = write_trials(ds, folder / "ds")
    return out, [out / name for name in FILES]


def _read_trials(path: Path) -> Any:
    from deixis.data.trials import read_trials

    return read_trials(path)


def _make_rgbd(folder: Path) -> tuple[Path, list[Path]]:
    from deixis.perception.cloud import write_color, write_depth
    from deixis.perception.intrinsics import Intrinsics, save_intrinsics

    (folder / "color").mkdir()
    (folder / "depth").mkdir()
    rng = np.random.default_rng(0)
    for i in range(2):
        write_color(folder / "color" / f"{i:05d}.png", rng.integers(0, 256, (6, 8, 3)).astype(np.uint8))
        write_depth(folder / "depth" / f"{i:05d}.png", rng.integers(500, 3000, (6, 8)).astype(np.uint16))
    save_intrinsics(folder / "meta.json", Intrinsics(10.0, 10.0, 3.5, 2.5, 8, 6))
    (folder / "times.csv").write_text("name,t\n00000,0.5\n00001,0.55\n")
    files = [
        folder / "times.csv",
        folder / "meta.json",
        folder / "depth" / "00001.png",
        folder / "color" / "00000.png",
    ]
    return folder, files


def _read_rgbd(folder: Path) -> Any:
    from deixis.rgbd.sources import open_rgbd

    return list(open_rgbd(folder).frames)


_PCD_LINES = (
    "COUNT 0 1 1 1 1 1", "COUNT -1 1 1 1 1 1", "COUNT 1_0 1 1 1 1 1", "FIELDS x y z x rgb object weight",
    "SIZE 4 4 4 4 4", "TYPE F F F F Q F", "POINTS -1", "POINTS 99999999999", "WIDTH 0", "HEIGHT -3",
    "DATA binary_compressed", "DATA ascii", "DATA binary", "FIELDS _ _ _ _ _ _", "SIZE 8 8 8 8 8 8",
    "HEIGHT", "WIDTH", "POINTS", "DATA", "FIELDS", "COUNT", "VERSION",
)  # fmt: skip
_PLY_LINES = (
    "property float x", "property float red", "element vertex -1", "element vertex 99999999999",
    "element vertex 1_2", "format binary_big_endian 1.0", "format ascii 1.0", "property list uchar int x",
    "element face 3", "comment organized -3 -4", "comment organized 4 3", "property uchar object",
    "element vertex", "property float", "property", "format", "element", "end_header", "element face 0",
    "property list uchar int vertex_indices",
)  # fmt: skip
_BAG_TOKENS = ("/tf", "tf2_msgs/msg/TFMessage", "head_1", "sqlite3", "mcap", "rosbag2_bagfile_information")


def _make_models(folder: Path) -> tuple[Path, list[Path]]:
    """One model file of each kind, fitted by the project's estimators on simulated trials."""
    from deixis.model import AngularErrorModel, load_model

    files = []
    angular = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    files.append(folder / "angular.json")
    angular.save(files[-1])
    trials = _fitted_family()
    for name, model in trials.items():
        files.append(folder / f"{name}.json")
        model.save(files[-1])
    for path in files:  # every seed file loads before it is mutated
        load_model(path)
    return folder, files


def _fitted_family() -> dict[str, Any]:
    """A directional, a fused and an adaptive model fitted on simulated people pointing at a grid."""
    import numpy as np

    from deixis.model import AdaptiveErrorModel, DirectionalErrorModel, FusedErrorModel
    from deixis.sim.people import SyntheticPerson

    rng = np.random.default_rng(0)
    targets = np.array([[2.0, y, z] for y in (-1.0, 0.0, 1.0) for z in (0.3, 1.0, 1.7)])
    poses, points, subjects = [], [], []
    for k, height in enumerate((1.6, 1.7, 1.8, 1.9)):
        person = SyntheticPerson(height=height)
        for target in targets:
            for _ in range(2):
                errors = {ray: tuple(rng.normal(0.0, 0.05, 2)) for ray in ("elbow-hand", "head-hand")}
                poses.append(person.point_at(target, errors=errors))  # type: ignore[arg-type]
                points.append(target)
                subjects.append(str(k))
    joints = {j: np.stack([pose.joints[j] for pose in poses]) for j in poses[0].joints}
    kwargs = {"up": np.array([0.0, 0.0, 1.0]), "arm": "right", "subjects": np.asarray(subjects)}
    out = {}
    for name, model in (
        ("directional", DirectionalErrorModel("head-hand", degree=1)),
        ("fused", FusedErrorModel(rays=("head-hand", "elbow-hand"))),
        ("adaptive", AdaptiveErrorModel(rays=("head-hand", "elbow-hand"), degree=1)),
    ):
        out[name] = model.fit(joints, np.asarray(points), **kwargs)
    return out


def _read_models(folder: Path) -> Any:
    from deixis.model import load_model

    return [load_model(path) for path in sorted(folder.glob("*.json"))]


def _make_params(folder: Path) -> tuple[Path, list[Path]]:
    path = folder / "params.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    domain: 42\n    ray: head-hand\n    d_thresh: 2.0\n"
        "    up: [0.0, 0.0, 1.0]\n    trigger: fired\n    json: true\n"
        "deixis:\n  ros__parameters:\n    hold_time: 0.5\n    ratio: 0.5\n    on_request: false\n",
        encoding="utf-8",
    )
    return path, [path]


def _read_params(path: Path) -> Any:
    from deixis.cli.ros import _run_parameters
    from deixis.ros.params import read_params_file

    return read_params_file(path, {k: spec for k, (_, spec) in _run_parameters().items()})


TARGETS = [
    Target(
        "skeleton-csv", _make_csv, _read_skeleton, _check_stream, ("# up: 0,0,0", "# up: 1e400,0,1", "t,t")
    ),
    Target("skeleton-jsonl", _make_jsonl, _read_skeleton, _check_stream, ('"up": [0, 0]', '"t": true')),
    Target("azure-kinect-json", _make_azure, _read_skeleton, _check_stream, ('"body_id": {}', '"bodies": 3')),
    Target("ros2-bag-sqlite3", _make_bag(2, "sqlite3", False), _read_skeleton, _check_stream, _BAG_TOKENS),
    Target("ros2-mcap", _make_bag(2, "mcap", True), _read_skeleton, _check_stream, _BAG_TOKENS),
    Target("ros1-bag", _make_bag(1, "sqlite3", False), _read_skeleton, _check_stream, _BAG_TOKENS),
    Target(
        "athcc-trajectory", _make_athcc_trajectory, _read_skeleton, _check_stream, ("time,time", "pid,pid")
    ),
    Target("athcc-endpoints", _make_athcc_endpoints, _read_athcc_endpoints, tokens=("1,1,", "pid,pid")),
    Target("joints-json", _make_joints, _read_joints, tokens=('"up": [0, 0, 0]', '"up": null')),
    Target("targets-csv", _make_targets, _read_targets, _check_candidates, ("id,x,y,z,x", "1,1,1,1,")),
    Target("ply-ascii", _make_cloud(".ply", "ascii"), _read_cloud_objects, _check_objects, _PLY_LINES),
    Target("ply-binary", _make_cloud(".ply", "binary"), _read_cloud_objects, _check_objects, _PLY_LINES),
    Target("pcd-ascii", _make_cloud(".pcd", "ascii"), _read_cloud_objects, _check_objects, _PCD_LINES),
    Target("pcd-binary", _make_cloud(".pcd", "binary"), _read_cloud_objects, _check_objects, _PCD_LINES),
    Target("objects-npz", _make_objects_npz, _read_object_cloud, _check_objects, ("points.npy", "ids.npy")),
    Target("scene-npz", _make_scene_npz, _read_object_cloud, _check_objects, ("ids.npy", "<f4", "'shape'")),
    Target("intrinsics-json", _make_intrinsics, _read_intrinsics, tokens=('"width": NaN', '"fx": 0')),
    Target("trials-dataset", _make_trials, _read_trials, tokens=("subject,subject", '"up": [0, 0, 1e400]')),
    Target("rgbd-folder", _make_rgbd, _read_rgbd, tokens=("IHDR", "IEND", "name,t", "00001")),
    Target(
        "model-json",
        _make_models,
        _read_models,
        tokens=('"kind": "fused"', '"std_deg": [0, 0]', '"mean_deg": [1e400, 0]', '"covariance": [[1]]'),
    ),
    Target(
        "ros-params-yaml",
        _make_params,
        _read_params,
        tokens=("ros__parameters:", "&a [*a]", "!!python/object:os.system", "domain: 1e400", "- - - -"),
    ),
]

# -- mutations ----------------------------------------------------------------------------------------
HOSTILE = (
    "1" + "0" * 400, "-" + "9" * 309, "1e400", "-1e400", "1e200", "NaN", "nan", "Infinity", "-inf",
    "[" * 70 + "]" * 70, "{\"a\":" * 70 + "1" + "}" * 70, "\ufeff", "[bold red]x[/]", "[/]", "0_277414",
    "１２", "٣", "\x00", "\xff\xfe", "\r", "\n", ",,,,", '"', "'", "\\", "-1", "0", "", " ", "true", "null",
    "9223372036854775808", "4294967296", "1e-400", "0x10", "∞", "\u2028", "#", "é",
)  # fmt: skip


@dataclass
class Input:
    """One mutated input: which file, what was done, and the bytes (or None: a folder in its place)."""

    file: Path
    data: bytes | None
    steps: list[str] = field(default_factory=list)


def _numbers(text: bytes) -> list[re.Match[bytes]]:
    return list(re.finditer(rb"-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?", text))


def _mutate(data: bytes, rng: random.Random, tokens: tuple[str, ...]) -> tuple[bytes | None, str]:
    """One mutation of ``data``; None means "a folder instead of the file"."""
    n = len(data)
    kind = rng.choices(
        ["flip", "bytes", "truncate", "duplicate", "delete", "line-dup", "line-swap", "line-hostile",
         "insert", "number", "bom", "empty", "garbage", "folder", "repeat"],
        weights=[14, 8, 8, 6, 6, 8, 4, 8, 12, 14, 2, 1, 2, 1, 2],
    )[0]  # fmt: skip
    pos = rng.randrange(n + 1) if n else 0
    if kind == "flip" and n:
        out = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(n)
            out[i] ^= 1 << rng.randrange(8)
        return bytes(out), "bit flips"
    if kind == "bytes" and n:
        out = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            out[rng.randrange(n)] = rng.randrange(256)
        return bytes(out), "bytes overwritten"
    if kind == "truncate":
        return data[:pos], f"truncated at {pos}"
    if kind == "duplicate" and n:
        a = rng.randrange(n)
        b = min(n, a + rng.randint(1, 64))
        return data[:pos] + data[a:b] + data[pos:], f"slice {a}:{b} copied to {pos}"
    if kind == "delete" and n:
        a = rng.randrange(n)
        b = min(n, a + rng.randint(1, 64))
        return data[:a] + data[b:], f"slice {a}:{b} deleted"
    lines = data.split(b"\n")
    if kind == "line-dup" and len(lines) > 1:
        i = rng.randrange(min(len(lines), 40))  # the header is near the top
        lines.insert(i, lines[i])
        return b"\n".join(lines), f"line {i + 1} duplicated"
    if kind == "line-swap" and len(lines) > 2:
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines), f"lines {i + 1} and {j + 1} swapped"
    if kind == "line-hostile" and tokens and len(lines) > 1:
        i = rng.randrange(min(len(lines), 40))
        token = rng.choice(tokens)
        if rng.random() < 0.5:
            lines[i] = token.encode()
        else:
            lines.insert(i, token.encode())
        return b"\n".join(lines), f"line {i + 1}: {token!r}"
    if kind == "number":
        found = _numbers(data)
        if found:
            m = rng.choice(found)
            token = rng.choice(HOSTILE)
            return data[: m.start()] + token.encode() + data[
                m.end() :
            ], f"number at {m.start()} -> {token[:20]!r}"
    if kind == "bom":
        return b"\xef\xbb\xbf" + data, "byte-order mark"
    if kind == "empty":
        return b"", "empty"
    if kind == "garbage":
        size = rng.choice([1, 7, 64, 1000])
        return bytes(rng.randrange(256) for _ in range(size)), f"{size} random bytes"
    if kind == "folder":
        return None, "a folder in place of the file"
    if kind == "repeat" and n:
        return data * 2, "file twice over"
    token = rng.choice(HOSTILE + tokens)
    return data[:pos] + token.encode() + data[pos:], f"{token[:20]!r} inserted at {pos}"


def _inputs(files: list[Path], originals: dict[Path, bytes], rng: random.Random, target: Target) -> Input:
    file = rng.choice(files)
    data: bytes | None = originals[file]
    steps = []
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        assert data is not None
        data, step = _mutate(data, rng, target.tokens)
        steps.append(step)
        if data is None:
            break
    return Input(file, data, steps)


# -- running ------------------------------------------------------------------------------------------
class Timeout(BaseException):
    """The input took longer than the limit."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise Timeout


@contextlib.contextmanager
def _applied(item: Input, original: bytes) -> Iterator[None]:
    if item.data is None:
        item.file.unlink()
        item.file.mkdir()
    else:
        item.file.write_bytes(item.data)
    try:
        yield
    finally:
        if item.file.is_dir():
            shutil.rmtree(item.file)
        item.file.write_bytes(original)


def _place(tb: Any) -> tuple[str, str]:
    """The innermost frame of a traceback, and the innermost frame in deixis (``file:line``)."""
    frames = traceback.extract_tb(tb)

    def name(f: traceback.FrameSummary) -> str:
        path = Path(f.filename)
        for base in (ROOT / "src", Path(np.__file__).parents[1]):
            with contextlib.suppress(ValueError):
                return f"{path.relative_to(base)}:{f.lineno}"
        return f"{path.name}:{f.lineno}"

    inner = name(frames[-1]) if frames else "?"
    ours = next(
        (name(f) for f in reversed(frames) if "/deixis/" in f.filename and "scripts" not in f.filename), "?"
    )
    return inner, ours


@dataclass
class Tally:
    """How one reader's mutated inputs ended: counts, seconds, and the foreign exceptions by place."""

    inputs: int = 0
    accepted: int = 0
    deixis: int = 0
    foreign: int = 0
    seconds: float = 0.0
    places: Counter[tuple[str, str, str]] = field(default_factory=Counter)
    examples: dict[tuple[str, str, str], str] = field(default_factory=dict)


def run_target(target: Target, n: int, seed: int, workdir: Path, timeout: float, keep: Path | None) -> Tally:
    """Read ``n`` mutated copies of ``target``'s valid files (seeded by ``seed``) and count how each ended."""
    folder = workdir / target.name
    folder.mkdir()
    path, files = target.make(folder)
    originals = {f: f.read_bytes() for f in files}
    target.read(path)  # the seed must read
    rng = random.Random(f"{seed}:{target.name}")
    tally = Tally()
    start = time.perf_counter()
    for i in range(n):
        item = _inputs(files, originals, rng, target)
        tally.inputs += 1
        with _applied(item, originals[item.file]):
            key = None
            try:
                signal.setitimer(signal.ITIMER_REAL, timeout)
                with warnings.catch_warnings():
                    warnings.simplefilter("error")
                    result = target.read(path)
                signal.setitimer(signal.ITIMER_REAL, 0)
                problem = target.check(result)
                if problem is None:
                    tally.accepted += 1
                else:
                    key = ("accepted a wrong result", problem[:80], "")
            except DeixisError:
                signal.setitimer(signal.ITIMER_REAL, 0)
                tally.deixis += 1
            except Timeout:
                key = ("Timeout", f"more than {timeout:g} s", "")
            except Exception as err:  # the bugs this campaign is looking for
                signal.setitimer(signal.ITIMER_REAL, 0)
                inner, ours = _place(err.__traceback__)
                key = (type(err).__name__, inner, ours)
            if key is not None:
                tally.foreign += 1
                tally.places[key] += 1
                if key not in tally.examples:
                    tally.examples[key] = f"input {i}: {item.file.name}: {', '.join(item.steps)}"
                    if keep is not None:
                        dest = keep / target.name / f"{len(tally.examples):03d}-{item.file.name}"
                        dest.parent.mkdir(parents=True, exist_ok=True)
                        if item.data is not None:
                            dest.write_bytes(item.data)
    tally.seconds = time.perf_counter() - start
    return tally


def main(argv: list[str] | None = None) -> int:
    """Run the campaign on every reader (or the ``--only`` ones) and print the table; 1 if any was foreign."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1000, help="mutated inputs per reader")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="*", default=None, help="only these readers (names as printed)")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds one input may take")
    parser.add_argument("--keep", type=Path, default=None, help="save the first input of each foreign place")
    args = parser.parse_args(argv)
    targets = [t for t in TARGETS if args.only is None or t.name in args.only]
    if args.only and len(targets) != len(args.only):
        parser.error(f"unknown reader in {args.only}; the readers: {', '.join(t.name for t in TARGETS)}")
    signal.signal(signal.SIGALRM, _alarm)
    base = Path("/dev/shm") if Path("/dev/shm").is_dir() and os.access("/dev/shm", os.W_OK) else None
    results: list[tuple[Target, Tally]] = []
    with tempfile.TemporaryDirectory(prefix="deixis-fuzz-", dir=base) as tmp:
        for target in targets:
            tally = run_target(target, args.n, args.seed, Path(tmp), args.timeout, args.keep)
            results.append((target, tally))
            print(
                f"  {target.name}: {tally.inputs} inputs, {tally.foreign} foreign ({tally.seconds:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    print(f"fuzz_readers.py --n {args.n} --seed {args.seed}: mutated inputs per reader, and how each ended\n")
    print("| reader | inputs | accepted | DeixisError | foreign | distinct foreign places |")
    print("|---|---:|---:|---:|---:|---:|")
    total = Tally()
    for target, t in results:
        print(f"| {target.name} | {t.inputs} | {t.accepted} | {t.deixis} | {t.foreign} | {len(t.places)} |")
        total.inputs += t.inputs
        total.accepted += t.accepted
        total.deixis += t.deixis
        total.foreign += t.foreign
        total.places.update(t.places)
    t = total
    print(f"| **all** | {t.inputs} | {t.accepted} | {t.deixis} | {t.foreign} | {len(t.places)} |")
    for target, t in results:
        if not t.places:
            continue
        print(f"\n{target.name}: foreign exceptions by place (exception, raised at, innermost deixis frame)")
        for (kind, inner, ours), count in t.places.most_common():
            print(
                f"  {count:6d}  {kind}  at {inner}  (deixis: {ours})  e.g. {t.examples[(kind, inner, ours)]}"
            )
    return 1 if total.foreign else 0


if __name__ == "__main__":
    sys.exit(main())
