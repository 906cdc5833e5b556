"""An ATHCC raw trajectory (``raw_data/<pid>/collection_<cid>.csv``) as a skeleton stream.

The frame conversion (Unity's left-handed y-up frame to REP-103 x forward, y left, z up), the marker ->
joint names and the elbow estimate (on the hand -> forearm-marker line, ``forearmMarkerDist`` beyond
the marker) are :mod:`deixis.data.athcc`'s; this module only wraps one repetition as a
:class:`~deixis.skeleton.stream.SkeletonStream` with one person (the participant id), frame
``athcc`` and up ``(0, 0, 1)``. Times start at 0 (the repetition's first sample); the last sample is
the button press that ends the repetition.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from deixis.data.athcc import AthccParticipant, AthccTrajectory, read_trajectory
from deixis.errors import DataFormatError, InputError
from deixis.skeleton.stream import SkeletonStream, Track

__all__ = ["athcc_stream", "read_athcc"]

FRAME = "athcc"
_NAME = re.compile(r"^collection_(\d+)\.csv$")


def athcc_stream(trajectory: AthccTrajectory, *, source: str = "athcc") -> SkeletonStream:
    """One repetition's trajectory as a one-person stream (person id = participant id)."""
    joints = tuple(trajectory.joints)
    positions = np.stack([trajectory.joints[j] for j in joints], axis=1)
    track = Track(str(trajectory.pid), trajectory.time, joints, positions)
    return SkeletonStream((track,), frame=FRAME, up=np.array([0.0, 0.0, 1.0]), source=source)


def read_athcc(
    path: str | os.PathLike[str],
    *,
    participants: dict[int, AthccParticipant] | None = None,
    targets: dict[tuple[int, int], NDArray[np.float64]] | None = None,
) -> SkeletonStream:
    """Read ``<root>/raw_data/<pid>/collection_<cid>.csv`` (the dataset's ``endpoints/`` must be there).

    ``participants`` and ``targets`` (from :func:`deixis.data.athcc.read_participants` /
    :func:`~deixis.data.athcc.read_targets`) avoid re-reading them for every repetition.
    """
    p = Path(path)
    m = _NAME.match(p.name)
    if m is None or not p.parent.name.isdigit() or p.parent.parent.name != "raw_data":
        raise DataFormatError(
            f"{p}: not an ATHCC raw trajectory (expected <root>/raw_data/<pid>/collection_<cid>.csv)"
        )
    root = p.parent.parent.parent
    try:
        traj = read_trajectory(
            root, int(p.parent.name), int(m.group(1)), participants=participants, targets=targets
        )
    except DataFormatError:
        raise
    except InputError as err:
        raise DataFormatError(f"{p}: {err}") from err
    return athcc_stream(traj, source=str(p))
