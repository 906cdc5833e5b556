import json

import numpy as np
import pytest

from deixis.errors import InputError, NotFittedError
from deixis.model import AngularErrorModel, load_model, mahalanobis, read_model_file
from deixis.sim.people import SyntheticPerson, sample_errors
from deixis.skeleton.joints import Joint


def test_hand_computed_distance():
    # sigma = (2, 4) degrees, residual = (2, 4) degrees -> D = sqrt(1 + 1).
    cov = np.diag(np.deg2rad([2.0, 4.0]) ** 2)
    d = mahalanobis(np.deg2rad([2.0, 4.0]), cov)
    assert np.isclose(d, np.sqrt(2.0))
    # The paper's literal S = diag(sigma) in degrees: sqrt(2^2/2 + 4^2/4) = sqrt(6).
    assert np.isclose(mahalanobis(np.deg2rad([2.0, 4.0]), cov, metric="paper"), np.sqrt(6.0))


def test_correction_subtracts_the_mean():
    m = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    at_mean = m.distance_from_angles(m.mean_)
    assert np.isclose(at_mean, 0.0)
    uncorrected = m.distance_from_angles(m.mean_, correction=False)
    expected = np.sqrt(np.sum(m.mean_**2 / m.std_**2))
    assert np.isclose(uncorrected, expected)


def test_fit_recovers_generating_statistics_from_simulated_people():
    rng = np.random.default_rng(42)
    truth = AngularErrorModel.from_preset("NI-Head-Hand/T2")
    person = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(-1.0, 0.0, 0.0))
    angles = []
    for _ in range(400):
        target = np.array([rng.uniform(0.8, 1.2), rng.uniform(-0.4, 0.4), 0.75])
        errors = sample_errors({"head-hand": truth}, rng)
        pose = person.point_at(target, errors=errors)
        a, _ = AngularErrorModel("head-hand").target_angles(pose, target[None])
        angles.append(a[0])
    m = AngularErrorModel("head-hand").fit_angles(np.array(angles))
    assert np.allclose(np.rad2deg(m.mean_), np.rad2deg(truth.mean_), atol=1.0)
    assert np.allclose(np.rad2deg(m.std_), np.rad2deg(truth.std_), rtol=0.1)


def test_fit_from_postures_equals_fit_from_their_angles():
    rng = np.random.default_rng(5)
    truth = AngularErrorModel.from_preset("NI-Elbow-Hand/T3")
    person = SyntheticPerson(position=(0.0, 0.0, 0.0), facing=(1.0, 0.0, 0.0))
    targets = np.stack(
        [rng.uniform(1.5, 3.0, 60), rng.uniform(-1.0, 1.0, 60), rng.uniform(0.5, 1.5, 60)], axis=1
    )
    poses = [person.point_at(t, errors=sample_errors({"elbow-hand": truth}, rng)) for t in targets]
    joints = {j: np.stack([p.joints[j] for p in poses]) for j in poses[0].joints}
    # One target behind the hand: left out of the statistics, and said so.
    targets[7] = poses[7].joints[Joint.RIGHT_HAND] - (targets[7] - poses[7].joints[Joint.RIGHT_HAND])
    labels = np.where(np.arange(60) % 2 == 0, "A", "B")
    m = AngularErrorModel("elbow-hand", per_target=True).fit(joints, targets, target_ids=labels)
    keep = np.arange(60) != 7
    angles = np.array(
        [
            AngularErrorModel("elbow-hand").target_angles(p, t[None])[0][0]
            for p, t in zip(poses, targets, strict=True)
        ]
    )
    ref = AngularErrorModel("elbow-hand", per_target=True).fit_angles(angles[keep], labels[keep])
    assert np.allclose(m.mean_, ref.mean_) and np.allclose(m.covariance_, ref.covariance_)
    assert m.n_samples_ == 59 and m.per_target_["B"].n_samples == 29  # row 7 was a B
    assert m.notes_ == ["1 of 60 rows left out: 1 with the target behind the hand"]
    # The batch scores of every posture are the single-pose scores.
    batch = m.distances_batch(joints, targets[:5])
    single = np.stack([m.distances(p, targets[:5]) for p in poses])
    assert np.allclose(batch, single)
    with pytest.raises(InputError, match="to fit from angles use fit_angles"):
        AngularErrorModel().fit(angles, targets)  # type: ignore[arg-type]


