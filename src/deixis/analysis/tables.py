"""Tables in the layout of the paper's Tables 1-2, evaluation tables, and the Sec. 7 report.

Tables 1-2 (:func:`angular_markdown`, :func:`angular_csv`)
    One row per pointing method (ray), one group of four columns per target: theta mean, theta sigma,
    psi mean, psi sigma, in degrees; the last group is ``ALL`` (every trial). Markdown splits the
    targets into blocks of ``targets_per_block`` columns groups (the paper printed 4 then 3 + ALL).
    CSV is long-form: one line per (method, target).
Evaluation (:func:`evaluation_markdown`, :func:`evaluation_csv`)
    One row per method x ray x decision rule: top-1, unique / ambiguous / none rates, accuracy when
    unique, Brier score, expected calibration error.
Report (:func:`analyze`)
    Writes the tables and Figures 5-6 (:mod:`deixis.analysis.figures`) for a dataset into a folder, as
    a whole (:func:`deixis.outputs.staged_directory`): the folder appears once every file is written.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deixis.analysis.errors import AngularStats, angular_statistics
from deixis.analysis.evaluate import Evaluation
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.geometry.rays import RaySpec
from deixis.outputs import staged_directory, write_text

__all__ = [
    "ANALYSIS_RAYS",
    "AnalysisOutputs",
    "analyze",
    "angular_csv",
    "angular_markdown",
    "evaluation_csv",
    "evaluation_markdown",
    "is_analysis_file",
]

#: Rays analysed by default, when the dataset has their joints.
ANALYSIS_RAYS = ("elbow-hand", "head-hand", "head-index", "shoulder-index")


def is_analysis_file(name: str) -> bool:
    """Whether ``name`` is a file :func:`analyze` writes (so an earlier report's folder may be replaced)."""
    return name in ("angular_errors.md", "angular_errors.csv", "figure6.png") or (
        name.startswith("figure5_") and name.endswith(".png")
    )


def _num(x: float, decimals: int) -> str:
    return "—" if not np.isfinite(x) else f"{x:.{decimals}f}"


def angular_markdown(stats: Sequence[AngularStats], *, targets_per_block: int = 4, decimals: int = 1) -> str:
    """Tables 1-2 as Markdown (module docstring)."""
    if not stats:
        raise InputError("no statistics to tabulate")
    if targets_per_block < 1:
        raise InputError(f"targets_per_block must be >= 1, got {targets_per_block}")
    methods = list(dict.fromkeys(s.method for s in stats))
    targets = list(dict.fromkeys(s.target for s in stats))
    cell = {(s.method, s.target): s for s in stats}
    blocks = [targets[i : i + targets_per_block] for i in range(0, len(targets), targets_per_block)]
    out = []
    for block in blocks:
        header = ["method"]
        for t in block:
            header += [f"{t} θ μ", "θ σ", "ψ μ", "ψ σ"]
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for m in methods:
            row = [m]
            for t in block:
                s = cell.get((m, t))
                if s is None:
                    row += ["—"] * 4
                else:
                    row += [
                        _num(s.mean_deg[0], decimals),
                        _num(s.std_deg[0], decimals),
                        _num(s.mean_deg[1], decimals),
                        _num(s.std_deg[1], decimals),
                    ]
            lines.append("| " + " | ".join(row) + " |")
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


def angular_csv(stats: Sequence[AngularStats]) -> str:
    """Tables 1-2 as long-form CSV (module docstring)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "method",
            "target",
            "theta_mean_deg",
            "theta_std_deg",
            "psi_mean_deg",
            "psi_std_deg",
            "n",
            "n_invalid",
        ]
    )
    for s in stats:
        values = (s.mean_deg[0], s.std_deg[0], s.mean_deg[1], s.std_deg[1])
        w.writerow(
            [s.method, s.target, *(f"{v:.4f}" if np.isfinite(v) else "" for v in values), s.n, s.n_invalid]
        )
    return buf.getvalue()


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f}"


def evaluation_markdown(evaluation: Evaluation, *, rules: Sequence[str] | None = None) -> str:
    """The evaluation as a Markdown table; ``rules`` defaults to every rule (headline rule marked *)."""
    header = [
        "method",
        "ray(s)",
        "rule",
        "top-1 %",
        "unique %",
        "ambiguous %",
        "none %",
        "right when unique %",
        "truth in ambiguous set %",
        "Brier",
        "ECE",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for m in evaluation.methods:
        for rule, x in m.by_rule.items():
            if rules is not None and rule not in rules:
                continue
            lines.append(
                "| "
                + " | ".join(
                    [
                        m.name,
                        m.ray,
                        rule + (" *" if rule == m.rule else ""),
                        _pct(x.accuracy_top1),
                        _pct(x.rate_unique),
                        _pct(x.rate_ambiguous),
                        _pct(x.rate_none),
                        _pct(x.accuracy_unique),
                        _pct(x.ambiguous_contains_true),
                        f"{x.brier:.3f}",
                        f"{x.ece:.3f}",
                    ]
                )
                + " |"
            )
    return "\n".join(lines) + "\n"


def evaluation_csv(evaluation: Evaluation) -> str:
    """The evaluation as long-form CSV: one line per method x ray x rule."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = [
        "n_trials",
        "accuracy_top1",
        "rate_unique",
        "rate_ambiguous",
        "rate_none",
        "accuracy_unique",
        "rate_wrong_unique",
        "ambiguous_contains_true",
        "mean_ambiguous_size",
        "brier",
        "ece",
        "log_loss",
        "mean_confidence",
    ]
    w.writerow(["method", "rays", "rule", "headline", *keys])
    for m in evaluation.methods:
        for rule, x in m.by_rule.items():
            d = x.to_dict()
            w.writerow(
                [m.name, m.ray, rule, int(rule == m.rule), *("" if d[k] is None else d[k] for k in keys)]
            )
    return buf.getvalue()


