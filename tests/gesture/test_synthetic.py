"""The synthetic streams' tracker noise and explicit postures."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.gesture.synthetic import Segment, TrackerNoise, add_tracker_noise, scripted_stream
from deixis.sim.people import SyntheticPerson


def _still(seconds: float = 60.0, rate: float = 30.0):  # type: ignore[no-untyped-def]
    pose = SyntheticPerson().everyday_pose("hanging", rng=0)
    stream, _ = scripted_stream([Segment("rest", seconds, pose=pose)], rate=rate)
    return stream


def test_noise_is_larger_along_the_line_of_sight_and_correlated() -> None:
    stream = _still()
    camera = np.array([3.0, 0.0, 1.0])  # in front of the person, who faces +x
    clean = add_tracker_noise(
        stream, camera=camera, noise=TrackerNoise(outliers=0, missing=0, dropouts=0), rng=1
    )
    tr0, tr = stream.tracks[0], clean.tracks[0]
    k = tr.index("head")
    err = tr.positions[:, k] - tr0.positions[:, k]
    # The camera looks along x at the head: x is depth, y and z are lateral.
    assert err[:, 0].std() == pytest.approx(0.012, rel=0.35)
    assert err[:, 1].std() == pytest.approx(0.005, rel=0.35) and err[:, 2].std() == pytest.approx(
        0.005, rel=0.35
    )
    lag1 = np.corrcoef(err[:-1, 0], err[1:, 0])[0, 1]
    assert lag1 == pytest.approx(np.exp(-1 / 30 / 0.15), abs=0.1)
    weak = tr.positions[:, tr.index("left_hip")] - tr0.positions[:, tr.index("left_hip")]
    assert weak[:, 0].std() > 1.5 * err[:, 0].std()


def test_outliers_missing_joints_and_dropouts() -> None:
    stream = _still()
    noise = TrackerNoise(lateral=0.0, depth=0.0, outliers=0.01, missing=0.05, dropouts=4.0)
    out = add_tracker_noise(stream, camera=(3.0, 0.0, 1.0), noise=noise, rng=2)
    tr0, tr = stream.tracks[0], out.tracks[0]
    assert len(tr) < len(tr0)  # the person was lost a few times
    keep = np.isin(tr0.time, tr.time)
    d = np.linalg.norm(tr.positions - tr0.positions[keep], axis=-1)
    jumped = d[np.isfinite(d)] > 0.04
    assert 0.003 < jumped.mean() < 0.03
    elbow = tr.index("right_elbow")
    assert 0.02 < np.isnan(tr.positions[:, elbow, 0]).mean() < 0.3
    assert not np.isnan(tr.positions[:, tr.index("head"), 0]).any()
    assert out.up.tolist() == stream.up.tolist() and out.frame == stream.frame
    # Drawn trackers vary within their documented ranges.
    draws = [TrackerNoise.draw(s) for s in range(50)]
    assert all(0.003 <= n.lateral <= 0.008 and 0.008 <= n.depth <= 0.02 for n in draws)


def test_segments_take_explicit_poses() -> None:
    person = SyntheticPerson(seated=True)
    lap, point = person.everyday_pose("thighs", rng=0), person.point_at((1.0, -1.0, 0.0))
    stream, holds = scripted_stream(
        [
            Segment("rest", 1.0, pose=lap),
            Segment("move", 0.5),
            Segment("point", 1.0, pose=point, arm="right"),
        ],
        person=person,
        rate=20,
    )
    assert len(holds) == 1 and holds[0].arm == "right"
    tr = stream.tracks[0]
    assert np.allclose(tr.positions[0, tr.index("right_hand")], lap.joint("right_hand"))
    assert np.allclose(tr.positions[-1, tr.index("right_hand")], point.joint("right_hand"))
    with pytest.raises(InputError, match="needs a target"):
        Segment("point", 1.0)


def test_bad_tracker_noise_is_an_input_error() -> None:
    with pytest.raises(InputError, match="depth"):
        TrackerNoise(depth=-0.01)
    with pytest.raises(InputError, match="probability"):
        TrackerNoise(missing=1.5)
    with pytest.raises(InputError, match="dropout_length"):
        TrackerNoise(dropout_length=(0.8, 0.2))