def test_per_target_statistics_score_each_candidate_with_its_own():
    m = AngularErrorModel("head-hand", per_target=True)
    a = np.array([[0.10, 0.0], [0.12, 0.0], [0.11, 0.01], [-0.1, 0.0], [-0.12, 0.0], [-0.11, -0.01]])
    m.fit_angles(a, ["L", "L", "L", "R", "R", "R"])
    angles = np.array([[[0.11, 0.0033], [-0.11, -0.0033], [0.0, 0.0]]])  # at L's mean, R's mean; pooled's
    d = m._per_target_distances(angles, ["L", "R", "unknown"], correction=True)
    assert d[0, 0] == pytest.approx(d[0, 1]) and d[0, 0] < 1.0  # each at its own mean (same spreads)
    pooled = m.distance_from_angles(angles[0, 2])
    # The unknown candidate gets the pooled statistics, and the effective distance's log-det term.
    logdet = np.linalg.slogdet(m.covariance_)[1] - np.linalg.slogdet(m.per_target_["L"].covariance)[1]
    assert d[0, 2] ** 2 == pytest.approx(pooled**2 + logdet)
    assert m.per_target_coverage(["L", "x", "R"]) == ("L", "R")


def test_per_target_and_full_covariance():
    rng = np.random.default_rng(0)
    a = rng.multivariate_normal([0.1, -0.05], [[0.01, 0.006], [0.006, 0.01]], size=2000)
    labels = np.where(np.arange(2000) % 2 == 0, "T1", "T2")
    m = AngularErrorModel(covariance="full", per_target=True).fit_angles(a, labels)
    assert set(m.per_target_) == {"T1", "T2"}
    assert np.isclose(m.covariance_[0, 1], 0.006, atol=0.001)
    t1 = m.for_target("T1")
    assert t1.n_samples_ == 1000
    with pytest.raises(InputError, match="no statistics for target"):
        m.for_target("T9")


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    m = AngularErrorModel("head-index", metric="paper", per_target=True).fit_angles(
        rng.normal(size=(50, 2)) * 0.1, ["A"] * 25 + ["B"] * 25
    )
    path = tmp_path / "m.json"
    m.save(path)
    loaded = read_model_file(path)
    assert isinstance(loaded, AngularErrorModel)
    assert np.allclose(loaded.mean_, m.mean_) and np.allclose(loaded.covariance_, m.covariance_)
    assert loaded.metric == "paper" and loaded.rays == ("head-index",)
    assert np.allclose(loaded.per_target_["B"].std, m.per_target_["B"].std)
    assert isinstance(load_model(path), AngularErrorModel)
    assert not list(tmp_path.glob("*.tmp"))


def test_unfitted_model_raises_not_fitted():
    with pytest.raises(NotFittedError, match="not fitted"):
        AngularErrorModel().distance_from_angles([0.0, 0.0])


def test_fit_rejects_bad_input():
    with pytest.raises(InputError, match="shape"):
        AngularErrorModel().fit_angles(np.zeros((5, 3)))
    with pytest.raises(InputError, match="row 1"):
        AngularErrorModel().fit_angles([[0.0, 0.0], [np.nan, 0.0], [0.1, 0.1]])
    with pytest.raises(InputError, match="at least 2"):
        AngularErrorModel().fit_angles([[0.0, 0.0]])
    with pytest.raises(InputError, match="unknown metric"):
        AngularErrorModel(metric="bogus").fit_angles(np.zeros((3, 2)))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="target ids"):
        AngularErrorModel(per_target=True).fit_angles(np.zeros((3, 2)))


def test_json_is_plain_degrees():
    data = AngularErrorModel.from_preset("MS-Elbow-Hand").to_dict()
    text = json.dumps(data)
    assert data["mean_deg"] == pytest.approx([-11.3, 8.5])
    assert json.loads(text)["kind"] == "angular"
