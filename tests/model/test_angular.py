import json

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError, NotFittedError
from deixis.model import AngularErrorModel, load_model, mahalanobis, read_model_file
from deixis.sim.people import SyntheticPerson, sample_errors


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
    m = AngularErrorModel("head-hand").fit(np.array(angles))
    assert np.allclose(np.rad2deg(m.mean_), np.rad2deg(truth.mean_), atol=1.0)
    assert np.allclose(np.rad2deg(m.std_), np.rad2deg(truth.std_), rtol=0.1)


def test_per_target_and_full_covariance():
    rng = np.random.default_rng(0)
    a = rng.multivariate_normal([0.1, -0.05], [[0.01, 0.006], [0.006, 0.01]], size=2000)
    labels = np.where(np.arange(2000) % 2 == 0, "T1", "T2")
    m = AngularErrorModel(covariance="full", per_target=True).fit(a, labels)
    assert set(m.per_target_) == {"T1", "T2"}
    assert np.isclose(m.covariance_[0, 1], 0.006, atol=0.001)
    t1 = m.for_target("T1")
    assert t1.n_samples_ == 1000
    with pytest.raises(InputError, match="no statistics for target"):
        m.for_target("T9")


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    m = AngularErrorModel("head-index", metric="paper", per_target=True).fit(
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
        AngularErrorModel().fit(np.zeros((5, 3)))
    with pytest.raises(InputError, match="row 1"):
        AngularErrorModel().fit([[0.0, 0.0], [np.nan, 0.0], [0.1, 0.1]])
    with pytest.raises(InputError, match="at least 2"):
        AngularErrorModel().fit([[0.0, 0.0]])
    with pytest.raises(InputError, match="unknown metric"):
        AngularErrorModel(metric="bogus").fit(np.zeros((3, 2)))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json", "not a readable JSON"),
        ('{"format": "other"}', "not a deixis model file"),
        ('{"format": "deixis.model", "kind": "weird"}', "unknown model kind"),
        ('{"format": "deixis.model", "kind": "angular", "ray": "elbow-hand"}', "malformed angular model"),
        (
            '{"format": "deixis.model", "kind": "angular", "ray": "elbow-hand", "mean_deg": [0, 0], '
            '"std_deg": [-1, 2]}',
            "malformed angular model",
        ),
    ],
)
def test_bad_model_files(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(DataFormatError, match=message):
        read_model_file(path)


def test_missing_model_file(tmp_path):
    with pytest.raises(DataFormatError, match="no such model file"):
        read_model_file(tmp_path / "missing.json")


def test_json_is_plain_degrees():
    data = AngularErrorModel.from_preset("MS-Elbow-Hand").to_dict()
    text = json.dumps(data)
    assert data["mean_deg"] == pytest.approx([-11.3, 8.5])
    assert json.loads(text)["kind"] == "angular"
