"""Per-frame evidence: the conditions by name, and which arm of a pose is pointing, with reasons."""

from __future__ import annotations

import json

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.gesture.conditions import CONDITIONS, arm_features, pointing_evidence
from deixis.gesture.evaluation import make_session
from deixis.gesture.recognizer import GestureConfig, _arm_inputs, _joint_arrays
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

SEATED = SyntheticPerson(seated=True)
STANDING = SyntheticPerson()


def test_hands_resting_on_the_thighs_are_not_pointing_and_say_why() -> None:
    ev = pointing_evidence(SEATED.everyday_pose("thighs", rng=0))
    assert ev.arm is None and not ev.pointing
    for arm in ("right", "left"):
        a = ev.evidence(arm)
        assert not a.pointing and "thigh" in a.failed
        assert any("thigh" in r for r in a.reasons)
    # The paper's conditions alone: the forearms are 45-75° from vertical, so they "point".
    assert pointing_evidence(SEATED.everyday_pose("thighs", rng=0), GestureConfig.paper()).pointing


@pytest.mark.parametrize("person", [SEATED, STANDING], ids=["seated", "standing"])
@pytest.mark.parametrize("target", [(0.6, 0.9, 0.0), (1.5, 0.3, 0.0), (2.0, 0.8, 0.75), (2.5, 0.5, 1.6)])
def test_pointing_at_the_floor_tables_and_forward_is_pointing(person: SyntheticPerson, target) -> None:  # type: ignore[no-untyped-def]
    for arm, side in (("right", 1.0), ("left", -1.0)):  # the target on the arm's side (y < 0 is right)
        aim = (target[0], -side * target[1], target[2])
        pose = person.point_at(aim, arm=arm, reach=0.98, elbow_hint=(0, 0, -1), min_elevation=0.6)
        ev = pointing_evidence(pose)
        assert ev.arm == arm, ev.evidence(arm).reasons


def test_pointing_at_ones_feet_needs_the_steep_condition() -> None:
    pose = STANDING.point_at((0.5, 0.0, 0.0), reach=0.99, elbow_hint=(0, 0, -1), min_elevation=np.deg2rad(30))
    ev = pointing_evidence(pose)
    assert ev.arm == "right"
    f = ev.evidence("right").features
    assert np.rad2deg(f["forearm_angle"]) < 45  # the paper's condition alone misses it
    assert pointing_evidence(pose, GestureConfig(phi_steep=None)).evidence("right").failed == ("forearm",)


def test_of_two_pointing_arms_the_one_reaching_further_is_chosen() -> None:
    right = STANDING.point_at((2.0, 1.5, 1.2), arm="right")
    left = STANDING.point_at((0.5, -0.8, 1.5), arm="left")
    joints = dict(right.joints)
    joints.update({j: p for j, p in left.joints.items() if j.value.startswith("left_")})
    ev = pointing_evidence(Pose(joints))
    assert all(a.pointing for a in ev.arms)
    reach = {a.arm: a.features["hand_reach"] for a in ev.arms}
    assert ev.arm == max(reach, key=lambda k: reach[k])


def test_missing_joints_and_json() -> None:
    pose = STANDING.point_at((2.0, 0.5, 1.0))
    joints = {j: p for j, p in pose.joints.items() if not j.value.startswith("left_")}
    ev = pointing_evidence(Pose(joints))
    assert ev.arm == "right" and ev.evidence("left").failed == ("joints",)
    d = json.loads(json.dumps(ev.to_dict(), allow_nan=False))
    assert d["arm"] == "right" and d["arms"][0]["features"]["forearm_angle_deg"] > 45
    with pytest.raises(InputError, match="no evidence for arm"):
        ev.evidence("middle")
    # No hips and knees: the thigh condition is not evaluated; the drop condition applies instead.
    bare = {j: p for j, p in pose.joints.items() if "hip" not in j.value and "knee" not in j.value}
    f = pointing_evidence(Pose(bare)).evidence("right").features
    assert np.isnan(f["thigh_distance"])


def test_evidence_is_what_the_recogniser_checks_on_every_frame() -> None:
    """pointing_evidence on each frame equals the recogniser's per-frame conditions (one rule)."""
    session = make_session(4, n_activities=8)
    tr = session.stream.tracks[0]
    cfg = GestureConfig()
    joints = _joint_arrays(tr, cfg.min_confidence)
    n = len(tr)
    for arm in ("right", "left"):
        inputs = _arm_inputs(joints, arm, n, session.stream.up, cfg)
        assert inputs is not None
        elbow, hand, ok = inputs
        valid = ~np.isnan(elbow[:, 0]) & ~np.isnan(hand[:, 0])
        for i in np.flatnonzero(valid)[::7]:
            pose = Pose(
                {j: joints[j][i] for j in tr.joints if not np.isnan(joints[j][i, 0])}, up=session.stream.up
            )
            assert pointing_evidence(pose, cfg).evidence(arm).pointing == bool(ok[i])
    assert set(CONDITIONS) == {"forearm", "elbow", "offset", "thigh", "drop"}


def test_thigh_distance_and_reach_features() -> None:
    elbow = np.array([[0.0, 0.0, 1.0]])
    hand = np.array([[0.3, 0.0, 0.6]])
    shoulder = np.array([[0.0, 0.0, 1.3]])
    hip, knee = np.array([[0.0, 0.1, 0.5]]), np.array([[0.45, 0.1, 0.5]])
    f = arm_features(elbow, hand, shoulder, shoulder, np.array([0.0, 0.0, 1.0]), [(hip, knee)])
    arm_length = 0.3 + 0.5
    assert f["hand_reach"][0] == pytest.approx(0.3 / arm_length)
    assert f["thigh_distance"][0] == pytest.approx(np.hypot(0.1, 0.1) / arm_length)
    assert np.isnan(
        arm_features(elbow, hand, shoulder, shoulder, np.array([0.0, 0.0, 1.0]))["thigh_distance"][0]
    )
    assert Joint.LEFT_KNEE in SEATED.everyday_pose("thighs").joints
