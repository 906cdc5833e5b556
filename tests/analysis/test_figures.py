import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.analysis.figures import figure5, figure6
from deixis.analysis.tables import analyze
from deixis.errors import InputError
from deixis.outputs import MARKER


@pytest.fixture(scope="module")
def dataset():
    return make_dataset(constant_errors(), n_subjects=2, reps=1, radius=0.065)


def test_analyze_writes_tables_and_figures(tmp_path, dataset):
    seen = []
    out = analyze(dataset, tmp_path / "report", progress=lambda d, t, label: seen.append((d, t)))
    names = sorted(p.name for p in out.files)
    assert names == sorted(
        [
            "angular_errors.md",
            "angular_errors.csv",
            "figure5_elbow-hand.png",
            "figure5_head-hand.png",
            "figure5_head-index.png",
            "figure5_shoulder-index.png",
            "figure6.png",
        ]
    )
    for p in out.files:
        assert p.stat().st_size > 100
    assert (tmp_path / "report" / "figure6.png").read_bytes()[:4] == b"\x89PNG"
    assert seen[-1][0] == seen[-1][1]
    # Only the marker that lets a later run replace the folder; no temporary file anywhere.
    assert [p.name for p in (tmp_path / "report").glob(".*")] == [MARKER]
    assert not list(tmp_path.glob(".*"))


def test_figures_directly(tmp_path, dataset):
    assert figure5(dataset, "head-hand", tmp_path / "f5.png", columns=4).exists()
    assert figure6(dataset, ["head-hand"], tmp_path / "f6.png").exists()
    with pytest.raises(InputError):
        figure6(dataset, [], tmp_path / "x.png")


def test_analyze_rejects_missing_rays(tmp_path, dataset):
    with pytest.raises(InputError, match="eye-index"):
        analyze(dataset, tmp_path / "r", rays=["eye-index"], figures=False)


def test_analyze_leaves_nothing_when_a_figure_fails(tmp_path, dataset, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("figure 6 failed")

    monkeypatch.setattr("deixis.analysis.figures.figure6", broken)
    with pytest.raises(RuntimeError, match="figure 6"):
        analyze(dataset, tmp_path / "report", rays=["head-hand"])
    assert list(tmp_path.iterdir()) == []  # neither a partial report nor a temporary folder


def test_figures_are_the_bytes_matplotlib_writes(tmp_path, dataset, monkeypatch):
    # The atomic write must not change a byte: the same figure saved by matplotlib to a path directly.
    import matplotlib.pyplot as plt

    saved = []
    original = plt.Figure.savefig

    def twice(fig, fname, **kwargs):
        direct = tmp_path / "direct.png"
        original(fig, direct, **{k: v for k, v in kwargs.items() if k != "format"})
        saved.append(direct.read_bytes())
        return original(fig, fname, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", twice)
    path = figure6(dataset, ["head-hand"], tmp_path / "f6.png")
    assert saved and path.read_bytes() == saved[0]
