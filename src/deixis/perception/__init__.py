"""Scene perception (paper Secs. 6.1, 8.1): depth to organized clouds, planes, objects, ground truth.

The flow: :func:`~deixis.perception.cloud.cloud_from_depth` (depth image + :class:`Intrinsics` ->
organized cloud) -> :mod:`~deixis.perception.planes` (RANSAC, least-squares refit, tracking) ->
:mod:`~deixis.perception.segment` (objects on the plane) -> a :class:`Scene`, whose
:meth:`~Scene.to_candidates` feeds :func:`deixis.resolve.resolve`. :mod:`~deixis.perception.groundtruth`
measures 3D targets from image corners and planes (Sec. 6.1); :mod:`~deixis.perception.io` reads and
writes PLY and PCD clouds. Clouds are in the camera optical frame (x right, y down, z forward).

The per-pixel kernels are numba functions (:mod:`~deixis.perception.kernels`), loaded on first use.
"""

from deixis.perception.groundtruth import GroundTruthTarget, detect_corners, targets_from_corners
from deixis.perception.intrinsics import KINECT_V1, Intrinsics, load_intrinsics
from deixis.perception.objects import RejectedSegment, Scene, SceneObject
from deixis.perception.planes import PlaneFit, PlaneTracker, RansacConfig, fit_plane_lstsq, fit_plane_ransac
from deixis.perception.segment import (
    SceneSegmenter,
    SegmentConfig,
    euclidean_clusters,
    segment_cloud,
    segment_depth,
    segment_points,
)

__all__ = [
    "KINECT_V1",
    "GroundTruthTarget",
    "Intrinsics",
    "PlaneFit",
    "PlaneTracker",
    "RansacConfig",
    "RejectedSegment",
    "Scene",
    "SceneObject",
    "SceneSegmenter",
    "SegmentConfig",
    "detect_corners",
    "euclidean_clusters",
    "fit_plane_lstsq",
    "fit_plane_ransac",
    "load_intrinsics",
    "segment_cloud",
    "segment_depth",
    "segment_points",
    "targets_from_corners",
]
