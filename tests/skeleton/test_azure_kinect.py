"""Azure Kinect offline-processor JSON: a known-answer file built from a synthetic recording, bad files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deixis.errors import DataFormatError
from deixis.gesture.recognizer import GestureRecognizer
from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import detect_format, read_skeleton
from deixis.skeleton.trackers import get_tracker

AZURE = get_tracker("azure_kinect")
TILT = np.deg2rad(6.0)
# World (x forward, y left, z up; sensor at the origin looking along +x) -> the depth camera (x right,
# y down, z forward) looking 6 degrees below the horizon: the rows are the camera's axes in the world.
TILTED = np.array(
    [
        [0.0, -1.0, 0.0],
        [-np.sin(TILT), 0.0, -np.cos(TILT)],
        [np.cos(TILT), 0.0, -np.sin(TILT)],
    ]
)


def _document(levels: bool = False) -> tuple[dict[str, Any], Any]:
    stream, holds = scripted_stream(pointing_script((2.0, 0.6, 0.9)), rate=30, start=0.2)
    tr = stream.tracks[0]
    frames = []
    for i in range(len(tr)):
        positions, conf = [], []
        for joint in AZURE.joints:
            if joint in tr.joints:
                positions.append((TILTED @ tr.positions[i, tr.index(joint)] * 1000.0).tolist())
                conf.append(2)
            else:
                positions.append([0.0, 0.0, 0.0])
                conf.append(0)
        body: dict[str, Any] = {
            "body_id": 7,
            "joint_positions": positions,
            "joint_orientations": [[1, 0, 0, 0]] * 32,
        }
        if levels:
            body["joint_confidence_levels"] = conf
        frames.append(
            {"frame_id": i, "timestamp_usec": round(tr.time[i] * 1e6), "num_bodies": 1, "bodies": [body]}
        )
    doc = {
        "k4abt_sdk_version": "1.1.2",
        "source_file": "rec.mkv",
        "joint_names": list(AZURE.names),
        "bone_list": [["SPINE_CHEST", "SPINE_NAVEL"]],
        "frames": frames
        + [{"frame_id": len(frames), "timestamp_usec": 10**7, "num_bodies": 0, "bodies": []}],
    }
    return doc, (stream, holds)


def test_known_answer_positions_units_and_up(tmp_path: Path) -> None:
    doc, (stream, holds) = _document(levels=True)
    path = tmp_path / "body.json"
    path.write_text(json.dumps(doc, indent=4))
    assert detect_format(path) == "azure"
    got = read_skeleton(path)
    assert got.people == ("7",)
    assert np.allclose(got.up, TILTED @ [0, 0, 1])  # the default up is the tilted depth camera's
    tr, ref = got.track("7"), stream.tracks[0]
    assert np.allclose(tr.time, ref.time, atol=1e-6)
    hand = tr.joint(Joint.RIGHT_HAND)
    assert np.allclose(hand, ref.joint(Joint.RIGHT_HAND) @ TILTED.T, atol=1e-9)
    assert np.allclose(tr.confidence[:, tr.index(Joint.RIGHT_HAND)], 2 / 3)
    assert Joint.LEFT_HAND_TIP not in tr.joints  # level 0 everywhere: never tracked
    gestures = GestureRecognizer().detect(got)
    assert len(gestures) == 1 and gestures[0].arm == "right"
    assert abs(gestures[0].onset - holds[0].onset) < 0.3


def test_without_confidence_levels_every_joint_is_present(tmp_path: Path) -> None:
    doc, _ = _document(levels=False)
    path = tmp_path / "plain.json"
    path.write_text(json.dumps(doc))
    tr = read_skeleton(path, up=(0.0, -1.0, 0.0)).track("7")
    assert len(tr.joints) == 32 and np.all(tr.confidence == 1)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (
            lambda d: d["joint_names"].__setitem__(3, "TAIL"),
            r"joint_names\[3\]: unknown Azure Kinect joint 'TAIL'",
        ),
        (lambda d: d["frames"][5].__setitem__("timestamp_usec", 0), r"frames\[5\]: time goes back"),
        (
            lambda d: d["frames"][2]["bodies"][0]["joint_positions"].pop(),
            r"frames\[2\]\.bodies\[0\]: expected 32",
        ),
        (lambda d: d.pop("frames"), "expected an object with 'frames'"),
        (lambda d: d["frames"][1].__setitem__("timestamp_usec", "soon"), "must be a number"),
    ],
)
def test_bad_files(tmp_path: Path, mutate: Any, match: str) -> None:
    doc, _ = _document()
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DataFormatError, match=match) as err:
        read_skeleton(path, format="azure")
    assert str(err.value).startswith(str(path))


def test_truncated_json(tmp_path: Path) -> None:
    doc, _ = _document()
    text = json.dumps(doc)
    path = tmp_path / "cut.json"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(DataFormatError, match="invalid JSON"):
        read_skeleton(path)
