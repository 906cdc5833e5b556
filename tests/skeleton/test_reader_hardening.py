"""Skeleton readers on hostile input: each class of issue 8 as a named test, and mutated files (Hypothesis)
that may only be read or refused with a DeixisError."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from deixis.errors import DataFormatError
from deixis.gesture.synthetic import Segment, scripted_stream
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import read_skeleton, write_skeleton
from deixis.skeleton.readers.athcc import read_athcc, read_endpoints
from deixis.skeleton.readers.csv import read_csv, write_csv
from deixis.skeleton.readers.jsonl import read_jsonl, write_jsonl
from deixis.skeleton.readers.rosbag import read_rosbag, write_tf_bag
from deixis.skeleton.stream import SkeletonStream

from strategies import mutated, read_or_refuse

HEADER = "t,person,head_x,head_y,head_z\n"
FUNCTION_SCOPED = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


def _stream(people: int = 2) -> SkeletonStream:
    tracks = []
    for k in range(people):
        script = [Segment("rest", 0.1), Segment("point", 0.1, target=(2.0, 0.5 - k, 0.8))]
        stream, _ = scripted_stream(script, rate=30, start=5.0 + 0.01 * k, person_id=str(k + 1))
        tracks.append(stream.tracks[0])
    return SkeletonStream(tuple(tracks), frame="openni_depth_frame")


def _refused(path: Path, match: str, read=read_skeleton) -> DataFormatError:  # type: ignore[no-untyped-def]
    with pytest.raises(DataFormatError, match=match) as err:
        read(path)
    assert str(err.value).startswith(str(path)), err.value
    return err.value


# -- JSON: huge integers and deep nesting ----------------------------------------------------------------
def test_jsonl_time_too_large_for_a_float(tmp_path: Path) -> None:
    path = tmp_path / "big.jsonl"
    path.write_text('{"t": 1' + "0" * 400 + ', "people": {}}\n')
    _refused(path, "line 1: an integer of 401 digits is out of range")


def test_jsonl_309_digits_do_not_escape_as_overflow(tmp_path: Path) -> None:
    path = tmp_path / "big.jsonl"
    path.write_text('{"t": ' + "9" * 309 + ', "people": {}}\n')
    _refused(path, "out of range")


def test_jsonl_deep_nesting(tmp_path: Path) -> None:
    path = tmp_path / "deep.jsonl"
    path.write_text('{"t": 0, "people": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
    _refused(path, "nested deeper than 64")


def test_azure_kinect_huge_integer_and_nesting(tmp_path: Path) -> None:
    path = tmp_path / "body.json"
    path.write_text('{"frames": [{"timestamp_usec": 1' + "0" * 400 + ', "bodies": []}]}')
    _refused(path, "out of range")
    path.write_text('{"frames": ' + "[" * 5000 + "]" * 5000 + "}")
    _refused(path, "nested deeper")


def test_azure_kinect_timestamp_beyond_the_time_bound(tmp_path: Path) -> None:
    path = tmp_path / "body.json"
    doc = {"frames": [{"timestamp_usec": 10**300, "bodies": [{"joint_positions": [[0, 0, 1000]] * 32}]}]}
    path.write_text(json.dumps(doc))
    _refused(path, r"frame index 0: time 1e\+294 is not a number of seconds within ±1e10 s")


# -- numbers: underscores, 1e400, magnitudes --------------------------------------------------------------
def test_csv_number_with_an_underscore_is_not_277_km(tmp_path: Path) -> None:
    path = tmp_path / "u.csv"
    path.write_text(HEADER + "0,1,0_277414,0,1\n")
    _refused(path, r"line 2, column 3 'head_x': not a number: '0_277414'")


@pytest.mark.parametrize("cell", ["1e400", "１２", "0x10", "inf"])
def test_csv_numbers_python_would_take(tmp_path: Path, cell: str) -> None:
    path = tmp_path / "n.csv"
    path.write_text(HEADER + f"0,1,{cell},0,1\n")
    _refused(path, "line 2")


def test_csv_absurd_coordinate_names_the_line_and_joint(tmp_path: Path) -> None:
    path = tmp_path / "far.csv"
    path.write_text(HEADER + "0,1,0,0,1\n1,1,1e200,0,1\n")
    _refused(path, r"line 3: joint 'head': x = 1e\+200 m is beyond the ±1,000,000 m")


def test_jsonl_absurd_coordinate(tmp_path: Path) -> None:
    path = tmp_path / "far.jsonl"
    path.write_text('{"t": 0, "people": {"1": {"head": [0, 2e6, 1]}}}\n')
    _refused(path, r"line 1: joint 'head': y = 2000000.0 m is beyond")


def test_csv_time_beyond_the_bound(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "1e300,1,0,0,1\n-1e300,2,0,0,1\n")
    _refused(path, r"line 2: time 1e\+300")


def test_csv_up_with_huge_values(tmp_path: Path) -> None:
    path = tmp_path / "up.csv"
    path.write_text("# up: 1e200,1e200,0\n" + HEADER + "0,1,0,0,1\n")
    _refused(path, "'# up:': expected three numbers")


# -- text: byte-order marks, binary files, folders --------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_a_byte_order_mark_is_accepted(tmp_path: Path, suffix: str) -> None:
    stream = _stream()
    plain = tmp_path / f"plain{suffix}"
    write_skeleton(stream, plain)
    bom = tmp_path / f"bom{suffix}"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = read_skeleton(plain), read_skeleton(bom)
    assert a.people == b.people and a.frame == b.frame
    for ta, tb in zip(a.tracks, b.tracks, strict=True):
        assert np.array_equal(ta.positions, tb.positions, equal_nan=True)


def test_binary_file_and_folder(tmp_path: Path) -> None:
    path = tmp_path / "bin.csv"
    path.write_bytes(b"t,person\n\xff\xfe\x00\x81")
    _refused(path, "not UTF-8 text")
    folder = tmp_path / "rec.jsonl"
    folder.mkdir()
    with pytest.raises(DataFormatError, match="is a folder"):
        read_jsonl(folder)


def test_json_line_with_a_line_separator_inside_a_string(tmp_path: Path) -> None:
    # U+2028 is valid inside a JSON string; str.splitlines() would cut the line there.
    path = tmp_path / "ls.jsonl"
    path.write_text('{"t": 0, "people": {"a\u2028b": {"head": [0, 0, 1]}}}\n', encoding="utf-8")
    assert read_jsonl(path).people == ("a\u2028b",)


def test_jsonl_joint_given_twice_through_a_tracker_map(tmp_path: Path) -> None:
    path = tmp_path / "twice.jsonl"
    path.write_text('{"t": 0, "people": {"1": {"HandRight": [0, 0, 1], "right_hand": [1, 1, 1]}}}\n')
    _refused(path, "joint 'right_hand' given twice", lambda p: read_jsonl(p, tracker="kinect_v2"))


# -- grouping rows: many people, linear time ----------------------------------------------------------------
def test_many_person_ids_group_right(tmp_path: Path) -> None:
    # 3000 people, rows interleaved: each person's rows must land in its own track, in order.
    n = 3000
    rows = [f"{t},{p},{p},{t},1" for t in (0, 1) for p in range(n)]
    path = tmp_path / "crowd.csv"
    path.write_text(HEADER + "\n".join(rows) + "\n")
    stream = read_csv(path)
    assert stream.people == tuple(str(p) for p in range(n))
    tr = stream.track("1234")
    assert tr.time.tolist() == [0.0, 1.0]
    assert tr.joint(Joint.HEAD)[:, :2].tolist() == [[1234.0, 0.0], [1234.0, 1.0]]


# -- writers ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["rec.csv", "rec.jsonl"])
def test_write_skeleton_makes_files_others_can_read(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    write_skeleton(_stream(), path)
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
    assert not list(tmp_path.glob(".*.tmp"))


# -- ROS bags ---------------------------------------------------------------------------------------------
def _tf_bag(path: Path, xyz: tuple[float, float, float], child: str = "head_1") -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    with Writer(path, version=8) as w:
        conn = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=store)
        tf = T["geometry_msgs/msg/TransformStamped"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="openni_depth_frame"
            ),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        msg = T["tf2_msgs/msg/TFMessage"](transforms=[tf])
        w.write(conn, 10**9, store.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


@pytest.mark.parametrize("xyz", [(float("nan"), 0.0, 1.0), (1e200, 0.0, 1.0), (0.0, float("inf"), 0.0)])
def test_a_tf_translation_that_is_no_position(tmp_path: Path, xyz: tuple[float, float, float]) -> None:
    path = tmp_path / "bad"
    _tf_bag(path, xyz)
    err = _refused(path, r"message 0 on /tf, transform 0 \('head_1'\): translation .* is not a position")
    assert "head_1" in str(err)


def test_a_damaged_mcap_length_field_is_one_error(tmp_path: Path) -> None:
    # A record length rewritten to 2**62: rosbags asks for exabytes; that is a damaged bag, not a crash.
    path = tmp_path / "rec"
    write_tf_bag(_stream(1), path, storage="mcap")
    (mcap,) = path.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    data[9 : 9 + 8] = (2**62).to_bytes(8, "little")  # the first record's length, after magic and opcode
    mcap.write_bytes(bytes(data))
    _refused(mcap, "ROS bag")


# -- mutated files: read, or refused with a DeixisError -----------------------------------------------------
def _seed(tmp_path_factory: pytest.TempPathFactory, suffix: str) -> bytes:
    folder = tmp_path_factory.mktemp("seed")
    path = folder / f"rec{suffix}"
    (write_csv if suffix == ".csv" else write_jsonl)(_stream(), path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    return {s: _seed(tmp_path_factory, s) for s in (".csv", ".jsonl")}


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("suffix", [".csv", ".jsonl"])
def test_mutated_csv_and_jsonl_are_read_or_refused(
    tmp_path: Path, seeds: dict[str, bytes], suffix: str
) -> None:
    @settings(max_examples=60, deadline=None, suppress_health_check=FUNCTION_SCOPED)
    @given(data=mutated(seeds[suffix]))
    def check(data: bytes) -> None:
        stream = read_or_refuse(read_skeleton, _write(tmp_path, f"m{suffix}", data))
        if stream is not None:
            for tr in stream.tracks:
                assert not np.any(np.isinf(tr.positions))

    check()


def test_mutated_ros_bags_are_read_or_refused(tmp_path: Path) -> None:
    seed = tmp_path / "seed.bag"
    write_tf_bag(_stream(1), seed, version=1)
    data = seed.read_bytes()

    @settings(max_examples=30, deadline=None, suppress_health_check=FUNCTION_SCOPED)
    @given(mutated_data=mutated(data, ("/tf", "head_1")))
    def check(mutated_data: bytes) -> None:
        read_or_refuse(read_rosbag, _write(tmp_path, "m.bag", mutated_data))

    check()


# -- ATHCC files -----------------------------------------------------------------------------------------
def _athcc(root: Path, rows: str | None = None) -> Path:
    header = "time," + ",".join(
        f"{m}.{a}"
        for m in ("indexfinger", "hand", "forearm", "upperarm", "rightShoulder", "hmd", "leftShoulder")
        for a in "XYZ"
    )
    row = "0.0," + ",".join(["0.1", "1.2", "0.3"] * 7)
    (root / "raw_data" / "1").mkdir(parents=True)
    (root / "endpoints").mkdir()
    trajectory = root / "raw_data" / "1" / "collection_1.csv"
    second = "0.02," + ",".join(["0.1", "1.2", "0.4"] * 7)
    trajectory.write_text(header + "\n" + (rows if rows is not None else row + "\n" + second + "\n"))
    (root / "endpoints" / "participants.csv").write_text(
        "pid,handedness,height,forearmLength,forearmMarkerDist,indexFingerLength,upperarmLength\n"
        "1,right,1.75,0.26,0.12,0.08,0.30\n"
    )
    (root / "endpoints" / "targets.csv").write_text("pid,cid,target.X,target.Y,target.Z\n1,1,-0.5,0.8,2.0\n")
    header_pc = "pid,cid," + header
    (root / "endpoints" / "collections.csv").write_text(f"{header_pc}\n1,1,{row}\n")
    return trajectory


def test_athcc_known_answer(tmp_path: Path) -> None:
    stream = read_athcc(_athcc(tmp_path))
    tr = stream.track("1")
    assert tr.time.tolist() == [0.0, 0.02]
    # Unity (x right, y up, z forward) -> REP 103 (x forward, y left, z up): (z, -x, y).
    assert tr.joint(Joint.HEAD)[0].tolist() == pytest.approx([0.3, -0.1, 1.2])
    ends = read_endpoints(tmp_path)
    assert ends.pid.tolist() == [1] and ends.cid.tolist() == [1] and ends.time.tolist() == [0.0]
    assert ends.targets[0].tolist() == pytest.approx([2.0, 0.5, 0.8])


def test_athcc_short_row(tmp_path: Path) -> None:
    path = _athcc(tmp_path, "0.0,1,2\n")
    _refused(path, r"collection_1\.csv: line 2: expected 22 fields as in the header, got 3")


def test_athcc_header_only_file(tmp_path: Path) -> None:
    path = _athcc(tmp_path, "")
    _refused(path, "no data rows, only a header")


def test_athcc_endpoints_short_row_and_header_only(tmp_path: Path) -> None:
    _athcc(tmp_path)
    collections = tmp_path / "endpoints" / "collections.csv"
    header = collections.read_text().splitlines()[0]
    collections.write_text(header + "\n1,1,0\n")
    with pytest.raises(DataFormatError, match=r"collections\.csv: line 2: expected 24 fields"):
        read_endpoints(tmp_path)
    collections.write_text(header + "\n")
    with pytest.raises(DataFormatError, match=r"collections\.csv: no data rows"):
        read_endpoints(tmp_path)
    (tmp_path / "endpoints" / "targets.csv").write_text("pid,cid,target.X,target.Y,target.Z\n1,1,0_5,0,0\n")
    with pytest.raises(DataFormatError, match=r"targets\.csv: line 2, column 3 'target\.X': not a number"):
        read_endpoints(tmp_path)


@pytest.mark.parametrize(("version", "name"), [(1, "out.bag"), (2, "out")])
def test_write_tf_bag_appears_whole(tmp_path: Path, version: int, name: str, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import deixis.skeleton.readers.rosbag as rosbag_module

    write_tf_bag(_stream(1), tmp_path / name, version=version)  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no scratch folder left behind
    assert read_rosbag(tmp_path / name).people == ("1",)

    def interrupted(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise KeyboardInterrupt

    monkeypatch.setattr(rosbag_module, "atomic_file" if version == 1 else "staged_directory", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_tf_bag(_stream(1), tmp_path / f"second{name}", version=version)  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
