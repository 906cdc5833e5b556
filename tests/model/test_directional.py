"""Known-answer tests of the direction-dependent model on simulated people (deixis.sim.people)."""

import numpy as np
import pytest

from deixis.errors import InputError, NotFittedError
from deixis.model import load_model
from deixis.model.angular import AngularErrorModel
from deixis.model.batch import body_frames, direction_features, ray_angles
from deixis.model.directional import DirectionalErrorModel
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint

PERSON = SyntheticPerson(height=1.75)
HEAD = PERSON.rest_pose().joints[Joint.HEAD]
# Generating law: theta = A0 + A1 * r, psi = B0 + B2 * v (r, v: right and up components of the unit
# direction from the head), theta's spread grows with r: sigma = S0 * exp(C1 * r / 2).
A0, A1, B0, B2 = 0.06, 0.10, -0.04, 0.08
S0, C1, SPSI = 0.01, 2.0, 0.015


def _components(target):
    u = (target - HEAD) / np.linalg.norm(target - HEAD)
    return -u[1], u[2]  # facing +x: right is -y


def _targets(rng, n):
    az = rng.uniform(-0.7, 0.7, n)
    el = rng.uniform(-0.5, 0.4, n)
    dist = rng.uniform(1.5, 3.5, n)
    return HEAD + dist[:, None] * np.stack(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1
    )


def _simulate(targets, rng, noise=True):
    joints = {j: [] for j in PERSON.rest_pose().joints}
    for t in targets:
        r, v = _components(t)
        theta = A0 + A1 * r + (rng.normal(0, S0 * np.exp(C1 * r / 2)) if noise else 0.0)
        psi = B0 + B2 * v + (rng.normal(0, SPSI) if noise else 0.0)
        pose = PERSON.point_at(t, errors={"head-hand": (theta, psi)})
        for j, p in pose.joints.items():
            joints[j].append(p)
    return {j: np.stack(p) for j, p in joints.items()}


@pytest.fixture(scope="module")
def training():
    rng = np.random.default_rng(7)
    targets = _targets(rng, 500)
    return _simulate(targets, rng), targets


def test_recovers_the_generating_mean_and_spread(training):
    joints, targets = training
    m = DirectionalErrorModel("head-hand", degree=1, alpha=0.0, max_error_deg=None).fit(joints, targets)
    coef = m.coef_  # rows: 1, r, v; columns: theta, psi
    assert coef[0] == pytest.approx([A0, B0], abs=0.003)
    assert coef[1, 0] == pytest.approx(A1, abs=0.01)
    assert coef[2, 1] == pytest.approx(B2, abs=0.015)
    assert abs(coef[2, 0]) < 0.01 and abs(coef[1, 1]) < 0.015
    # Spread: log sigma_theta^2 = log S0^2 + C1 r; psi's spread is constant.
    assert m.spread_coef_[0, 0] == pytest.approx(np.log(S0**2), abs=0.35)
    assert m.spread_coef_[1, 0] == pytest.approx(C1, abs=1.0)
    assert m.spread_coef_[0, 1] == pytest.approx(np.log(SPSI**2), abs=0.35)
    assert abs(m.spread_coef_[1, 1]) < 1.0


def test_predicts_unseen_targets():
    rng = np.random.default_rng(3)
    targets = _targets(rng, 60)
    left = targets[:, 1] > HEAD[1]
    joints = _simulate(targets, rng, noise=False)
    m = DirectionalErrorModel("head-hand", degree=1, alpha=0.0, spread=False, max_error_deg=None)
    m.fit({j: p[left] for j, p in joints.items()}, targets[left])
    # Extrapolate to the targets on the right, never seen in training.
    right = {j: p[~left][:5] for j, p in joints.items()}
    mean, _var = m.predict(right, targets[~left][:5][:, None, :][:, 0])
    for k, t in enumerate(targets[~left][:5]):
        r, v = _components(t)
        assert mean[k, k] == pytest.approx([A0 + A1 * r, B0 + B2 * v], abs=1e-3)
    # Each true target sits at its predicted mean: distance ~0 with a tiny spread.
    d = m.distances_batch(right, targets[~left][:5][:, None, :])
    assert np.all(d[:, 0] < 0.05)


def test_degree_zero_is_the_papers_model(training):
    joints, targets = training
    m = DirectionalErrorModel("head-hand", degree=0, max_error_deg=None).fit(joints, targets)
    angles, _ = ray_angles(joints, ["head-hand"], targets[:, None, :])
    paper = AngularErrorModel("head-hand").fit_angles(angles[:, 0])
    assert np.allclose(m.coef_[0], paper.mean_)
    assert np.allclose(np.sqrt(m.pooled_var_), paper.std_, rtol=1e-3)


def test_pose_interface_and_file_round_trip(training, tmp_path):
    joints, targets = training
    m = DirectionalErrorModel("head-hand").fit(joints, targets)
    pose = PERSON.point_at(targets[0], errors={"head-hand": (A0, B0)})
    cands = targets[:10]
    d = m.distances(pose, cands)
    assert d.shape == (10,) and np.all(d >= 0)
    path = tmp_path / "m.json"
    m.save(path)
    back = load_model(path)
    assert isinstance(back, DirectionalErrorModel)
    assert np.allclose(back.distances(pose, cands), d)
    # A target behind the hand is never a candidate.
    behind = pose.joints[Joint.RIGHT_HAND] - 2.0 * (targets[0] - pose.joints[Joint.RIGHT_HAND])
    assert m.distances(pose, behind[None])[0] == np.inf


def test_features_and_errors(training):
    joints, targets = training
    origins, rot = body_frames({j: p[:2] for j, p in joints.items()})
    f = direction_features(origins, rot, targets[:3], 2)
    assert f.shape == (2, 3, 6) and np.allclose(f[..., 0], 1.0)
    with pytest.raises(NotFittedError):
        DirectionalErrorModel().distances_batch(joints, targets[:2])
    with pytest.raises(InputError, match="degree"):
        DirectionalErrorModel(degree=9).fit(joints, targets)
    with pytest.raises(InputError, match="usable trials"):
        DirectionalErrorModel(degree=2).fit({j: p[:4] for j, p in joints.items()}, targets[:4])
    with pytest.raises(InputError, match="right_shoulder"):
        DirectionalErrorModel().fit(
            {Joint.HEAD: joints[Joint.HEAD], Joint.RIGHT_HAND: joints[Joint.RIGHT_HAND]}, targets
        )
