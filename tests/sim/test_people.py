import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.errors import InputError
from deixis.model import AngularErrorModel
from deixis.sim.people import EVERYDAY, RESTS, SyntheticPerson, sample_errors

err = st.floats(-0.4, 0.4)


@settings(max_examples=40, deadline=None)
@given(err, err, err, err, st.floats(0.6, 1.4), st.floats(-0.6, 0.6))
def test_point_at_places_rays_with_exact_errors(t1, p1, t2, p2, x, y):
    person = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(-1.0, 0.0, 0.0))
    target = np.array([x, y, 0.75])
    errors = {"elbow-hand": (t1, p1), "head-hand": (t2, p2)}
    pose = person.point_at(target, errors=errors)
    for ray, e in errors.items():
        a, front = AngularErrorModel(ray).target_angles(pose, target[None])
        assert front[0]
        assert np.allclose(a[0], e, atol=1e-8)


def test_exact_pointing_and_left_arm():
    person = SyntheticPerson(position=(0.0, 0.0, 0.0), facing=(0.0, 1.0, 0.0))
    target = np.array([-1.0, 2.0, 0.5])
    pose = person.point_at(target, arm="left")
    a, _ = AngularErrorModel("head-hand").target_angles(pose, target[None], arm="left")
    assert np.allclose(a, 0.0, atol=1e-8)
    assert pose.pointing_arm() == "left"


def test_sample_errors_follow_the_model():
    m = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    draws = np.array([sample_errors({"elbow-hand": m}, rng)["elbow-hand"] for rng in range(2000)])
    assert np.allclose(draws.mean(axis=0), m.mean_, atol=np.deg2rad(0.8))
    assert np.allclose(draws.std(axis=0), m.std_, rtol=0.08)


@pytest.mark.parametrize("kind", RESTS)
def test_rest_poses_have_a_full_skeleton(kind):
    pose = SyntheticPerson(seated=kind == "seated_lap").rest_pose(kind)
    for joint in ("head", "right_shoulder", "right_elbow", "right_hand", "left_hand", "right_index_tip"):
        assert pose.joint(joint) is not None


def test_bad_person_and_errors():
    with pytest.raises(InputError, match="height"):
        SyntheticPerson(height=3.0)
    with pytest.raises(InputError, match="facing"):
        SyntheticPerson(facing=(0.0, 0.0, 1.0))
    with pytest.raises(InputError, match="places elbow-hand and head-hand"):
        SyntheticPerson().point_at([2, 0, 1], errors={"eye-index": (0.0, 0.0)})
    with pytest.raises(InputError, match="90 degrees"):
        SyntheticPerson().point_at([2, 0, 1], errors={"head-hand": (1.6, 0.0)})


@pytest.mark.parametrize("seated", [False, True])
@pytest.mark.parametrize("kind", EVERYDAY)
def test_everyday_postures_keep_the_arm_lengths(seated: bool, kind: str) -> None:
    person = SyntheticPerson(seated=seated, height=1.62)
    for seed in range(5):
        pose = person.everyday_pose(kind, rng=seed, phase=0.3)
        for side in ("left", "right"):
            sh, el, hand = (pose.joint(f"{side}_{j}") for j in ("shoulder", "elbow", "hand"))
            assert np.linalg.norm(el - sh) == pytest.approx(person.upper_arm, rel=1e-9)
            assert np.linalg.norm(hand - el) == pytest.approx(person.forearm, rel=1e-9)
    # The same seed draws the same posture.
    a, b = person.everyday_pose(kind, rng=3), person.everyday_pose(kind, rng=3)
    assert all(np.array_equal(a.joints[j], b.joints[j]) for j in a.joints)


