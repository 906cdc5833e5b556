"""The ATHCC converter on a small slice of the real dataset (skipped without ../shared)."""

from pathlib import Path

import numpy as np
import pytest

from deixis.data.convert import athcc_target_ids, convert_athcc
from deixis.data.trials import read_trials
from deixis.errors import DataFormatError, InputError
from deixis.skeleton.joints import Joint

ATHCC = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "athcc"

needs_athcc = pytest.mark.skipif(
    not (ATHCC / "endpoints" / "collections.csv").exists(),
    reason=f"../shared/data/athcc not found: {ATHCC}",
)


@needs_athcc
@pytest.mark.shared
def test_endpoints_of_one_participant(tmp_path):
    ds = convert_athcc(ATHCC, tmp_path / "out", subjects=[1])
    assert ds.n_trials == ds.n_rows == 135
    assert ds.subjects == ["1"]
    assert len(ds.targets) == 27
    assert set(ds.target_ids) >= {"near-centre-middle", "far-left-high", "mid-right-low"}
    assert ds.target.tolist().count("near-centre-middle") == 5
    # REP-103: x forward, y left, z up; the near centre target is 1.5 m ahead at 1.49 m height.
    assert np.allclose(ds.targets["near-centre-middle"], [1.5, 0.0, 1.49])
    assert np.allclose(ds.targets["near-right-low"], [1.5, -1.0, 0.49])
    assert {Joint.HEAD, Joint.RIGHT_ELBOW, Joint.RIGHT_INDEX_TIP, Joint.LEFT_SHOULDER} <= set(ds.joints)
    # The estimated elbow is behind the forearm marker, away from the hand.
    hand, fore, elbow = (ds.joints[j] for j in (Joint.RIGHT_HAND, Joint.RIGHT_FOREARM, Joint.RIGHT_ELBOW))
    assert np.all(np.linalg.norm(elbow - hand, axis=1) > np.linalg.norm(fore - hand, axis=1))
    back = read_trials(tmp_path / "out")
    assert back.n_rows == 135 and back.meta.source.startswith("ATHCC")


@needs_athcc
@pytest.mark.shared
def test_hold_frames(tmp_path):
    ds = convert_athcc(ATHCC, None, subjects=[2], hold=0.1)
    assert ds.n_trials == 135 and ds.n_rows > ds.n_trials
    assert not ds.is_endpoints
    assert ds.endpoints("last").n_rows == 135


def test_target_names_fall_back_off_grid():
    assert athcc_target_ids(np.array([[0.0, 0, 0], [1, 0, 0]])) == ["T01", "T02"]


def test_not_an_athcc_folder(tmp_path):
    with pytest.raises(DataFormatError, match="no such file"):
        convert_athcc(tmp_path)


@needs_athcc
@pytest.mark.shared
def test_unknown_participant():
    with pytest.raises(InputError, match="no ATHCC participant"):
        convert_athcc(ATHCC, subjects=[99])
