"""The Sec. 8 object separation experiment: structure, perception in the loop, summaries, outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deixis.analysis.separation import (
    SEPARATIONS,
    FramePerception,
    SeparationConfig,
    SeparationResult,
    SeparationRow,
    run_separation,
    write_separation,
)
from deixis.errors import InputError


@pytest.fixture(scope="module")
def small() -> SeparationResult:
    return run_separation(SeparationConfig(separations=(0.02, 0.3), gestures=3, seed=1))


def test_the_papers_separations() -> None:
    cm = [round(s * 100) for s in SEPARATIONS]
    assert cm == [*range(2, 16), 20, 25, 30]


def test_rows_and_perception(small: SeparationResult) -> None:
    # 2 separations x 2 cans x 3 gestures x 2 rays x corrected/uncorrected.
    assert len(small.rows) == 2 * 2 * 3 * 2 * 2
    assert small.rays == ("elbow-hand", "head-hand")
    assert all(f.matched and f.n_objects == 2 for f in small.frames)
    # The perceived centroid is the visible surface's: about 2 r / pi in front of the axis, not on it.
    offsets = [o for f in small.frames for o in f.centroid_offsets]
    assert all(0.005 < o < 0.035 for o in offsets)
    assert {r.target for r in small.rows} == {"can A", "can B"}
    assert all(np.isfinite(r.d_intended) and np.isfinite(r.d_other) for r in small.rows)


def test_far_apart_the_intended_can_is_nearer(small: SeparationResult) -> None:
    far = [r for r in small.rows if r.separation == 0.3 and r.corrected]
    assert np.mean([r.d_intended < r.d_other for r in far]) >= 0.9
    near = [r for r in small.rows if r.separation == 0.02 and r.corrected]
    assert np.mean([r.d_other for r in far]) > np.mean([r.d_other for r in near])


def test_reproducible() -> None:
    cfg = SeparationConfig(separations=(0.05,), gestures=1, seed=7)
    a, b = run_separation(cfg), run_separation(cfg)
    assert [r.d_other for r in a.rows] == [r.d_other for r in b.rows]


def test_paper_metric_is_larger() -> None:
    cfg = {"separations": (0.1,), "gestures": 2, "seed": 3}
    proper = run_separation(SeparationConfig(**cfg))  # type: ignore[arg-type]
    paper = run_separation(SeparationConfig(metric="paper", **cfg))  # type: ignore[arg-type]
    # sigma > 1 degree, so the literal S = diag(sigma) formula gives larger D (see deixis.model.angular).
    assert np.mean([r.d_other for r in paper.rows]) > np.mean([r.d_other for r in proper.rows])


def _row(sep: float, d_other: float, decision: str = "unique") -> SeparationRow:
    return SeparationRow(sep, "can A", 0, "elbow-hand", True, 0.5, d_other, decision, "can A")


def test_ambiguity_ends_known_answer() -> None:
    cfg = SeparationConfig(separations=(0.02, 0.03, 0.04, 0.05), gestures=1)
    rows = (_row(0.02, 1.0, "ambiguous"), _row(0.03, 2.5), _row(0.04, 1.9), _row(0.05, 3.0))
    res = SeparationResult(rows, (FramePerception(0.02, 2, True),), cfg)
    assert res.ambiguity_ends("elbow-hand") == 0.05  # 4 cm still has the other can within 2
    assert res.decision_ambiguity_ends("elbow-hand") == 0.03
    never = SeparationResult((_row(0.05, 1.0),), (), SeparationConfig(separations=(0.05,), gestures=1))
    assert never.ambiguity_ends("elbow-hand") is None
    assert res.summary()[0]["other_within_thresh"] == 1.0


def test_outputs(tmp_path: Path, small: SeparationResult) -> None:
    paths = write_separation(small, tmp_path / "out")
    assert paths["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = paths["csv"].read_text().splitlines()[0]
    assert header.startswith("separation_cm,target,gesture,ray,corrected,d_intended,d_other")
    assert len(paths["csv"].read_text().splitlines()) == len(small.rows) + 1
    md = paths["markdown"].read_text()
    assert "simulation" in md and "| 30 | head-hand |" in md
    data = json.loads(paths["json"].read_text())
    assert data["simulation"] is True and set(data["ambiguity_ends"]) == {
        "elbow-hand/corrected", "elbow-hand/uncorrected", "head-hand/corrected", "head-hand/uncorrected"
    }  # fmt: skip


def test_config_validation() -> None:
    with pytest.raises(InputError):
        SeparationConfig(separations=())
    with pytest.raises(InputError):
        SeparationConfig(gestures=0)
    with pytest.raises(InputError):
        SeparationConfig(metric="euclid")  # type: ignore[arg-type]


def test_outputs_appear_whole_and_replace_only_their_own(tmp_path: Path, small: SeparationResult) -> None:
    from deixis.errors import OutputError
    from deixis.outputs import MARKER

    out = tmp_path / "out"
    write_separation(small, out)
    first = (out / "separation.csv").read_bytes()
    write_separation(small, out)  # an earlier output of deixis: replaced as a whole
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MARKER, "figure7.png", "separation.csv", "separation.md", "separation.json"]
    )
    assert (out / "separation.csv").read_bytes() == first
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match=r"notes\.txt"):
        write_separation(small, mine)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    assert not list(tmp_path.glob(".*"))


def test_no_frame_perceived_still_draws_figure_7(tmp_path: Path) -> None:
    # At 0 cm the cans touch: perception sees one object, there are no rows to plot (used to crash).
    result = run_separation(SeparationConfig(separations=(0.0,), gestures=1))
    assert result.rows == () and not result.frames[0].matched
    paths = write_separation(result, tmp_path / "out")
    assert paths["figure"].read_bytes()[:4] == b"\x89PNG"
