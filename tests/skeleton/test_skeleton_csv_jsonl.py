"""deixis' own skeleton formats: round trips (Hypothesis), known answers, and bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deixis.errors import DataFormatError, InputError
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import detect_format, read_skeleton, write_skeleton
from deixis.skeleton.readers.csv import read_csv, write_csv
from deixis.skeleton.readers.jsonl import read_jsonl, write_jsonl
from deixis.skeleton.stream import SkeletonStream, Track

JOINTS = (Joint.HEAD, Joint.RIGHT_ELBOW, Joint.RIGHT_HAND, Joint.LEFT_HAND)


@st.composite
def streams(draw: st.DrawFn) -> SkeletonStream:
    n_people = draw(st.integers(1, 3))
    tracks = []
    for k in range(n_people):
        n = draw(st.integers(1, 12))
        dts = draw(st.lists(st.floats(1e-3, 0.5), min_size=n, max_size=n))
        t = draw(st.floats(0, 1e9)) + np.cumsum(dts)
        t = np.unique(t)
        n = t.size
        seed = draw(st.integers(0, 2**32 - 1))
        rng = np.random.default_rng(seed)
        pos = rng.normal(size=(n, len(JOINTS), 3))
        conf = (
            np.round(rng.uniform(0, 1, size=(n, len(JOINTS))), 3)
            if draw(st.booleans())
            else np.ones((n, len(JOINTS)))
        )
        pos[rng.uniform(size=(n, len(JOINTS))) < 0.2] = np.nan
        tracks.append(Track(f"p{k}", t, JOINTS, pos, conf))
    up = draw(st.sampled_from([(0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (0.0, 0.6, 0.8)]))
    return SkeletonStream(tuple(tracks), frame="cam_frame", up=np.array(up))


def _same(a: SkeletonStream, b: SkeletonStream) -> None:
    assert a.people == b.people or set(a.people) == set(b.people)
    assert a.frame == b.frame
    assert np.array_equal(a.up, b.up)
    for ta in a.tracks:
        tb = b.track(ta.person)
        assert np.array_equal(ta.time, tb.time)
        for j in ta.joints:
            pa = ta.joint(j)
            if np.all(np.isnan(pa)):
                continue
            k = ta.index(j)
            assert np.array_equal(pa, tb.joint(j), equal_nan=True)
            present = ~np.isnan(pa[:, 0])
            assert np.array_equal(ta.confidence[present, k], tb.confidence[present, tb.index(j)])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stream=streams())
def test_csv_round_trip(tmp_path: Path, stream: SkeletonStream) -> None:
    path = tmp_path / "rec.csv"
    path.unlink(missing_ok=True)
    write_csv(stream, path)
    _same(stream, read_csv(path))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stream=streams())
def test_jsonl_round_trip(tmp_path: Path, stream: SkeletonStream) -> None:
    path = tmp_path / "rec.jsonl"
    write_jsonl(stream, path)
    _same(stream, read_jsonl(path))


def test_dispatch_by_extension_and_content(tmp_path: Path) -> None:
    t = Track("1", [0.0, 0.1], (Joint.HEAD,), np.zeros((2, 1, 3)))
    s = SkeletonStream((t,))
    for name, fmt in (("a.csv", "csv"), ("a.jsonl", "jsonl"), ("a.json", "jsonl")):
        write_skeleton(s, tmp_path / name)
        assert detect_format(tmp_path / name) == fmt
        assert read_skeleton(tmp_path / name).n_samples == 2
    with pytest.raises(DataFormatError, match="extension"):
        (tmp_path / "a.xyz").write_text("")
        read_skeleton(tmp_path / "a.xyz")
    with pytest.raises(InputError, match="does not take"):
        read_skeleton(tmp_path / "a.csv", topic="/tf")
    assert not list(tmp_path.glob(".*.tmp"))


def test_csv_known_answer_with_tracker_names(tmp_path: Path) -> None:
    path = tmp_path / "k.csv"
    path.write_text(
        "# frame: kinect\n# up: 0,1,0\n"
        "time,person,HandRight_x,HandRight_y,HandRight_z,HandRight_conf\n"
        "0.5,7,1,2,3,0.5\n0.6,7,,,,\n"
    )
    s = read_csv(path, tracker="kinect_v2")
    tr = s.track("7")
    assert s.frame == "kinect" and s.up.tolist() == [0, 1, 0]
    assert tr.joints == (Joint.RIGHT_HAND,)
    assert tr.positions[0, 0].tolist() == [1, 2, 3] and tr.confidence[0, 0] == 0.5
    assert np.isnan(tr.positions[1, 0, 0]) and tr.confidence[1, 0] == 0


def test_csv_duplicate_rows_are_merged(tmp_path: Path) -> None:
    path = tmp_path / "d.csv"
    path.write_text("t,person,head_x,head_y,head_z\n0,1,1,1,1\n0,1,2,2,2\n1,1,3,3,3\n")
    tr = read_csv(path).track("1")
    assert tr.time.tolist() == [0, 1]
    assert tr.positions[0, 0].tolist() == [1, 1, 1]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,person,hadn_x,hadn_y,hadn_z\n0,1,1,1,1\n", r"column 3 'hadn_x': unknown joint 'hadn'"),
        ("t,person,head_x,head_y,head_z\n1,1,1,1,1\n0.5,1,1,1,1\n", r"line 3: time goes back for person '1'"),
        ("t,person,head_x,head_y,head_z\n0,1,1,a,1\n", r"line 2, column 4 'head_y': not a number"),
        ("t,person,head_x,head_y\n0,1,1,1\n", r"'head' needs all of _x, _y and _z"),
        ("t,person,head_x,head_y,head_z\n0,1,1,1\n", r"line 2: expected 5 fields"),
        ("person,head_x,head_y,head_z\n1,1,1,1\n", "no time column"),
        ("t,person,head_x,head_y,head_z,head_conf\n0,1,1,1,1,3\n", r"confidence must be in \[0, 1\]"),
        ("t,person,head_x,head_y,head_z\n0,1,1,,1\n", "some but not all"),
        ("# up: 0,0\nt,person,head_x,head_y,head_z\n", "up:"),
        ("", "no header"),
    ],
)
def test_bad_csv_files(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=match) as err:
        read_csv(path)
    assert str(err.value).startswith(str(path))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"t": 0, "people": {"1": {"hed": [0, 0, 0]}}}\n', r"line 1: person '1': unknown joint 'hed'"),
        (
            '{"t": 1, "people": {"1": {"head": [0, 0, 0]}}}\n{"t": 0, "people": {"1": {}}}\n',
            "line 2: time goes back",
        ),
        ('{"t": 0, "people": {"1": {"head": [0, 0]}}}\n', r"expected \[x, y, z\]"),
        ('{"t": "x", "people": {}}\n', "'t' must be"),
        ('{"t": 0, "people": \n', "line 1: invalid JSON"),
        ('{"format": "other"}\n', 'expected "format"'),
        ("[1, 2]\n", "expected a JSON object"),
    ],
)
def test_bad_jsonl_files(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=match) as err:
        read_jsonl(path)
    assert str(err.value).startswith(str(path))


def test_missing_file() -> None:
    with pytest.raises(DataFormatError, match="no such file"):
        read_skeleton("/nonexistent/x.csv")
