import numpy as np
import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.analysis.errors import (
    angular_errors,
    angular_statistics,
    perpendicular_distances,
    sight_plane_intersections,
    sphere_hits,
)
from deixis.analysis.tables import angular_csv, angular_markdown
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.skeleton.joints import Joint


def _one_ray_dataset(direction, target=(3.0, 0.0, 1.6), radius=None):
    # Head at the origin's height, hand 0.6 m ahead of it, pointing along ``direction``.
    head = np.array([0.0, 0.0, 1.6])
    hand = head + np.array([0.6, 0.0, 0.0])
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    return TrialsDataset(
        np.array(["a"]),
        np.array(["1"]),
        np.array([0.0]),
        np.array(["t"]),
        {Joint.HEAD: head[None], Joint.RIGHT_HAND: hand[None], Joint.RIGHT_ELBOW: (hand - 0.3 * d)[None]},
        {"t": np.asarray(target, dtype=float)},
        radius={"t": radius} if radius else None,
    )


def test_sight_plane_known_answer():
    # The target is 3 m ahead; the elbow-hand ray through the hand (0.6 m ahead) aims 5 degrees to the
    # person's right (-y) and 2 degrees up: it crosses the target's plane 2.4 m further on.
    a, b = np.deg2rad(5.0), np.deg2rad(2.0)
    ds = _one_ray_dataset([1.0, -np.tan(a), np.tan(b)])
    hits = sight_plane_intersections(ds, "elbow-hand")
    assert hits.valid[0]
    assert hits.uv[0, 0] == pytest.approx(2.4 * np.tan(a), abs=1e-9)  # u: to the right
    assert hits.uv[0, 1] == pytest.approx(2.4 * np.tan(b), abs=1e-9)  # v: up
    assert hits.distance[0] == pytest.approx(np.hypot(*hits.uv[0]))
    # The target is left of and below that ray: theta < 0, psi > 0 (conventions: deixis.geometry).
    angles, valid = angular_errors(ds, "elbow-hand")
    assert valid[0] and angles[0, 0] < 0 and angles[0, 1] > 0


def test_sight_plane_behind_and_sphere():
    away = _one_ray_dataset([-1.0, 0.0, 0.0], radius=0.1)
    assert not sight_plane_intersections(away, "elbow-hand").valid[0]
    assert not angular_errors(away, "elbow-hand")[1][0]
    assert not sphere_hits(away, "elbow-hand")[0]
    straight = _one_ray_dataset([1.0, 0.0, 0.0], radius=0.1)
    assert sphere_hits(straight, "elbow-hand")[0]
    assert np.allclose(sight_plane_intersections(straight, "elbow-hand").uv, 0.0)
    with pytest.raises(InputError, match="radius"):
        sphere_hits(_one_ray_dataset([1.0, 0, 0]), "elbow-hand")


def test_perpendicular_distances():
    o = np.zeros((1, 3))
    d = np.array([[1.0, 0.0, 0.0]])
    pts = np.array([[2.0, 0.5, 0.0], [-1.0, 0.0, 0.0], [3.0, 0.0, -0.2]])
    assert np.allclose(perpendicular_distances(o, d, pts), [[0.5, np.inf, 0.2]])


@pytest.fixture(scope="module")
def dataset():
    return make_dataset(constant_errors(eh=(0.15, 0.10), hh=(-0.05, -0.08), sd=0.01), n_subjects=2, reps=2)


def test_angular_statistics_recover_simulated_errors(dataset):
    stats = angular_statistics(dataset, ["elbow-hand", "head-hand"])
    assert len(stats) == 2 * (len(dataset.targets) + 1)
    by = {(s.method, s.target): s for s in stats}
    eh, hh = by[("elbow-hand", "ALL")], by[("head-hand", "ALL")]
    assert eh.mean_deg == pytest.approx(np.rad2deg([0.15, 0.10]), abs=0.3)
    assert hh.mean_deg == pytest.approx(np.rad2deg([-0.05, -0.08]), abs=0.3)
    assert eh.std_deg == pytest.approx(np.rad2deg([0.01, 0.01]), rel=0.35)
    assert eh.n == dataset.n_rows and eh.n_invalid == 0


def test_tables_layout(dataset):
    stats = angular_statistics(dataset, ["elbow-hand", "head-hand"])
    md = angular_markdown(stats, targets_per_block=4)
    blocks = md.strip().split("\n\n")
    assert len(blocks) == int(np.ceil((len(dataset.targets) + 1) / 4))
    assert blocks[0].splitlines()[0].startswith("| method | T00 θ μ | θ σ | ψ μ | ψ σ | T01 θ μ")
    assert "| elbow-hand |" in blocks[0] and "ALL θ μ" in blocks[-1]
    csv = angular_csv(stats).splitlines()
    assert csv[0] == "method,target,theta_mean_deg,theta_std_deg,psi_mean_deg,psi_std_deg,n,n_invalid"
    assert len(csv) == 1 + len(stats)
    with pytest.raises(InputError):
        angular_markdown([])
