"""Figures of an evaluation (:func:`deixis.analysis.evaluate.evaluate`).

What a reader would rather see than a table. matplotlib, Agg backend; every file written atomically, the
folder as a whole.

Reliability (:func:`reliability_figure`, ``reliability.png``)
    Every hypothesis of every trial (each candidate target, and "none of these") binned by the
    probability the method gave it (10 equal-width bins), against how often it was the truth
    (:func:`deixis.analysis.calibration.reliability`): on the diagonal is calibrated, below it
    over-confident. One line per method; the legend gives the mean probability of "none", which is
    never the truth here. The right panel counts the hypotheses per bin.
Per target (:func:`targets_figure`, ``targets_<method>.png``)
    For each true target, the share of its trials decided unique and right, unique and wrong,
    ambiguous and none under the method's headline rule, with the top-1 accuracy marked.
Confusion (:func:`confusion_figure`, ``confusion_<method>.png``)
    True target (rows) against the nearest candidate (columns), each row normalised to 1; a last
    column counts trials whose every candidate was behind the hand.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.analysis.calibration import reliability
from deixis.analysis.evaluate import Evaluation, MethodResult
from deixis.errors import InputError, MissingDependencyError
from deixis.outputs import atomic_file, staged_directory
from deixis.resolve.decide import decide_batch, probabilities_batch

__all__ = ["confusion_figure", "evaluation_figures", "is_figure", "reliability_figure", "targets_figure"]


def is_figure(name: str) -> bool:
    """Whether a file of that name may be in a figures folder (an older run's): a PNG."""
    return name.endswith(".png")


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a core dependency
        raise MissingDependencyError("figures need matplotlib: pip install matplotlib") from err
    return plt


def _plain(text: str) -> str:
    """``text`` shown as written: matplotlib would read ``$...$`` in a label as mathematics."""
    return text.replace("$", r"\$")


def _save(fig: Any, path: str | os.PathLike[str], dpi: int) -> Path:
    plt = _pyplot()
    try:
        with atomic_file(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    return Path(path)


def _distances(evaluation: Evaluation, method: MethodResult) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    if method.distances is None or evaluation.truth is None:
        raise InputError(
            f"the evaluation holds no per-trial distances for {method.key}: figures need the result of "
            "evaluate() itself"
        )
    return method.distances, evaluation.truth


def slug(method: MethodResult) -> str:
    """A file-name form of the method's key (``paper_head-hand``)."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", method.key).strip("_")


def reliability_figure(evaluation: Evaluation, path: str | os.PathLike[str], *, dpi: int = 90) -> Path:
    """The reliability diagram of every method's probabilities (module docstring); returns the path."""
    plt = _pyplot()
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(11.0, 4.6), gridspec_kw={"width_ratios": [3, 2]})
    cmap = plt.get_cmap("tab20")
    ax.plot([0, 1], [0, 1], color="0.6", lw=0.8, ls="--", label="calibrated")
    for k, m in enumerate(evaluation.methods):
        d, truth = _distances(evaluation, m)
        probs, p_none = probabilities_batch(d, evaluation.config.resolver(m.rule, m.dof).none_d)
        rel = reliability(probs, p_none, truth)
        used = rel.count > 0
        colour = cmap(k % 20)
        label = _plain(f"{m.key} (mean p(none) {float(p_none.mean()):.2f})")
        ax.plot(rel.predicted[used], rel.observed[used], marker="o", ms=3, lw=1.0, color=colour, label=label)
        centres = 0.5 * (rel.edges[1:] + rel.edges[:-1])
        hist.plot(centres[used], rel.count[used], marker=".", lw=0.8, color=colour)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("probability given (candidates and none)", fontsize=8)
    ax.set_ylabel("share that was the true target", fontsize=8)
    ax.set_title("Reliability of the probabilities", fontsize=9)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    hist.set_yscale("log")
    hist.set_xlim(0, 1)
    hist.set_xlabel("probability given", fontsize=8)
    hist.set_ylabel("hypotheses per bin", fontsize=8)
    hist.tick_params(labelsize=7)
    fig.suptitle(
        _plain(
            f"{evaluation.protocol}: {evaluation.n_trials} trials, {evaluation.n_targets} candidate targets "
            f"and none"
        ),
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path, dpi)


def targets_figure(
    evaluation: Evaluation, method: MethodResult, path: str | os.PathLike[str], *, dpi: int = 90
) -> Path:
    """Per-target accuracy and decision rates of ``method`` (module docstring); returns the path."""
    plt = _pyplot()
    d, truth = _distances(evaluation, method)
    out = decide_batch(d, evaluation.config.resolver(method.rule, method.dof))
    ids = list(evaluation.target_ids)
    hit = out.best == truth
    rates = np.zeros((len(ids), 4))
    top1 = np.full(len(ids), np.nan)
    counts = np.zeros(len(ids), dtype=int)
    for k in range(len(ids)):
        rows = truth == k
        counts[k] = int(rows.sum())
        if not counts[k]:
            continue
        dec = out.decision[rows]
        rates[k] = [
            np.mean((dec == 1) & hit[rows]),
            np.mean((dec == 1) & ~hit[rows]),
            np.mean(dec == 2),
            np.mean(dec == 0),
        ]
        top1[k] = float(hit[rows].mean())
    fig, ax = plt.subplots(figsize=(7.5, 1.2 + 0.22 * len(ids)))
    y = np.arange(len(ids))
    left = np.zeros(len(ids))
    colours = ("#2e7d32", "#c62828", "#f9a825", "#9e9e9e")
    labels = ("unique, right", "unique, wrong", "ambiguous", "none")
    for j in range(4):
        ax.barh(y, rates[:, j], left=left, color=colours[j], height=0.75, label=labels[j])
        left += rates[:, j]
    ax.plot(top1, y, "k|", ms=9, mew=1.5, label="top-1 accuracy")
    ax.set_yticks(y, [_plain(f"{t} ({n})") for t, n in zip(ids, counts, strict=True)], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("share of the target's trials", fontsize=8)
    ax.tick_params(axis="x", labelsize=7)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_title(_plain(f"{method.key}: decisions per true target ({method.rule} rule)"), fontsize=9)
    fig.tight_layout()
    return _save(fig, path, dpi)


def confusion_figure(
    evaluation: Evaluation, method: MethodResult, path: str | os.PathLike[str], *, dpi: int = 90
) -> Path:
    """True target against nearest candidate for ``method`` (module docstring); returns the path."""
    plt = _pyplot()
    d, truth = _distances(evaluation, method)
    n = len(evaluation.target_ids)
    best = np.where(
        np.all(~np.isfinite(d), axis=1), n, np.argmin(np.where(np.isfinite(d), d, np.inf), axis=1)
    )
    matrix = np.zeros((n, n + 1))
    np.add.at(matrix, (truth, best), 1.0)
    behind = bool(matrix[:, n].any())
    totals = matrix.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        share = np.where(totals > 0, matrix / np.where(totals > 0, totals, 1.0), np.nan)
    shown = share if behind else share[:, :n]
    size = 2.5 + 0.22 * n
    fig, ax = plt.subplots(figsize=(size + 1.0, size))
    image = ax.imshow(shown, cmap="viridis", vmin=0.0, vmax=1.0)
    labels = [_plain(t) for t in evaluation.target_ids]
    ax.set_yticks(range(n), labels, fontsize=6)
    ax.set_xticks(range(shown.shape[1]), labels + (["behind"] if behind else []), fontsize=6, rotation=90)
    ax.set_ylabel("true target", fontsize=8)
    ax.set_xlabel("nearest candidate", fontsize=8)
    ax.set_title(_plain(f"{method.key}: confusion (rows sum to 1)"), fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04).ax.tick_params(labelsize=6)
    fig.tight_layout()
    return _save(fig, path, dpi)


def evaluation_figures(
    evaluation: Evaluation, folder: str | os.PathLike[str], *, dpi: int = 90
) -> tuple[Path, ...]:
    """Write every figure of the module docstring into ``folder``; returns the files' final paths.

    The folder appears as a whole or not at all (:func:`deixis.outputs.staged_directory`).
    """
    target = Path(folder)
    names: list[str] = []
    with staged_directory(target, names=is_figure) as tmp:
        reliability_figure(evaluation, tmp / "reliability.png", dpi=dpi)
        names.append("reliability.png")
        for m in evaluation.methods:
            for prefix, draw in (("targets", targets_figure), ("confusion", confusion_figure)):
                name = f"{prefix}_{slug(m)}.png"
                k = 2
                while name in names:  # two results with one key (a user's Method names)
                    name, k = f"{prefix}_{slug(m)}-{k}.png", k + 1
                draw(evaluation, m, tmp / name, dpi=dpi)
                names.append(name)
    return tuple(target / name for name in names)
