"""Skeleton TF frames in ROS 1 and ROS 2 bags (sqlite3, MCAP): round trips via rosbags' writers, bad bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.gesture.recognizer import GestureRecognizer
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import detect_format, read_skeleton
from deixis.skeleton.readers.rosbag import read_rosbag, write_tf_bag
from deixis.skeleton.stream import SkeletonStream, Track

BAGS = [(1, "sqlite3", "rec.bag"), (2, "sqlite3", "rec2"), (2, "mcap", "rec_mcap")]


def _stream(start: float = 1.7e9) -> SkeletonStream:
    a, _ = scripted_stream(pointing_script((2.0, 0.6, 0.9)), rate=30, start=start, person_id="1")
    b, _ = scripted_stream([Segment("rest", 3.0)], rate=30, start=start + 0.01, person_id="2")
    return SkeletonStream((a.tracks[0], b.tracks[0]), frame="openni_depth_frame")


def _check_same(a: SkeletonStream, b: SkeletonStream, joints: set[Joint]) -> None:
    assert set(a.people) == set(b.people)
    assert b.frame == a.frame
    for ta in a.tracks:
        tb = b.track(ta.person)
        assert np.allclose(ta.time, tb.time, rtol=0, atol=1e-6)
        assert set(tb.joints) == joints & set(ta.joints)
        for j in tb.joints:
            assert np.allclose(ta.joint(j), tb.joint(j), atol=1e-12)


@pytest.mark.parametrize(("version", "storage", "name"), BAGS)
def test_round_trip(tmp_path: Path, version: int, storage: str, name: str) -> None:
    s = _stream()
    path = tmp_path / name
    write_tf_bag(s, path, version=version, storage=storage)  # type: ignore[arg-type]
    assert detect_format(path) == "rosbag"
    got = read_skeleton(path)
    nite = {
        Joint.HEAD,
        Joint.NECK,
        Joint.TORSO,
        *(
            Joint(f"{s}_{p}")
            for s in ("left", "right")
            for p in ("shoulder", "elbow", "hand", "hip", "knee", "foot")
        ),
    }
    _check_same(s, got, nite)


@pytest.mark.parametrize("suffix", [".db3", ".mcap"])
def test_a_single_storage_file_reads_too(tmp_path: Path, suffix: str) -> None:
    s = _stream()
    folder = tmp_path / "bag"
    write_tf_bag(
        s, folder, storage="mcap" if suffix == ".mcap" else "sqlite3", names="deixis", per_joint=False
    )
    (file,) = folder.glob(f"*{suffix}")
    got = read_skeleton(file, tracker="deixis")
    _check_same(s, got, set(Joint))


def test_nite_mirroring_flag(tmp_path: Path) -> None:
    s = _stream()
    path = tmp_path / "m.bag"
    write_tf_bag(s, path, version=1, mirrored=True)  # NITE naming: left_hand_1 is the right hand
    right = s.track("1").joint(Joint.RIGHT_HAND)
    assert np.allclose(read_rosbag(path).track("1").joint(Joint.RIGHT_HAND), right)
    swapped = read_rosbag(path, mirrored=False).track("1")
    assert np.allclose(swapped.joint(Joint.LEFT_HAND), right)


def test_a_gesture_from_a_bag(tmp_path: Path) -> None:
    path = tmp_path / "g"
    write_tf_bag(_stream(), path, storage="mcap")
    gestures = GestureRecognizer().detect(read_skeleton(path))
    assert [(g.person, g.arm) for g in gestures] == [("1", "right")]
    assert abs(gestures[0].onset - (1.7e9 + 2.0)) < 0.3


def _write_raw(path: Path, transforms: list[tuple[float, str, str, tuple[float, float, float]]]) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8) as w:
        conn = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=store)
        for t, parent, child, xyz in transforms:
            ns = round(t * 1e9)
            tf = T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                    frame_id=parent,
                ),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            )
            msg = T["tf2_msgs/msg/TFMessage"](transforms=[tf])
            w.write(conn, ns, store.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


def test_robot_frames_are_skipped_and_frames_grouped(tmp_path: Path) -> None:
    path = tmp_path / "mixed"
    rows = []
    for k in range(3):
        t = 10.0 + k / 30
        rows += [(t, "base_link", "camera_link", (0.1, 0.0, 1.0))]
        rows += [
            (t + 0.0002 * i, "openni_depth_frame", f"{n}_3", (1.0 + k, 0.1 * i, 1.0))
            for i, n in enumerate(("head", "left_hand", "right_hand", "torso"))
        ]
        rows += [(t + 0.001, "openni_depth_frame", "head", (9.0, 9.0, 9.0))]  # default-user copy: skipped
    _write_raw(path, rows)
    s = read_rosbag(path)
    tr = s.track("3")
    assert s.frame == "openni_depth_frame" and len(tr) == 3
    assert tr.time.tolist() == pytest.approx([10.0, 10.0 + 1 / 30, 10.0 + 2 / 30])
    assert tr.joint(Joint.HEAD)[:, 0].tolist() == pytest.approx([1.0, 2.0, 3.0])
    assert tr.joint(Joint.RIGHT_HAND)[0].tolist() == pytest.approx([1.0, 0.1, 1.0])  # NITE left = right


def test_a_bag_without_skeletons(tmp_path: Path) -> None:
    path = tmp_path / "robot"
    _write_raw(path, [(1.0, "base_link", "camera_link", (0.0, 0.0, 1.0))])
    with pytest.raises(DataFormatError, match=r"no skeleton TF frames.*camera_link") as err:
        read_rosbag(path)
    assert str(err.value).startswith(str(path))
    with pytest.raises(DataFormatError, match="no topic '/other'"):
        read_rosbag(path, topic="/other")


def test_two_parent_frames_are_an_error(tmp_path: Path) -> None:
    path = tmp_path / "parents"
    _write_raw(
        path, [(1.0, "a_frame", "head_1", (0.0, 0.0, 1.0)), (1.1, "b_frame", "head_1", (0.0, 0.0, 1.0))]
    )
    with pytest.raises(DataFormatError, match="several parents"):
        read_rosbag(path)


@pytest.mark.parametrize(("version", "name"), [(1, "t.bag"), (2, "t2")])
def test_truncated_bag(tmp_path: Path, version: int, name: str) -> None:
    path = tmp_path / name
    write_tf_bag(_stream(), path, version=version, storage="mcap")  # type: ignore[arg-type]
    target = path if version == 1 else next(path.glob("*.mcap"))
    data = target.read_bytes()
    target.write_bytes(data[: len(data) // 3])
    with pytest.raises(DataFormatError) as err:
        read_skeleton(path)
    assert str(err.value).startswith(str(path))


def test_writer_refuses_bad_input(tmp_path: Path) -> None:
    t = Track("alice", [0.0], (Joint.HEAD,), np.zeros((1, 1, 3)))
    with pytest.raises(InputError, match="whole number"):
        write_tf_bag(SkeletonStream((t,)), tmp_path / "x")
    (tmp_path / "y").mkdir()
    with pytest.raises(InputError, match="exists"):
        write_tf_bag(_stream(), tmp_path / "y")
    with pytest.raises(DataFormatError, match="no such file"):
        read_rosbag(tmp_path / "missing.bag")
