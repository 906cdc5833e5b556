import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.errors import InputError
from deixis.model import AngularErrorModel
from deixis.sim.people import RESTS, SyntheticPerson, sample_errors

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