@dataclass(frozen=True)
class AnalysisOutputs:
    """Files written by :func:`analyze`."""

    folder: Path
    files: tuple[Path, ...]
    rays: tuple[str, ...]
    stats: tuple[AngularStats, ...]


def analyze(
    dataset: TrialsDataset,
    out: str | os.PathLike[str],
    *,
    rays: Sequence[str] | None = None,
    figures: bool = True,
    targets_per_block: int = 4,
    progress: Callable[[int, int, str], None] | None = None,
) -> AnalysisOutputs:
    """The paper's Sec. 7 on ``dataset``: Tables 1-2 (Markdown, CSV) and Figures 5-6 (PNG) in ``out``.

    ``rays`` defaults to those of :data:`ANALYSIS_RAYS` the dataset has. Every row is used (for frame
    datasets, every frame, as the paper used its 30 frames per gesture). Files:
    ``angular_errors.md``, ``angular_errors.csv``, ``figure5_<ray>.png`` per ray, ``figure6.png``.
    ``out`` appears whole once every file is written; an existing ``out`` is replaced only if deixis
    wrote it or it holds nothing but these files (:func:`deixis.outputs.staged_directory`).
    """
    names = (
        [RaySpec.parse(r).name for r in rays]
        if rays is not None
        else [RaySpec.parse(r).name for r in ANALYSIS_RAYS if dataset.has_ray(r)]
    )
    if not names:
        raise InputError(
            "no ray to analyse: the dataset lacks the joints of every default ray (pass rays=...)"
        )
    for r in names:
        if not dataset.has_ray(r):
            raise InputError(f"the dataset has no joints for ray {r!r}")
    folder = Path(out)
    steps = 2 + (len(names) + 1 if figures else 0)
    done = 0

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, steps, label)

    written: list[str] = []
    with staged_directory(folder, names=is_analysis_file) as staging:
        stats = angular_statistics(dataset, names)
        markdown = angular_markdown(stats, targets_per_block=targets_per_block)
        written.append(write_text(staging / "angular_errors.md", markdown).name)
        tick("Tables 1-2 (Markdown)")
        written.append(write_text(staging / "angular_errors.csv", angular_csv(stats)).name)
        tick("Tables 1-2 (CSV)")
        if figures:
            from deixis.analysis.figures import figure5, figure6

            for r in names:
                written.append(figure5(dataset, r, staging / f"figure5_{r}.png").name)
                tick(f"Figure 5 ({r})")
            written.append(figure6(dataset, names, staging / "figure6.png").name)
            tick("Figure 6")
    files = [folder / name for name in written]
    return AnalysisOutputs(folder, tuple(files), tuple(names), tuple(stats))