def test_everyday_postures_put_the_hands_where_they_say() -> None:
    seated = SyntheticPerson(seated=True)
    pose = seated.everyday_pose("thighs", rng=0)
    for side in ("left", "right"):
        hand, hip, knee = (pose.joint(f"{side}_{j}") for j in ("hand", "hip", "knee"))
        assert hip[2] - 0.05 < hand[2] < hip[2] + 0.2  # on the thigh, not hanging
        assert 0.0 < hand[0] <= knee[0] + 0.05
    face = SyntheticPerson().everyday_pose("face", arms="right", rng=0)
    assert np.linalg.norm(face.joint("right_hand") - face.joint("nose")) < 0.15
    assert face.joint("left_hand")[2] < 1.0  # the other arm hangs
    reach = SyntheticPerson().everyday_pose("reach", arms="left", target=(0.35, 0.3, 1.1))
    assert np.allclose(reach.joint("left_hand"), (0.35, 0.3, 1.1))
    wave = [
        SyntheticPerson().everyday_pose("wave", arms="right", phase=p).joint("right_hand") for p in (0, 1)
    ]
    assert np.linalg.norm(wave[0] - wave[1]) > 0.1 and min(w[2] for w in wave) > 1.4
    with pytest.raises(InputError, match="everyday posture"):
        SyntheticPerson().everyday_pose("juggling")
    with pytest.raises(InputError, match="arms"):
        SyntheticPerson().everyday_pose("face", arms="third")


def test_inverse_kinematics_reaches_or_straightens() -> None:
    person = SyntheticPerson()
    sh = np.array([0.0, -0.2, 1.4])
    near = np.array([0.3, -0.3, 1.1])
    elbow, hand = person.arm_to(sh, near, hint=(0.0, 0.0, -1.0))
    assert np.allclose(hand, near)
    assert np.linalg.norm(elbow - sh) == pytest.approx(person.upper_arm)
    assert np.linalg.norm(hand - elbow) == pytest.approx(person.forearm)
    assert elbow[2] < (sh[2] + hand[2]) / 2  # bent towards the hint (down)
    far = sh + np.array([2.0, 0.0, 0.0])
    elbow, hand = person.arm_to(sh, far, hint=(0.0, 0.0, -1.0))
    assert np.allclose(hand, sh + [person.upper_arm + person.forearm, 0, 0])  # straight, pulled in


def test_leaning_moves_the_upper_body_forward_about_the_hips() -> None:
    upright, leaning = SyntheticPerson(seated=True), SyntheticPerson(seated=True, lean=np.deg2rad(30))
    a, b = upright.rest_pose("standing"), leaning.rest_pose("standing")
    assert np.allclose(a.joint("right_hip"), b.joint("right_hip"))
    assert np.allclose(a.joint("right_knee"), b.joint("right_knee"))
    head_a, head_b, hips = a.joint("head"), b.joint("head"), a.joint("pelvis")
    assert head_b[0] > head_a[0] + 0.2 and head_b[2] < head_a[2]
    assert np.linalg.norm(head_b - hips) == pytest.approx(np.linalg.norm(head_a - hips))
    with pytest.raises(InputError, match="lean"):
        SyntheticPerson(lean=1.2)


def test_point_at_with_a_real_arm_and_a_least_elevation() -> None:
    person = SyntheticPerson()
    pose = person.point_at((0.5, 0.0, 0.0), reach=0.99, elbow_hint=(0, 0, -1), min_elevation=np.deg2rad(35))
    sh, el, hand = (pose.joint(f"right_{j}") for j in ("shoulder", "elbow", "hand"))
    v = hand - sh
    assert np.degrees(np.arccos(-v[2] / np.linalg.norm(v))) == pytest.approx(35.0, abs=1e-6)
    assert np.linalg.norm(el - sh) == pytest.approx(person.upper_arm)
    # Without the least elevation the hand lies on the head-hand ray, lower and steeper.
    low = person.point_at((0.5, 0.0, 0.0), reach=0.99, elbow_hint=(0, 0, -1))
    w = low.joint("right_hand") - sh
    assert np.degrees(np.arccos(-w[2] / np.linalg.norm(w))) < 35.0
