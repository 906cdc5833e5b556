"""Per-person adaptation: known-answer tests on simulated people with personal biases."""

import numpy as np
import pytest

from deixis.errors import InputError, NotFittedError
from deixis.model import load_model
from deixis.model.adaptive import AdaptiveErrorModel
from deixis.sim.people import SyntheticPerson

BETWEEN = 0.05  # sd of the personal bias of every angle (radians)
WITHIN = 0.01  # sd of one gesture around the person's bias
RAYS = ["elbow-hand", "head-hand"]


def _person(rng, n, height):
    person = SyntheticPerson(height=height)
    bias = rng.normal(0.0, BETWEEN, 4) + np.array([0.15, 0.10, -0.05, -0.08])
    targets = np.stack(
        [rng.uniform(1.8, 3.0, n), rng.uniform(-1.0, 1.0, n), rng.uniform(0.5, 1.8, n)], axis=1
    )
    joints = {j: [] for j in person.rest_pose().joints}
    for t in targets:
        e = bias + rng.normal(0.0, WITHIN, 4)
        pose = person.point_at(t, errors={"elbow-hand": (e[0], e[1]), "head-hand": (e[2], e[3])})
        for j, p in pose.joints.items():
            joints[j].append(p)
    return {j: np.stack(p) for j, p in joints.items()}, targets, bias


@pytest.fixture(scope="module")
def people():
    rng = np.random.default_rng(21)
    return [_person(rng, 16, 1.6 + 0.03 * k) for k in range(14)]


@pytest.fixture(scope="module")
def fitted(people):
    train = people[:-1]
    joints = {j: np.concatenate([p[0][j] for p in train]) for j in train[0][0]}
    targets = np.concatenate([p[1] for p in train])
    subjects = np.repeat([f"p{k}" for k in range(len(train))], 16)
    return AdaptiveErrorModel(RAYS, degree=0, shrinkage=0.0, max_error_deg=None).fit(
        joints, targets, subjects=subjects
    )


def test_learns_within_and_between_person_spread(fitted):
    assert np.allclose(np.sqrt(np.diag(fitted.within_covariance_)), WITHIN, rtol=0.2)
    between = np.sqrt(np.diag(fitted.prior_covariance_))
    assert np.all(between > 0.4 * BETWEEN) and np.all(between < 2.0 * BETWEEN)


def test_update_converges_to_the_persons_bias(fitted, people):
    joints, targets, bias = people[-1]
    model = AdaptiveErrorModel.from_dict(fitted.to_dict()).reset()
    prep = model.prepare(joints, targets[:, None, :])
    before = model.distances_prepared(prep)[10:, 0]
    traces = [np.trace(model.posterior_covariance_)]
    for k in range(10):
        assert model.update_prepared(prep, k, 0)
        traces.append(np.trace(model.posterior_covariance_))
    assert np.all(np.diff(traces) < 0)
    learned = model.coef_[0] + model.theta_
    assert np.allclose(learned, bias, atol=4 * WITHIN / np.sqrt(10) + 0.005)
    after = model.distances_prepared(prep)[10:, 0]
    assert np.mean(after) < 0.6 * np.mean(before)
    assert model.n_updates_ == 10
    model.reset()
    assert model.n_updates_ == 0 and np.allclose(model.theta_, 0.0)


def test_pose_update_and_state_round_trip(fitted, people, tmp_path):
    joints, targets, _ = people[-1]
    model = AdaptiveErrorModel.from_dict(fitted.to_dict()).reset()
    pose_joints = {j: p[0] for j, p in joints.items()}
    from deixis.skeleton.pose import Pose

    pose = Pose(pose_joints)
    d0 = model.distances(pose, targets[:3])
    assert model.update(pose, targets[0])
    # Behind the hand: not a usable label.
    hand = pose_joints[next(j for j in pose_joints if j.value == "right_hand")]
    assert not model.update(pose, hand - 3.0 * (targets[0] - hand))
    path = tmp_path / "adaptive.json"
    model.save(path)
    back = load_model(path)
    assert isinstance(back, AdaptiveErrorModel) and back.n_updates_ == 1
    assert np.allclose(back.distances(pose, targets[:3]), model.distances(pose, targets[:3]))
    assert not np.allclose(d0, model.distances(pose, targets[:3]))
    assert np.all(model.distances(pose, targets[:3]) >= 0)


def test_needs_subjects_and_fit(people):
    joints, targets, _ = people[0]
    with pytest.raises(InputError, match="subjects"):
        AdaptiveErrorModel(RAYS).fit(joints, targets)
    with pytest.raises(InputError, match="at least 2 people"):
        AdaptiveErrorModel(RAYS).fit(joints, targets, subjects=np.repeat("a", len(targets)))
    with pytest.raises(NotFittedError):
        AdaptiveErrorModel(RAYS).reset()
