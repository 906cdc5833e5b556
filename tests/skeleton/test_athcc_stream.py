"""The ATHCC raw trajectories as skeleton streams (real data in ../shared; skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError
from deixis.gesture.recognizer import GestureRecognizer
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import detect_format, read_skeleton

ATHCC = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "athcc"

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def data() -> Path:
    if not (ATHCC / "raw_data").is_dir():
        pytest.skip(f"../shared/data/athcc not found: {ATHCC}")
    return ATHCC


def test_a_repetition_reads_as_one_person_in_a_z_up_frame(data: Path) -> None:
    path = data / "raw_data" / "1" / "collection_1.csv"
    assert detect_format(path) == "athcc"
    stream = read_skeleton(path)
    assert stream.people == ("1",) and stream.frame == "athcc"
    assert stream.up.tolist() == [0.0, 0.0, 1.0]
    tr = stream.track("1")
    assert {Joint.RIGHT_HAND, Joint.RIGHT_ELBOW, Joint.RIGHT_SHOULDER, Joint.HEAD} <= set(tr.joints)
    assert tr.time[0] == 0.0 and np.all(np.diff(tr.time) > 0)
    # z is up: the headset is the highest point, about a standing person's eye height.
    head = tr.joint(Joint.HEAD)
    assert 1.3 < float(np.median(head[:, 2])) < 2.0
    assert np.all(head[:, 2] > tr.joint(Joint.RIGHT_ELBOW)[:, 2] - 0.5)


def test_the_final_hold_is_found_on_participant_1(data: Path) -> None:
    # Participant 1 is in the tuning set (docs/GESTURES.md): this checks the plumbing, not the figures.
    rec = GestureRecognizer(hold_time=0.3)
    found = 0
    for cid in range(20):
        stream = read_skeleton(data / "raw_data" / "1" / f"collection_{cid}.csv")
        gestures = rec.detect(stream)
        found += any(abs(g.end - stream.end) < 0.1 and g.arm == "right" for g in gestures)
    assert found >= 14


def test_not_an_athcc_path(tmp_path: Path) -> None:
    path = tmp_path / "collection_1.csv"
    path.write_text("time,indexfinger.X,hand.X\n0,0,0\n")
    with pytest.raises(DataFormatError, match="not an ATHCC raw trajectory"):
        read_skeleton(path)
