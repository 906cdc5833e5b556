"""Synthetic pointing-trials datasets for the tests (simulated people, :mod:`deixis.sim.people`).

Simulated, never real data: every posture points at its target with exactly the errors asked for.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from deixis.data.trials import TrialsDataset, TrialsMeta
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint

JOINTS = (
    Joint.HEAD,
    Joint.LEFT_SHOULDER,
    Joint.RIGHT_SHOULDER,
    Joint.RIGHT_ELBOW,
    Joint.RIGHT_HAND,
    Joint.RIGHT_INDEX_TIP,
)

Errors = Callable[[int, np.ndarray, np.random.Generator], dict[str, tuple[float, float]]]


def grid_targets(nx: int = 2, ny: int = 3, nz: int = 2) -> dict[str, np.ndarray]:
    """Targets in front of a person at the origin facing +x (REP-103), named T00, T01..."""
    xs = np.linspace(1.8, 3.0, nx)
    ys = np.linspace(-1.0, 1.0, ny)
    zs = np.linspace(0.6, 1.9, nz)
    pts = [np.array([x, y, z]) for x in xs for y in ys for z in zs]
    return {f"T{i:02d}": p for i, p in enumerate(pts)}


def make_dataset(
    errors: Errors,
    *,
    n_subjects: int = 3,
    reps: int = 2,
    targets: dict[str, np.ndarray] | None = None,
    seed: int = 0,
    radius: float | None = None,
) -> TrialsDataset:
    """Every subject points ``reps`` times at every target with ``errors(subject, target, rng)``."""
    rng = np.random.default_rng(seed)
    tg = targets if targets is not None else grid_targets()
    subject, trial, t, target = [], [], [], []
    joints: dict[Joint, list[np.ndarray]] = {j: [] for j in JOINTS}
    for s in range(n_subjects):
        person = SyntheticPerson(height=1.65 + 0.05 * s)
        k = 0
        for _ in range(reps):
            for tid in rng.permutation(list(tg)):
                pose = person.point_at(tg[str(tid)], errors=errors(s, tg[str(tid)], rng))
                subject.append(f"s{s}")
                trial.append(str(k))
                t.append(float(k))
                target.append(str(tid))
                for j in JOINTS:
                    joints[j].append(pose.joints[j])
                k += 1
    return TrialsDataset(
        np.array(subject),
        np.array(trial),
        np.array(t),
        np.array(target),
        {j: np.stack(v) for j, v in joints.items()},
        tg,
        TrialsMeta(source="simulated (tests)", subjects=tuple(f"s{s}" for s in range(n_subjects))),
        dict.fromkeys(tg, radius) if radius is not None else None,
    )


def constant_errors(
    eh: tuple[float, float] = (0.15, 0.10),
    hh: tuple[float, float] = (-0.05, -0.08),
    sd: float = 0.01,
) -> Errors:
    """Gaussian errors with fixed means for elbow-hand and head-hand."""

    def f(subject: int, target: np.ndarray, rng: np.random.Generator) -> dict[str, tuple[float, float]]:
        a = rng.normal(eh, sd)
        b = rng.normal(hh, sd)
        return {"elbow-hand": (float(a[0]), float(a[1])), "head-hand": (float(b[0]), float(b[1]))}

    return f
