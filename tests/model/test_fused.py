"""Known-answer tests of the fused-ray model on simulated people (deixis.sim.people)."""

import numpy as np
import pytest

from deixis.errors import InputError, NotFittedError
from deixis.model import load_model
from deixis.model.angular import AngularErrorModel
from deixis.model.batch import ray_angles
from deixis.model.fused import FusedErrorModel
from deixis.model.metric import chi_threshold
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint

PERSON = SyntheticPerson(height=1.7)
MEAN = np.array([0.15, 0.10, -0.05, -0.08])  # elbow-hand theta, psi; head-hand theta, psi
SD = np.array([0.04, 0.03, 0.02, 0.025])
CORR = np.array(
    [
        [1.0, 0.2, 0.6, 0.0],
        [0.2, 1.0, 0.0, -0.5],
        [0.6, 0.0, 1.0, 0.1],
        [0.0, -0.5, 0.1, 1.0],
    ]
)
COV = CORR * np.outer(SD, SD)


def _poses(targets, errors):
    joints = {j: [] for j in PERSON.rest_pose().joints}
    for t, e in zip(targets, errors, strict=True):
        pose = PERSON.point_at(t, errors={"elbow-hand": (e[0], e[1]), "head-hand": (e[2], e[3])})
        for j, p in pose.joints.items():
            joints[j].append(p)
    return {j: np.stack(p) for j, p in joints.items()}


def _targets(rng, n):
    return np.stack([rng.uniform(1.8, 3.0, n), rng.uniform(-1.0, 1.0, n), rng.uniform(0.5, 1.8, n)], axis=1)


@pytest.fixture(scope="module")
def training():
    rng = np.random.default_rng(11)
    targets = _targets(rng, 400)
    errors = rng.multivariate_normal(MEAN, COV, size=400)
    return _poses(targets, errors), targets


def test_recovers_mean_and_full_covariance(training):
    joints, targets = training
    m = FusedErrorModel(["elbow-hand", "head-hand"], max_error_deg=None).fit(joints, targets)
    assert m.coef_.shape == (1, 4)
    assert np.allclose(m.coef_[0], MEAN, atol=0.006)
    assert np.allclose(np.sqrt(np.diag(m.covariance_)), SD, rtol=0.12)
    corr = m.covariance_ / np.outer(np.sqrt(np.diag(m.covariance_)), np.sqrt(np.diag(m.covariance_)))
    assert np.allclose(corr, CORR, atol=0.12)
    # D^2 of the true targets is chi-square with 4 degrees of freedom: mean 4.
    d = m.distances_batch(joints, targets[:, None, :])[:, 0]
    assert np.mean(d**2) == pytest.approx(4.0, rel=0.15)
    assert m.dof == 4


def test_one_ray_equals_the_papers_full_covariance_model(training):
    joints, targets = training
    fused = FusedErrorModel(["head-hand"], max_error_deg=None).fit(joints, targets)
    angles, _ = ray_angles(joints, ["head-hand"], targets[:, None, :])
    paper = AngularErrorModel("head-hand", covariance="full").fit_angles(angles[:, 0])
    cands = targets[:20]
    pose = PERSON.point_at(targets[0], errors={"head-hand": (0.0, 0.0)})
    assert np.allclose(fused.distances(pose, cands), paper.distances(pose, cands), rtol=1e-3)


def test_fusion_separates_what_one_ray_cannot():
    # The head-hand error is large and varies per trial; the elbow-hand error is twice it plus a little
    # noise. Alone each ray cannot tell two targets 0.15 m apart; together they can.
    rng = np.random.default_rng(5)
    n = 150
    targets = _targets(rng, n)
    e_hh = rng.normal(0.0, 0.08, size=(n, 2))
    e_eh = 2.0 * e_hh + rng.normal(0.0, 0.004, size=(n, 2))
    joints = _poses(targets, np.concatenate([e_eh, e_hh], axis=1))
    train = slice(0, 100)
    test = slice(100, n)
    tr = {j: p[train] for j, p in joints.items()}
    te = {j: p[test] for j, p in joints.items()}
    side = np.cross(targets[test] - te[Joint.HEAD], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    cands = np.stack([targets[test], targets[test] + 0.15 * side], axis=1)
    fused = FusedErrorModel(["elbow-hand", "head-hand"], max_error_deg=None).fit(tr, targets[train])
    single = FusedErrorModel(["head-hand"], max_error_deg=None).fit(tr, targets[train])
    acc_fused = np.mean(np.argmin(fused.distances_batch(te, cands), axis=1) == 0)
    acc_single = np.mean(np.argmin(single.distances_batch(te, cands), axis=1) == 0)
    assert acc_fused > 0.95
    assert acc_single < 0.85


def test_round_trip_and_pose_interface(training, tmp_path):
    joints, targets = training
    m = FusedErrorModel(["elbow-hand", "head-hand"], degree=1).fit(joints, targets)
    path = tmp_path / "fused.json"
    m.save(path)
    back = load_model(path)
    assert isinstance(back, FusedErrorModel) and back.rays == ("elbow-hand", "head-hand")
    pose = PERSON.point_at(targets[3], errors={"elbow-hand": (0.1, 0.1), "head-hand": (0.0, 0.0)})
    assert np.allclose(back.distances(pose, targets[:5]), m.distances(pose, targets[:5]))
    assert np.allclose(m.distances(pose, targets[:5], correction=False).shape, (5,))


def test_chi_threshold():
    assert chi_threshold(2) == 2.0
    assert chi_threshold(4) > 2.0
    assert chi_threshold(8) > chi_threshold(4)


def test_bad_inputs(training):
    joints, targets = training
    with pytest.raises(InputError, match="distinct"):
        FusedErrorModel(["head-hand", "head-hand"]).fit(joints, targets)
    with pytest.raises(NotFittedError):
        FusedErrorModel().distances_batch(joints, targets[:3])
    with pytest.raises(InputError, match="shape"):
        FusedErrorModel(["head-hand"]).fit(joints, targets[:5])
