"""What ``deixis resolve`` reads: joints JSON and targets CSV. Round trips, hostile files, mutations."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deixis.errors import DataFormatError
from deixis.resolve.io import read_joints_json, read_targets_csv
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint

from strategies import mutated, read_or_refuse, vectors

TARGETS = "id,x,y,z,label\n1,2.0,0.3,0.75,cup\n2,2.0,-0.2,0.75,bowl\n"
SLOW_OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


def _refused(path: Path, read, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(DataFormatError, match=match) as err:
        read(path)
    assert str(err.value).startswith(str(path)), err.value


# -- round trips ------------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None, suppress_health_check=SLOW_OK)
@given(
    positions=st.lists(vectors, min_size=1, max_size=4),
    up=st.sampled_from([None, (0.0, 0.0, 1.0), (0, -1, 0)]),
)
def test_joints_json_round_trip(tmp_path: Path, positions: list[np.ndarray], up: tuple | None) -> None:  # type: ignore[type-arg]
    names = [Joint.HEAD, Joint.RIGHT_ELBOW, Joint.RIGHT_HAND, Joint.LEFT_WRIST][: len(positions)]
    data: dict[str, object] = {j.value: p.tolist() for j, p in zip(names, positions, strict=True)}
    if up is not None:
        data["up"] = list(up)
    path = tmp_path / "joints.json"
    path.write_text(json.dumps(data))
    pose = read_joints_json(path)
    for j, p in zip(names, positions, strict=True):
        assert pose.joints[j].tolist() == p.tolist()
    assert np.allclose(pose.up, np.asarray(up or (0, 0, 1)) / np.linalg.norm(up or (0, 0, 1)))


@settings(max_examples=40, deadline=None, suppress_health_check=SLOW_OK)
@given(points=st.lists(vectors, min_size=1, max_size=6), labels=st.booleans())
def test_targets_csv_round_trip(tmp_path: Path, points: list[np.ndarray], labels: bool) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["id", "x", "y", "z", *(["label"] if labels else [])])
    for i, p in enumerate(points):
        writer.writerow([f"t{i}", *(repr(float(v)) for v in p), *([f"thing {i}"] if labels else [])])
    path = tmp_path / "targets.csv"
    path.write_text(buf.getvalue())
    cands = read_targets_csv(path)
    assert cands.ids == tuple(f"t{i}" for i in range(len(points)))
    assert np.array_equal(cands.points, np.stack(points))
    assert cands.labels == tuple(f"thing {i}" if labels else None for i in range(len(points)))


# -- hostile files (issue 8) ------------------------------------------------------------------------------
def test_joints_json_integer_too_large_for_a_float(tmp_path: Path) -> None:
    path = tmp_path / "joints.json"
    path.write_text('{"right_hand": [1' + "0" * 400 + ", 0, 1]}")
    _refused(path, read_joints_json, "an integer of 401 digits is out of range")


def test_joints_json_deep_nesting(tmp_path: Path) -> None:
    path = tmp_path / "joints.json"
    path.write_text('{"right_hand": ' + "[" * 100_000 + "]" * 100_000 + "}")
    _refused(path, read_joints_json, "nested deeper than 64")


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("[1e200, 0, 1]", r"'right_hand': \[1e\+200, 0\.0, 1\.0\] is beyond the ±1,000,000 m"),
        ("[true, 0, 1]", r"'right_hand': expected \[x, y, z\] numbers"),
        ('"0, 0, 1"', r"'right_hand': expected \[x, y, z\] numbers"),
        ("[0, NaN, 1]", "a NaN, null or infinite coordinate"),
    ],
)
def test_joints_json_values_that_are_no_position(tmp_path: Path, value: str, match: str) -> None:
    path = tmp_path / "joints.json"
    path.write_text(f'{{"right_elbow": [0, 0, 1], "right_hand": {value}}}')
    _refused(path, read_joints_json, match)


def test_an_empty_up_is_an_error_not_the_default(tmp_path: Path) -> None:
    path = tmp_path / "joints.json"
    path.write_text('{"right_hand": [0, 0, 1], "up": []}')
    _refused(path, read_joints_json, r"'up': expected \[x, y, z\]")


def test_targets_csv_with_a_byte_order_mark(tmp_path: Path) -> None:
    # Spreadsheet tools write one; before, it made the header's first name "\ufeffid": "missing column(s) id".
    path = tmp_path / "targets.csv"
    path.write_bytes(b"\xef\xbb\xbf" + TARGETS.encode())
    assert read_targets_csv(path).ids == ("1", "2")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("id,x,y,z\n1,0_277414,0,1\n", r"row 2, column 'x': not a number: '0_277414'"),
        ("id,x,y,z\n1,1e400,0,1\n", r"row 2, column 'x': not a number: '1e400'"),
        ("id,x,y,z\n1,0,1e200,1\n", r"row 2, column 'y': 1e\+200 m is beyond the ±1,000,000 m"),
        ("id,x,y,z,x\n1,0,0,1,2\n", "column 5 'x' appears twice"),
        ("id,x,y,z\n1,0,0\n", r"row 2: expected 4 columns, got 3"),
        ("id,x,y,z\n,0,0,1\n", "empty target id"),
        ("id,x,y,z\n1,0,0,1\n1,1,1,1\n", "appears more than once"),
    ],
)
def test_targets_csv_that_is_refused(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "targets.csv"
    path.write_text(text)
    _refused(path, read_targets_csv, match)


def test_targets_csv_binary_and_folder(tmp_path: Path) -> None:
    path = tmp_path / "targets.csv"
    path.write_bytes(b"id,x,y,z\n\x00\xff\xfe")
    _refused(path, read_targets_csv, "not UTF-8 text")
    (tmp_path / "dir.csv").mkdir()
    _refused(tmp_path / "dir.csv", read_targets_csv, "is a folder")


# -- mutated files ----------------------------------------------------------------------------------------
def test_mutated_joints_and_targets_are_read_or_refused(tmp_path: Path) -> None:
    joints = json.dumps(SyntheticPerson().point_at(np.array([2.0, 0.3, 0.8])).to_dict()).encode()
    seeds = {"joints.json": (joints, read_joints_json), "targets.csv": (TARGETS.encode(), read_targets_csv)}

    @settings(max_examples=120, deadline=None, suppress_health_check=SLOW_OK)
    @given(name=st.sampled_from(sorted(seeds)), data=st.data())
    def check(name: str, data: st.DataObject) -> None:
        seed, read = seeds[name]
        path = tmp_path / name
        path.write_bytes(data.draw(mutated(seed, ('"up": [0, 0, 0]', "id,x,y,z,x"))))
        read_or_refuse(read, path)

    check()
