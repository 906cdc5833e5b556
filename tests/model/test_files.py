"""Model files: every malformed file is one DataFormatError that names the file and the field."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from data.synthetic_trials import constant_errors, make_dataset
from deixis.errors import DataFormatError, DeixisError
from deixis.model import KINDS, AdaptiveErrorModel, AngularErrorModel, load_model, read_model_file
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import FusedErrorModel


def _fitted() -> dict[str, dict]:
    ds = make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=1, seed=6)
    args = {"up": ds.up, "subjects": ds.subject, "target_ids": ds.target}
    joints, targets = dict(ds.joints), ds.target_positions()
    models = {
        "angular": AngularErrorModel("head-hand", per_target=True),
        "directional": DirectionalErrorModel("head-hand"),
        "fused": FusedErrorModel(["elbow-hand", "head-hand"], degree=1),
        "adaptive": AdaptiveErrorModel(["elbow-hand", "head-hand"], degree=1),
    }
    return {k: m.fit(joints, targets, **args).to_dict() for k, m in models.items()}


VALID = _fitted()
POSE_DATASET = make_dataset(constant_errors(), n_subjects=1, reps=1, seed=1)


def write(tmp_path, data, name="m.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def refused(path, field=None):
    with pytest.raises(DataFormatError) as info:
        read_model_file(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    if field is not None:
        assert f"field {field!r}" in message, message
    return message


@pytest.mark.parametrize("kind", list(VALID))
def test_the_valid_files_load(kind, tmp_path):
    model = read_model_file(write(tmp_path, VALID[kind]))
    assert type(model) is KINDS[kind]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json", "invalid JSON at line 1"),
        ("[" * 100_000 + "]" * 100_000, "nested deeper than"),
        ("[1, 2]", "not a deixis model file"),
        ('{"format": "other"}', "not a deixis model file"),
        (
            '{"format": "deixis.model", "version": 2, "kind": "angular"}',
            "version 2; this deixis reads version 1",
        ),
        (
            '{"format": "deixis.model", "kind": "weird"}',
            "unknown model kind 'weird'; known: angular, directional",
        ),
        ('{"format": "deixis.model", "kind": ["angular"]}', "unknown model kind"),
        (
            f'{{"format": "deixis.model", "kind": "angular", "ray": "head-hand", "n_samples": 1{"0" * 400}}}',
            "out of range",
        ),
        (
            '{"format": "deixis.model", "kind": "angular", "ray": "head-hand", "mean_deg": [1e400, 0]}',
            "out of range",
        ),
    ],
)
def test_files_that_are_not_models(tmp_path, content, message):
    assert message in refused(write(tmp_path, content))


def test_missing_model_file(tmp_path):
    assert "model file not found" in refused(tmp_path / "missing.json")


NAN, INF = math.nan, math.inf

# (kind, field, bad value, words of the message)
BAD_FIELDS = [
    ("angular", "ray", 5, "expected text"),
    ("angular", "ray", "tail-ear", "unknown joint 'tail'"),
    ("angular", "frame", "upside-down", "unknown hand frame"),
    ("angular", "metric", "bogus", "unknown metric"),
    ("angular", "units", "radians", "expected 'degrees'"),
    ("angular", "mean_deg", "abc", "2 finite numbers"),
    ("angular", "mean_deg", [1.0, 2.0, 3.0], "got shape (3,)"),
    ("angular", "mean_deg", [NAN, 0.0], "finite"),
    ("angular", "mean_deg", [1e300, 0.0], "magnitude <= 180"),
    ("angular", "mean_deg", [True, 0.0], "finite numbers"),
    ("angular", "std_deg", [-1.0, 2.0], "positive"),
    ("angular", "std_deg", [INF, 2.0], "finite"),
    ("angular", "covariance_deg2", [[1.0, 2.0], [2.0, 1.0]], "positive definite"),
    ("angular", "covariance_deg2", [[1.0, 0.5], [0.4, 1.0]], "not symmetric"),
    ("angular", "n_samples", -3, "an integer"),
    ("angular", "n_samples", 1.5, "an integer"),
    ("angular", "per_target", [], "expected a JSON object"),
    ("angular", "notes", "one note", "a list of text"),
    ("angular", "up", [0.0, 0.0, 0.0], "non-zero"),
    ("directional", "degree", 9, "an integer in 0..6"),
    ("directional", "degree", True, "an integer"),
    ("directional", "coef", [[0.0, 0.0]], "3 x 2"),
    ("directional", "var_floor", [0.0, 1e-4], "positive"),
    ("directional", "var_ceiling", [1e-9, 1e-9], "values >= var_floor"),
    ("directional", "spread_coef", [[1e5, 0.0], [0.0, 0.0], [0.0, 0.0]], "magnitude <= 100"),
    ("directional", "alpha", -1.0, "a finite number in [0, 1e+06]"),
    ("directional", "spread", "false", "true or false"),
    ("directional", "max_error_deg", 0, "(0, 180]"),
    ("directional", "max_error_deg", "60", "or null"),
    ("fused", "rays", "head-hand", "a non-empty list of ray names"),
    ("fused", "rays", [], "a non-empty list"),
    ("fused", "rays", ["head-hand", "head-hand"], "distinct"),
    ("fused", "covariance", [[1.0, 0.0], [0.0, 1.0]], "4 x 4"),
    ("fused", "shrinkage", 2.0, "[0, 1]"),
    ("fused", "coef", None, "finite numbers"),
    ("adaptive", "within_covariance", (-np.eye(4)).tolist(), "positive definite"),
    ("adaptive", "prior_scale", 0.0, "(0, 1e+06]"),
    ("adaptive", "theta", [0.0] * 5, "12 finite numbers"),
    ("adaptive", "posterior_covariance", np.full((12, 12), NAN).tolist(), "finite"),
    ("adaptive", "n_updates", "2", "an integer"),
]


@pytest.mark.parametrize(("kind", "field", "value", "words"), BAD_FIELDS)
def test_a_malformed_field_is_named(tmp_path, kind, field, value, words):
    data = {**VALID[kind], field: value}
    message = refused(write(tmp_path, data))
    assert words in message, message
    # The field is named, unless the check is of the parameters together (a ray's joints, ...).
    named = f"field {field!r}" in message or field in message
    assert named, message


REQUIRED = [(k, f) for k in VALID for f in ("ray", "rays", "coef", "mean_deg", "std_deg") if f in VALID[k]]


@pytest.mark.parametrize(("kind", "field"), REQUIRED)
def test_a_missing_field_is_named(tmp_path, kind, field):
    data = {k: v for k, v in VALID[kind].items() if k != field}
    assert "it is missing" in refused(write(tmp_path, data), field)


def test_a_per_target_entry_is_named_by_its_path(tmp_path):
    data = json.loads(json.dumps(VALID["angular"]))
    first = next(iter(data["per_target"]))
    del data["per_target"][first]["covariance_deg2"]
    refused(write(tmp_path, data), f"per_target.{first}.covariance_deg2")


def test_from_dict_without_a_file_names_the_source():
    with pytest.raises(DataFormatError, match=r"^robot message: field 'std_deg'"):
        AngularErrorModel.from_dict({**VALID["angular"], "std_deg": [0, 1]}, source="robot message")


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(list(VALID)), st.data())
def test_any_mutated_file_loads_and_scores_or_is_one_data_format_error(tmp_path, kind, data):
    content = dict(VALID[kind])
    field = data.draw(st.sampled_from(sorted(content)))
    content[field] = data.draw(json_values)
    path = tmp_path / "mutated.json"
    path.write_text(json.dumps(content))
    try:
        model = load_model(path)
    except DataFormatError as err:
        assert str(err).startswith(f"{path}: ")
        return
    # A file that loads is a model that scores (or refuses with one of ours).
    try:
        d = model.distances(POSE_DATASET.pose(0), POSE_DATASET.target_points, arm="right")
    except DeixisError:
        return
    assert d.shape == (len(POSE_DATASET.targets),)
    assert not np.any(np.isnan(d))
