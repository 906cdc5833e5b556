"""The estimator family: every model has the same parameters protocol, fit, fitted check, files, repr."""

import inspect

import numpy as np
import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.errors import InputError, NotFittedError
from deixis.model import (
    KINDS,
    AdaptiveErrorModel,
    AngularErrorModel,
    DirectionalErrorModel,
    ErrorModel,
    FusedErrorModel,
    PointingModel,
    clone,
    load_model,
)
from deixis.skeleton.joints import Joint

# One configured (non-default) instance of every kind.
CONFIGURED = {
    "angular": lambda: AngularErrorModel("head-index", metric="paper", covariance="full", per_target=True),
    "directional": lambda: DirectionalErrorModel("elbow-hand", degree=2, alpha=0.01, spread=False),
    "fused": lambda: FusedErrorModel(["elbow-hand", "head-hand"], degree=1, shrinkage=0.2),
    "adaptive": lambda: AdaptiveErrorModel(["head-hand", "head-index"], degree=0, prior_scale=2.0),
}


@pytest.fixture(scope="module")
def dataset():
    return make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=2, seed=8)


def fit_args(ds):
    return {
        "joints": dict(ds.joints),
        "targets": ds.target_positions(),
        "up": ds.up,
        "arm": "right",
        "subjects": ds.subject,
        "target_ids": ds.target,
    }


def test_every_kind_is_in_the_table_and_configured_here():
    assert set(KINDS) == set(CONFIGURED)
    assert all(KINDS[k].kind == k for k in KINDS)


@pytest.mark.parametrize("kind", list(CONFIGURED))
def test_parameters_are_stored_under_their_init_names(kind):
    model = CONFIGURED[kind]()
    names = inspect.signature(type(model).__init__).parameters
    params = model.get_params()
    assert list(params) == [n for n in names if n != "self"]
    assert all(getattr(model, n) is params[n] for n in params)
    # A fresh instance from the parameters equals the original, parameter for parameter.
    again = type(model)(**params)
    assert again.get_params() == params


@pytest.mark.parametrize("kind", list(CONFIGURED))
def test_clone_is_unfitted_with_equal_independent_parameters(kind, dataset):
    model = CONFIGURED[kind]().fit(**fit_args(dataset))
    copy = clone(model)
    assert type(copy) is type(model) and copy.get_params() == model.get_params()
    assert model.is_fitted and not copy.is_fitted
    with pytest.raises(NotFittedError, match=f"this {type(model).__name__} is not fitted yet"):
        copy.to_dict()
    copy.set_params(max_error_deg=30.0) if "max_error_deg" in copy.get_params() else copy.set_params(
        frame="axis-angle"
    )
    assert copy.get_params() != model.get_params()


def test_set_params_refuses_unknown_names():
    with pytest.raises(InputError, match="has no parameter 'rays_param'; its parameters: rays, degree"):
        FusedErrorModel().set_params(rays_param=("head-hand",))
    assert FusedErrorModel().set_params(degree=2).degree == 2


def test_one_fit_signature_for_the_whole_family():
    ref = inspect.signature(ErrorModel.fit)
    for cls in KINDS.values():
        sig = inspect.signature(cls.fit)
        assert list(sig.parameters) == list(ref.parameters), cls.__name__
        assert all(sig.parameters[n].kind == ref.parameters[n].kind for n in ref.parameters), cls.__name__


@pytest.mark.parametrize("kind", list(CONFIGURED))
def test_fit_save_load_round_trip_and_the_resolvers_protocol(kind, dataset, tmp_path):
    model = CONFIGURED[kind]().fit(**fit_args(dataset))
    assert isinstance(model, PointingModel)
    assert model.dof == 2 * len(model.rays)
    path = model.save(tmp_path / f"{kind}.json")
    back = load_model(path)
    assert type(back) is type(model) and back.get_params() == model.get_params()
    pose = dataset.pose(0)
    points = dataset.target_points
    assert np.allclose(back.distances(pose, points, arm="right"), model.distances(pose, points, arm="right"))
    assert model.update(pose, points[0]) is model.adapts
    assert repr(model).startswith(f"{type(model).__name__}(") and "rays_param" not in repr(model)
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("kind", list(CONFIGURED))
def test_each_model_says_which_joints_it_needs(kind, dataset):
    model = CONFIGURED[kind]()
    needed = model.required_joints("right")
    assert needed <= set(dataset.joints)
    missing = next(iter(needed))
    joints = {j: p for j, p in dataset.joints.items() if j != missing}
    with pytest.raises(InputError, match=missing.value):
        model.fit(**{**fit_args(dataset), "joints": joints})


def test_required_joints_follow_the_arm_and_the_body_frame():
    assert AngularErrorModel("elbow-hand").required_joints("left") == {Joint.LEFT_ELBOW, Joint.LEFT_HAND}
    body = {Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER, Joint.HEAD}
    assert FusedErrorModel(["head-index"], degree=0).required_joints() == {Joint.HEAD, Joint.RIGHT_INDEX_TIP}
    assert FusedErrorModel(["head-index"], degree=1).required_joints() >= body
    assert DirectionalErrorModel("head-index").required_joints() >= body


def test_parameters_are_checked_when_fitting(dataset):
    with pytest.raises(InputError, match="max_error_deg must be in"):
        DirectionalErrorModel(max_error_deg=-5.0).fit(**fit_args(dataset))
    with pytest.raises(InputError, match="a sequence of ray names"):
        FusedErrorModel(rays=7).fit(**fit_args(dataset))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="alpha must be a finite number"):
        AdaptiveErrorModel(alpha=float("nan")).fit(**fit_args(dataset))
    with pytest.raises(InputError, match="unknown joint"):
        DirectionalErrorModel(origin="tail").fit(**fit_args(dataset))
