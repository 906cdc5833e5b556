"""Figures 5 and 6 of the paper, for any trials dataset (matplotlib, Agg backend, written atomically).

Figure 5 (:func:`figure5`)
    Per target, the Euclidean error of one ray: where each trial's ray crosses the target's sight plane
    (:func:`deixis.analysis.errors.sight_plane_intersections`), in centimetres in the plane's frame
    with the target at the origin (u to the viewer's right, v up), one colour per subject. The target's
    physical size is drawn as a circle when the dataset gives its radius. All panels share their axes,
    so spreads compare across targets. Panels follow the order of ``targets.csv``, ``columns`` per row.
Figure 6 (:func:`figure6`)
    Box plots of the theta and psi errors (degrees) of every ray (pointing method) over all trials.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from deixis.analysis.errors import angular_errors, sight_plane_intersections
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError, MissingDependencyError
from deixis.geometry.rays import RaySpec
from deixis.outputs import atomic_file

__all__ = ["figure5", "figure6"]


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a core dependency
        raise MissingDependencyError("figures need matplotlib: pip install matplotlib") from err
    return plt


def _save(fig: Any, path: str | os.PathLike[str], dpi: int) -> Path:
    """Save ``fig`` to ``path`` atomically (:func:`deixis.outputs.atomic_file`).

    The format is the one its suffix names (PNG without one).
    """
    target = Path(path)
    with atomic_file(target, "wb") as fh:
        fig.savefig(fh, format=target.suffix.lstrip(".") or "png", dpi=dpi, bbox_inches="tight")
    return target


def figure5(
    dataset: TrialsDataset,
    ray: str,
    path: str | os.PathLike[str],
    *,
    columns: int = 9,
    limit_cm: float | None = None,
    dpi: int = 80,
) -> Path:
    """Figure 5 for ``ray`` (module docstring); returns the written path.

    ``limit_cm`` fixes the half-width of every panel (default: the 98th percentile of the errors).
    """
    plt = _pyplot()
    name = RaySpec.parse(ray).name
    hits = sight_plane_intersections(dataset, name)
    uv_cm = hits.uv * 100.0
    targets = dataset.target_ids
    subjects = dataset.subjects
    if columns < 1:
        raise InputError(f"columns must be >= 1, got {columns}")
    finite = np.isfinite(uv_cm).all(axis=1)
    if limit_cm is None:
        limit_cm = float(np.percentile(np.abs(uv_cm[finite]), 98)) * 1.1 if np.any(finite) else 50.0
        limit_cm = max(limit_cm, 5.0)
    rows = int(np.ceil(len(targets) / columns))
    cols = min(columns, len(targets))
    fig, axes = plt.subplots(
        rows, cols, figsize=(1.7 * cols, 1.8 * rows), squeeze=False, sharex=True, sharey=True
    )
    cmap = plt.get_cmap("tab20")
    colours = {s: cmap(i % 20) for i, s in enumerate(subjects)}
    for k, tid in enumerate(targets):
        ax = axes[k // cols][k % cols]
        sel = (dataset.target == tid) & finite
        for s in subjects:
            m = sel & (dataset.subject == s)
            if np.any(m):
                ax.scatter(uv_cm[m, 0], uv_cm[m, 1], s=6, color=colours[s], linewidths=0, label=s)
        if dataset.radius and tid in dataset.radius:
            r = 100.0 * dataset.radius[tid]
            ax.add_patch(plt.Circle((0, 0), r, fill=False, color="k", lw=0.8))
        ax.axhline(0, color="0.8", lw=0.5, zorder=0)
        ax.axvline(0, color="0.8", lw=0.5, zorder=0)
        lost = int(((dataset.target == tid) & ~finite).sum())
        ax.set_title(tid + (f" ({lost} missed)" if lost else ""), fontsize=6)
        ax.set_xlim(-limit_cm, limit_cm)
        ax.set_ylim(-limit_cm, limit_cm)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=5)
    for k in range(len(targets), rows * cols):
        axes[k // cols][k % cols].axis("off")
    size = "" if dataset.radius else "; target size unknown (not drawn)"
    fig.suptitle(
        f"Figure 5, {name}: ray crossings of each target's sight plane (cm; u right, v up){size}", fontsize=8
    )
    handles, labels = axes[0][0].get_legend_handles_labels()
    if len(subjects) <= 20 and handles:
        fig.legend(
            handles, labels, loc="center right", fontsize=5, title="subject", title_fontsize=6, markerscale=2
        )
    try:
        return _save(fig, path, dpi)
    finally:
        plt.close(fig)


def figure6(
    dataset: TrialsDataset, rays: Sequence[str], path: str | os.PathLike[str], *, dpi: int = 90
) -> Path:
    """Figure 6: box plots of theta and psi errors per ray (module docstring); returns the path."""
    plt = _pyplot()
    names = [RaySpec.parse(r).name for r in rays]
    if not names:
        raise InputError("figure 6 needs at least one ray")
    theta, psi = [], []
    for r in names:
        angles, valid = angular_errors(dataset, r)
        deg = np.rad2deg(angles[valid])
        theta.append(deg[:, 0])
        psi.append(deg[:, 1])
    fig, axes = plt.subplots(1, 2, figsize=(max(4.0, 1.2 * len(names)) * 2, 3.2), sharey=True)
    for ax, data, label in (
        (axes[0], theta, "θ (horizontal)"),
        (axes[1], psi, "ψ (vertical, + = target below)"),
    ):
        ax.boxplot(data, showfliers=True, flierprops={"markersize": 2})
        ax.set_xticks(range(1, len(names) + 1), names, rotation=20, fontsize=7)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("angular error (degrees)", fontsize=8)
    fig.suptitle(f"Figure 6: angular errors per pointing method ({dataset.n_rows} rows)", fontsize=9)
    try:
        return _save(fig, path, dpi)
    finally:
        plt.close(fig)
