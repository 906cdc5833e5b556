"""Geometry of pointing (paper Sec. 4): rays, hand frames, spherical angles, planes.

Conventions (the one place they are written; everything else refers here)
-------------------------------------------------------------------------
Units
    Metres and radians inside the library; degrees only at the edges, with a ``_deg`` suffix.
World (sensor) frame
    Any right-handed frame in which the joints and the candidate points are expressed. The caller says
    which way is up with an ``up`` vector in that frame: ``(0, 0, 1)`` for ROS body/world frames
    (REP 103, the default), ``(0, -1, 0)`` for a camera optical frame (x right, y down, z forward),
    ``(0, 1, 0)`` for Kinect/Unity-style y-up frames.
Ray
    ``origin`` is the hand (paper Sec. 4: both elbow-hand and head-hand rays end there); ``direction``
    is the unit vector from the first joint to the second (elbow->hand, head->hand).
Hand frame, gravity-aligned (``frame="gravity"``, the default)
    A camera held by the pointer and looking along the ray: ``z`` along the ray; ``x`` horizontal, to
    the pointer's right (``x = normalize(z × up)``); ``y = z × x``, pointing down for a horizontal ray.
    Right-handed. Because ``x`` is always horizontal, theta is a horizontal angle and psi a vertical
    one for every pointing direction. When the ray is vertical (``|z · up| > 1 - 1e-9``), ``x`` falls
    back to the world axis least aligned with ``up`` projected onto the horizontal plane.
Hand frame, literal (``frame="axis-angle"``, the paper's construction)
    The angle-axis rotation that takes the sensor's z axis onto the ray (axis ``z_s × d``, angle
    ``arccos(z_s · d)``), applied to the sensor axes. Its roll depends on the pointing direction
    (theta is only "horizontal" for rays near the sensor's z axis), and it is undefined when the
    person points straight back at the camera (``d = -z_s``): there a rotation of pi about the sensor's
    x axis is used. Kept for comparison with the paper, not recommended.
Angles of a point P (paper Sec. 4)
    ``(x, y, z)`` = P in the hand frame; ``theta = atan2(x, z)``, ``psi = atan2(y, z)``.
    With the gravity frame: ``theta > 0`` means P is to the pointer's right of the ray, ``psi > 0``
    means P is *below* the ray. Both lie in (-pi/2, pi/2) for points in front of the hand (``z > 0``);
    points with ``z <= 0`` are behind the hand and are never candidates (their distance is ``inf``).
    These signs agree with the paper's prose about its Tables 1-2 (elbow-hand mean psi +8.5 deg is
    "about 9 [degrees] above the target", head-hand psi negative is "below") when "left" in the paper
    is read from the facing Kinect's side; the paper's own sign convention cannot be fully recovered.
Angular error
    The angles of the *true target* in the hand frame of a measured ray: zero for a perfect gesture.
"""

from deixis.geometry.angles import angles_from_points, points_to_hand
from deixis.geometry.frames import FRAMES, hand_frames, rotation_to_hand_frame
from deixis.geometry.planes import Plane, intersect_rays_plane
from deixis.geometry.rays import Ray, RaySpec, unit

__all__ = [
    "FRAMES",
    "Plane",
    "Ray",
    "RaySpec",
    "angles_from_points",
    "hand_frames",
    "intersect_rays_plane",
    "points_to_hand",
    "rotation_to_hand_frame",
    "unit",
]
