"""The cross-process benchmark's own parts: the simulated recordings and the checks it makes."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.bench.ros_graph import TARGETS, GraphRun, Scenario, _match, _padded_equal, people_recording
from deixis.errors import InputError
from deixis.gesture.pipeline import resolve_recording
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.skeleton.readers.rosbag import tf_joint_name


def test_people_recordings_are_deterministic_and_shared_in_time() -> None:
    a, b = people_recording(4, 10.0, seed=3), people_recording(4, 10.0, seed=3)
    assert [t.person for t in a.tracks] == ["1", "2", "3", "4"]
    for ta, tb in zip(a.tracks, b.tracks, strict=True):
        assert np.array_equal(ta.positions, tb.positions) and np.array_equal(ta.time, tb.time)
        assert np.array_equal(ta.time, a.tracks[0].time)  # one clock: one TF message per frame
    assert not np.array_equal(a.tracks[0].positions, people_recording(4, 10.0, seed=4).tracks[0].positions)
    assert len(a.tracks[0]) == 300 and a.frame == "openni_depth_frame"
    assert all(tf_joint_name(j, "openni") is not None for j in a.tracks[0].joints)


def test_everyone_points_at_the_targets_one_after_the_other() -> None:
    stream = people_recording(16, 20.0)
    cands = Candidates.from_points(["t1", "t2", "t3", "t4"], TARGETS)
    results = resolve_recording(
        stream, load_model("NI-Head-Hand"), cands, config=ResolverConfig(correction=False)
    )
    assert {r.gesture.person for r in results} == {str(k) for k in range(1, 17)}
    assert len(results) >= 16 * 3
    for person in range(1, 17):  # person k points at targets k, k+1, ... in turn (numbered from 1)
        mine = [r.to_dict()["target"] for r in results if r.gesture.person == str(person)]
        assert mine == [f"t{(person - 1 + g) % 4 + 1}" for g in range(len(mine))]


@pytest.mark.parametrize(("n", "duration"), [(0, 10.0), (65, 10.0), (1, 2.0)])
def test_bad_recordings(n: int, duration: float) -> None:
    with pytest.raises(InputError):
        people_recording(n, duration)


def test_padding_is_at_most_three_zero_bytes_to_a_multiple_of_four() -> None:
    ref = b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00"
    assert _padded_equal(ref + b"\x00\x00", ref)
    assert not _padded_equal(ref, ref)  # 10 bytes: Cyclone always pads to 12
    assert not _padded_equal(ref + b"\x00\x01", ref)
    assert not _padded_equal(ref + b"\x00" * 6, ref)


def _row(person: str, fired: float, final: bool, target: str = "t1") -> dict[str, object]:
    return {
        "person": person,
        "arm": "right",
        "onset": fired - 0.5,
        "fired": fired,
        "final": final,
        "frames": 16,
        "decision": "unique",
        "target": target,
    }


def test_results_are_matched_to_the_reference_by_the_frame_they_fired_at() -> None:
    offset = 1_700_000_000.0
    log = [{"time": t, "stamp": t + offset, "sent": t + offset + 0.001} for t in (1.0, 1.5, 2.0)]
    reference = [_row("1", 1.5, False), _row("1", 1.5, True), _row("2", 2.0, False)]
    node = [
        _row("1", 1.5 + offset, False),  # right
        _row("2", 2.0 + offset, False, target="t2"),  # another target
        _row("3", 1.0 + offset, False),  # not in the reference
    ]
    run = GraphRun(Scenario("t", 3))
    _match([(int((1.5 + offset + 0.011) * 1e9), 1.5 + offset)], node, [log], [reference], "fired", run)
    assert (run.expected, run.delivered, run.lost) == (2, 2, 0)
    assert len(run.different) == 1 and "'t2'" in run.different[0]
    assert len(run.extra) == 1
    assert run.latencies_ms == pytest.approx([10.0], abs=0.01)


def test_frame_cost_times_every_frame() -> None:
    from deixis.bench.ros_graph import frame_cost

    cost = frame_cost(2, 5.0)
    assert cost["frames"] == 150
    assert cost["median_ms"] > 0 and cost["firing_median_ms"] > 0  # 5 s: each of the two fires once
