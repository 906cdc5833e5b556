"""Converters from published pointing datasets to the trials layout (:mod:`deixis.data.trials`).

ATHCC (:func:`convert_athcc`)
    Real VR motion capture: 13 right-handed people, 27 targets on a 3 x 3 x 3 grid 1 m apart, 5
    repetitions each. Markers become joints as in :mod:`deixis.skeleton.readers.athcc` (``hmd`` ->
    ``head``, the elbow estimated from the forearm marker, frame converted to REP 103: x forward, y
    left, z up).
    By default one row per trial: the endpoint posture, the sample when the participant pressed the
    "done" button. With ``hold=S`` every frame of the raw 50 Hz trajectory within ``S`` seconds before
    the endpoint is written instead (the hold phase of the gesture, as the paper's 30 frames per
    gesture). Target ids name the grid cell from the participant's point of view:
    ``<near|mid|far>-<right|centre|left>-<low|middle|high>``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from deixis.data.trials import FILES, TrialsDataset, TrialsMeta, write_trials
from deixis.errors import DataFormatError, InputError
from deixis.outputs import check_output
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers import athcc

__all__ = ["athcc_target_ids", "convert_athcc"]

_WORDS = {
    0: ("near", "mid", "far"),  # x forward: distance
    1: ("right", "centre", "left"),  # y left: ascending y is right -> left
    2: ("low", "middle", "high"),  # z up
}

ATHCC_SOURCE = (
    "ATHCC pointing dataset (TorSalve/pointing-data-ATHCC): VR study, optical motion capture of "
    "markers on index finger, hand, forearm, upper arm, both shoulders and the head-mounted display; "
    "no licence: evaluation only, never redistribute"
)


def athcc_target_ids(points: NDArray[np.float64], decimals: int = 3) -> list[str]:
    """Names for target positions ``(n_targets, 3)`` (REP-103) laid out on a 3 x 3 x 3 grid.

    Falls back to ``T01, T02, ...`` (sorted by x, y, z) when the positions are not such a grid.
    """
    p = np.round(np.asarray(points, dtype=np.float64), decimals)
    levels = [np.unique(p[:, k]) for k in range(3)]
    if all(lv.size == 3 for lv in levels):
        return ["-".join(_WORDS[k][int(np.searchsorted(levels[k], row[k]))] for k in range(3)) for row in p]
    order = np.lexsort((p[:, 2], p[:, 1], p[:, 0]))
    names = [""] * len(p)
    for rank, i in enumerate(order):
        names[int(i)] = f"T{rank + 1:02d}"
    return names


def convert_athcc(
    src: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    hold: float | None = None,
    subjects: list[int] | None = None,
    target_radius: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TrialsDataset:
    """Convert the ATHCC dataset at ``src`` to a trials dataset (written to ``out`` if given).

    Parameters
    ----------
    src : path
        The ATHCC folder (with ``endpoints/`` and, for ``hold``, ``raw_data/``).
    out : path, optional
        Folder to write ``trials.csv``, ``targets.csv``, ``meta.json`` to.
    hold : float, optional
        Seconds of raw trajectory before each endpoint to include, one row per frame. ``None``:
        endpoints only (one row per trial).
    subjects : list of int, optional
        Convert only these participant ids (e.g. a small slice for tests).
    target_radius : float, optional
        The targets' radius in metres, if known (the dataset does not document it).
    progress : callable, optional
        ``progress(done, total)`` called while reading raw trajectories.
    """
    root = Path(src)
    if hold is not None and not (np.isfinite(hold) and hold > 0):
        raise InputError(f"hold must be a positive number of seconds, got {hold}")
    if target_radius is not None and not (np.isfinite(target_radius) and target_radius > 0):
        raise InputError(f"target radius must be positive, got {target_radius}")
    if out is not None:  # before the long read, not after it
        check_output(out, kind="folder", inputs=[root], option="out", names=FILES)
    ends = athcc.read_endpoints(root)
    pid, cid, joints, targets = ends.pid, ends.cid, ends.joints, ends.targets
    keep = np.ones(pid.shape[0], dtype=bool)
    if subjects is not None:
        keep = np.isin(pid, subjects)
        if not np.any(keep):
            raise InputError(f"no ATHCC participant among {subjects}; have {sorted(set(pid.tolist()))}")
    # Target ids from the whole grid, so a slice keeps the same names.
    unique = np.unique(np.round(targets, 6), axis=0)
    names = athcc_target_ids(unique)
    lookup = {tuple(np.round(u, 6)): name for u, name in zip(unique, names, strict=True)}
    target_points = {name: u for u, name in zip(unique, names, strict=True)}
    order = np.lexsort((cid, pid))
    order = order[keep[order]]
    row_subject: list[str] = []
    row_trial: list[str] = []
    row_t: list[float] = []
    row_target: list[str] = []
    row_joints: dict[Joint, list[NDArray[np.float64]]] = {j: [] for j in joints}
    if hold is None:
        for i in order:
            row_subject.append(str(int(pid[i])))
            row_trial.append(str(int(cid[i])))
            row_t.append(float(ends.time[i]))
            row_target.append(lookup[tuple(np.round(targets[i], 6))])
        for j, p in joints.items():
            row_joints[j] = [p[order]]
    else:
        parts = athcc.read_participants(root)
        tgts = athcc.read_targets(root)
        for k, i in enumerate(order):
            traj = athcc.read_trajectory(root, int(pid[i]), int(cid[i]), participants=parts, targets=tgts)
            sel = traj.time >= traj.time[-1] - hold - 1e-9
            m = int(sel.sum())
            row_subject += [str(int(pid[i]))] * m
            row_trial += [str(int(cid[i]))] * m
            row_t += traj.time[sel].tolist()
            row_target += [lookup[tuple(np.round(traj.target, 6))]] * m
            for j in row_joints:
                if j not in traj.joints:
                    raise DataFormatError(
                        f"{root}: trajectory {int(pid[i])}/{int(cid[i])} lacks joint {j.value!r}"
                    )
                row_joints[j].append(traj.joints[j][sel])
            if progress is not None:
                progress(k + 1, order.size)
    stacked = {j: np.concatenate(v, axis=0) for j, v in row_joints.items()}
    bad = [j.value for j, p in stacked.items() if not np.all(np.isfinite(p))]
    if bad:
        raise DataFormatError(
            f"{root}: joint {bad[0]!r} has NaN values (a participant missing from participants.csv?)"
        )
    meta = TrialsMeta(
        up=(0.0, 0.0, 1.0),
        frame="REP-103 (x forward, y left, z up), converted from Unity's left-handed y-up frame",
        source=ATHCC_SOURCE,
        arm="right",
        subjects=tuple(dict.fromkeys(row_subject)),
        notes=(
            "head = the HMD's tracked position (a few cm in front of the eyes), not a skeleton head joint",
            "right_elbow estimated forearmMarkerDist beyond the forearm marker on the hand->forearm line",
            "joints are marker positions on the skin (shoulders: acromion markers), not joint centres",
            "endpoints: the posture when the participant pressed 'done'"
            if hold is None
            else f"hold frames: every raw 50 Hz sample in the last {hold:g} s before 'done'; the raw "
            "trajectories sit a constant (-5.2, 0.8, -3.9) cm (REP-103) from the endpoints file, left as is",
        ),
    )
    radius = {k: float(target_radius) for k in target_points} if target_radius is not None else None
    dataset = TrialsDataset(
        np.array(row_subject),
        np.array(row_trial),
        np.array(row_t),
        np.array(row_target),
        stacked,
        target_points,
        meta,
        radius,
    )
    if out is not None:
        write_trials(dataset, out)
    return dataset
