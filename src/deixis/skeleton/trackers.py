"""Joint maps of the skeleton trackers people use, into deixis' :class:`~deixis.skeleton.joints.Joint`.

Each :class:`TrackerMap` knows a tracker's joint names (in its index order), the canonical joint each
one is, and the tracker's native frame: units, axes and which way is up. Names are matched
case-insensitively ignoring ``_``, ``-``, spaces and prefixes such as ``XN_SKEL_``, ``JointType_`` or
``K4ABT_JOINT_``, so ``HandRight``, ``HAND_RIGHT`` and ``hand-right`` are the same.

Sides. deixis' joints carry the *person's own* side (``right_hand`` is the person's right hand). Most
trackers name sides that way too. OpenNI/NITE does not: NITE names joints as seen from the sensor, so
for a person facing the camera its ``LEFT_HAND`` is the person's **right** hand. ``openni_tracker``
(ROS 1) publishes these as TF frames ``head_1``, ``left_hand_1``... (``<joint>_<user id>``, parent
``openni_depth_frame``): builds from the original source publish NITE's names unchanged, so their
``left_hand_1`` is the person's right hand; the current ros-drivers source swaps the names when it
publishes (``XN_SKEL_LEFT_HAND`` -> ``right_hand``), so its ``right_hand_1`` is the right hand. Hence
the ``mirrored`` flag of :meth:`TrackerMap.joint`: ``True`` swaps left and right. The ``openni`` map's
default is ``mirrored=True`` (NITE's own naming); pass ``mirrored=False`` for a tracker that already
swapped. When unsure, :func:`detect_mirrored` tells from the geometry, assuming the person faces the
sensor (NITE cannot track a person from behind).

Native frames (positions as the tracker writes them; readers convert units to metres):

======================  ===========================  ======  ============================================
map                     axes                         units   up
======================  ===========================  ======  ============================================
``openni`` (TF)         x forward, y left, z up      m       ``(0, 0, 1)`` (openni_tracker's TF frame)
``kinect_v1``           x sensor's left, y up, z out m       ``(0, 1, 0)`` for a level sensor
``kinect_v2``           x sensor's left, y up, z out m       ``(0, 1, 0)`` for a level sensor
``azure_kinect``        x right, y down, z forward   mm      ``(0, -cos 6°, -sin 6°)``: the depth camera
                        (depth camera)                       is tilted 6° down from a level housing
``mediapipe``           world landmarks: x right,    m       ``(0, -1, 0)`` (origin between the hips)
                        y down, z towards the camera
======================  ===========================  ======  ============================================
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.skeleton.joints import Joint

__all__ = [
    "TRACKERS",
    "TrackerMap",
    "detect_mirrored",
    "get_tracker",
    "normalize_name",
    "parse_tf_frame",
    "swap_side",
]

_PREFIXES = ("xnskel", "jointtype", "k4abtjoint", "poselandmark", "nuiskeletonpositionindex")


def normalize_name(name: str) -> str:
    """``"XN_SKEL_LEFT_HAND"`` -> ``"lefthand"``: lower case, alphanumerics only, tracker prefixes dropped."""
    key = re.sub(r"[^a-z0-9]", "", str(name).lower())
    for prefix in _PREFIXES:
        if key.startswith(prefix) and len(key) > len(prefix):
            return key[len(prefix) :]
    return key


def swap_side(joint: Joint) -> Joint:
    """The same joint on the other side (``left_hand`` <-> ``right_hand``); unsided joints unchanged."""
    v = joint.value
    for a, b in (("left", "right"), ("right", "left")):
        if v.startswith(f"{a}_"):
            return Joint(f"{b}_{v[len(a) + 1 :]}")
        if v.endswith(f"_{a}"):
            return Joint(f"{v[: -len(a)]}{b}")
    return joint


@dataclass(frozen=True)
class TrackerMap:
    """A tracker's joint names -> canonical joints, and its native frame.

    Parameters
    ----------
    name : str
        Key in :data:`TRACKERS`.
    description : str
        One line: which tracker, which output.
    order : tuple of (str, Joint) pairs
        The tracker's joint names in its own index order, each with the canonical joint it is
        (the person's own side, after un-mirroring for NITE).
    frame : str
        The tracker's usual sensor frame name.
    up : tuple of 3 floats
        Up in that frame for a level sensor (see the module docstring).
    units : float
        Metres per unit of the tracker's positions (0.001 for millimetres).
    mirrored_default : bool
        Whether the tracker's own names are mirrored (NITE: left is the person's right).
    """

    name: str
    description: str
    order: tuple[tuple[str, Joint], ...]
    frame: str
    up: tuple[float, float, float]
    units: float = 1.0
    mirrored_default: bool = False
    _lookup: dict[str, Joint] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        lookup = {normalize_name(n): j for n, j in self.order}
        # Canonical names are always understood too (``right_hand`` in any map).
        for j in Joint:
            lookup.setdefault(normalize_name(j.value), j)
        object.__setattr__(self, "_lookup", lookup)

    @property
    def names(self) -> tuple[str, ...]:
        """The tracker's joint names in index order."""
        return tuple(n for n, _ in self.order)

    @property
    def joints(self) -> tuple[Joint, ...]:
        """The canonical joints in the tracker's index order (with the tracker's own sides)."""
        return tuple(j for _, j in self.order)

    def __len__(self) -> int:
        return len(self.order)

    def get(self, name: str, *, mirrored: bool | None = None) -> Joint | None:
        """The canonical joint for tracker joint ``name``, or None when the name is unknown.

        ``mirrored`` (default: :attr:`mirrored_default`) swaps left and right for trackers whose names
        are from the sensor's point of view (see the module docstring).
        """
        joint = self._lookup.get(normalize_name(name))
        if joint is None:
            return None
        mirror = self.mirrored_default if mirrored is None else mirrored
        return swap_side(joint) if mirror else joint

    def joint(self, name: str, *, mirrored: bool | None = None) -> Joint:
        """Like :meth:`get` but raises :class:`InputError` naming the joint when it is unknown."""
        joint = self.get(name, mirrored=mirrored)
        if joint is None:
            raise InputError(
                f"unknown {self.name} joint {name!r}; expected one of: {', '.join(self.names)} "
                f"(or a deixis joint name such as 'right_hand')"
            )
        return joint

    def index_joints(self, *, mirrored: bool | None = None) -> tuple[Joint, ...]:
        """Canonical joints for the tracker's indices ``0..len-1`` (person's sides)."""
        return tuple(self.joint(n, mirrored=mirrored) for n in self.names)


def _map(pairs: list[tuple[str, str]]) -> tuple[tuple[str, Joint], ...]:
    return tuple((n, Joint(j)) for n, j in pairs)


_SIDES = ("left", "right")

# NITE 1.x / openni_tracker: names as openni_tracker publishes them (without the user suffix), in its
# publishing order. The canonical joint given here is the *literal* one; the map's mirrored_default
# then swaps sides, because NITE's left is the person's right.
_OPENNI = [("head", "head"), ("neck", "neck"), ("torso", "torso")]
for _s in _SIDES:
    _OPENNI += [
        (f"{_s}_shoulder", f"{_s}_shoulder"),
        (f"{_s}_elbow", f"{_s}_elbow"),
        (f"{_s}_hand", f"{_s}_hand"),
    ]
for _s in _SIDES:
    _OPENNI += [(f"{_s}_hip", f"{_s}_hip"), (f"{_s}_knee", f"{_s}_knee"), (f"{_s}_foot", f"{_s}_foot")]

_KINECT_V1 = [
    ("HipCenter", "pelvis"),
    ("Spine", "torso"),
    ("ShoulderCenter", "spine_shoulder"),
    ("Head", "head"),
]
for _s, _S in (("left", "Left"), ("right", "Right")):
    _KINECT_V1 += [
        (f"Shoulder{_S}", f"{_s}_shoulder"),
        (f"Elbow{_S}", f"{_s}_elbow"),
        (f"Wrist{_S}", f"{_s}_wrist"),
        (f"Hand{_S}", f"{_s}_hand"),
    ]
for _s, _S in (("left", "Left"), ("right", "Right")):
    _KINECT_V1 += [
        (f"Hip{_S}", f"{_s}_hip"),
        (f"Knee{_S}", f"{_s}_knee"),
        (f"Ankle{_S}", f"{_s}_ankle"),
        (f"Foot{_S}", f"{_s}_foot"),
    ]

_KINECT_V2 = [("SpineBase", "pelvis"), ("SpineMid", "torso"), ("Neck", "neck"), ("Head", "head")]
_KINECT_V2 += _KINECT_V1[4:]
_KINECT_V2 += [
    ("SpineShoulder", "spine_shoulder"),
    ("HandTipLeft", "left_hand_tip"),
    ("ThumbLeft", "left_thumb"),
    ("HandTipRight", "right_hand_tip"),
    ("ThumbRight", "right_thumb"),
]

_AZURE = [
    ("PELVIS", "pelvis"),
    ("SPINE_NAVEL", "spine_navel"),
    ("SPINE_CHEST", "spine_chest"),
    ("NECK", "neck"),
]
for _s, _S in (("left", "LEFT"), ("right", "RIGHT")):
    _AZURE += [
        (f"CLAVICLE_{_S}", f"{_s}_clavicle"),
        (f"SHOULDER_{_S}", f"{_s}_shoulder"),
        (f"ELBOW_{_S}", f"{_s}_elbow"),
        (f"WRIST_{_S}", f"{_s}_wrist"),
        (f"HAND_{_S}", f"{_s}_hand"),
        (f"HANDTIP_{_S}", f"{_s}_hand_tip"),
        (f"THUMB_{_S}", f"{_s}_thumb"),
    ]
for _s, _S in (("left", "LEFT"), ("right", "RIGHT")):
    _AZURE += [
        (f"HIP_{_S}", f"{_s}_hip"),
        (f"KNEE_{_S}", f"{_s}_knee"),
        (f"ANKLE_{_S}", f"{_s}_ankle"),
        (f"FOOT_{_S}", f"{_s}_foot"),
    ]
_AZURE += [
    ("HEAD", "head"),
    ("NOSE", "nose"),
    ("EYE_LEFT", "left_eye"),
    ("EAR_LEFT", "left_ear"),
    ("EYE_RIGHT", "right_eye"),
    ("EAR_RIGHT", "right_ear"),
]

_MEDIAPIPE = [
    ("nose", "nose"),
    ("left_eye_inner", "left_eye_inner"),
    ("left_eye", "left_eye"),
    ("left_eye_outer", "left_eye_outer"),
    ("right_eye_inner", "right_eye_inner"),
    ("right_eye", "right_eye"),
    ("right_eye_outer", "right_eye_outer"),
    ("left_ear", "left_ear"),
    ("right_ear", "right_ear"),
    ("mouth_left", "mouth_left"),
    ("mouth_right", "mouth_right"),
]
for _part, _joint in (
    ("shoulder", "shoulder"),
    ("elbow", "elbow"),
    ("wrist", "wrist"),
    ("pinky", "pinky"),
    ("index", "index_tip"),
    ("thumb", "thumb"),
    ("hip", "hip"),
    ("knee", "knee"),
    ("ankle", "ankle"),
    ("heel", "heel"),
    ("foot_index", "foot"),
):
    _MEDIAPIPE += [(f"left_{_part}", f"left_{_joint}"), (f"right_{_part}", f"right_{_joint}")]

_TILT = np.deg2rad(6.0)

#: The built-in tracker maps, by name.
TRACKERS: dict[str, TrackerMap] = {
    m.name: m
    for m in (
        TrackerMap(
            "openni",
            "OpenNI/NITE 1.x (15 joints), e.g. openni_tracker's TF frames head_1, left_hand_1, ...",
            _map(_OPENNI),
            frame="openni_depth_frame",
            up=(0.0, 0.0, 1.0),
            mirrored_default=True,
        ),
        TrackerMap(
            "kinect_v1",
            "Microsoft Kinect SDK 1.x skeleton (20 joints, NUI_SKELETON_POSITION_INDEX order)",
            _map(_KINECT_V1),
            frame="kinect_skeleton",
            up=(0.0, 1.0, 0.0),
        ),
        TrackerMap(
            "kinect_v2",
            "Microsoft Kinect for Windows SDK 2.0 body (25 joints, JointType order)",
            _map(_KINECT_V2),
            frame="kinect_camera_space",
            up=(0.0, 1.0, 0.0),
        ),
        TrackerMap(
            "azure_kinect",
            "Azure Kinect Body Tracking SDK (32 joints, k4abt_joint_id_t order), depth camera frame",
            _map(_AZURE),
            frame="depth_camera_link",
            up=(0.0, -float(np.cos(_TILT)), -float(np.sin(_TILT))),
            units=0.001,
        ),
        TrackerMap(
            "mediapipe",
            "MediaPipe Pose / BlazePose landmarks (33, PoseLandmark order)",
            _map(_MEDIAPIPE),
            frame="mediapipe_world",
            up=(0.0, -1.0, 0.0),
        ),
        TrackerMap(
            "deixis",
            "deixis' own joint names (the CSV and JSON lines formats)",
            tuple((j.value, j) for j in Joint),
            frame="world",
            up=(0.0, 0.0, 1.0),
        ),
    )
}


def get_tracker(name: str | TrackerMap) -> TrackerMap:
    """The :class:`TrackerMap` called ``name`` (``openni``, ``kinect_v2``, ``azure_kinect``...)."""
    if isinstance(name, TrackerMap):
        return name
    key = str(name).strip().lower().replace("-", "_")
    aliases = {"nite": "openni", "openni_tracker": "openni", "azure": "azure_kinect", "k4abt": "azure_kinect"}
    key = aliases.get(key, key)
    if key not in TRACKERS:
        raise InputError(f"unknown tracker {name!r}; expected one of: {', '.join(TRACKERS)}")
    return TRACKERS[key]


_TF_FRAME = re.compile(r"^(?P<name>.+?)_(?P<user>\d+)$")


def parse_tf_frame(frame_id: str) -> tuple[str, str] | None:
    """``"/head_1"`` -> ``("head", "1")``: an openni_tracker-style TF child frame, or None.

    A namespace before the last ``/`` is dropped. Frames without a numeric user suffix give None.
    """
    last = str(frame_id).strip().rstrip("/").rsplit("/", 1)[-1]
    m = _TF_FRAME.match(last)
    if m is None:
        return None
    return m.group("name"), m.group("user")


def detect_mirrored(
    positions: Mapping[Joint, ArrayLike], up: ArrayLike, sensor: ArrayLike = (0.0, 0.0, 0.0)
) -> bool | None:
    """Whether sides look swapped, for a person assumed to face the sensor.

    ``positions`` maps ``left_shoulder``, ``right_shoulder`` (and optionally ``left_hip``,
    ``right_hip``) to arrays of shape ``(n_frames, 3)`` or ``(3,)`` as *labelled*. With the labels
    taken at face value the person's forward direction is ``up x (right - left)``; if it points away
    from the sensor in most frames, the labels are mirrored. Returns None when it cannot tell (joints
    missing, or the person side-on to the sensor).
    """
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    votes: list[NDArray[np.float64]] = []
    for a, b in ((Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER), (Joint.LEFT_HIP, Joint.RIGHT_HIP)):
        if a not in positions or b not in positions:
            continue
        left = np.asarray(positions[a], dtype=np.float64).reshape(-1, 3)
        right = np.asarray(positions[b], dtype=np.float64).reshape(-1, 3)
        forward = np.cross(u, right - left)
        to_sensor = np.asarray(sensor, dtype=np.float64) - 0.5 * (left + right)
        norm = np.linalg.norm(forward, axis=1) * np.linalg.norm(to_sensor, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.sum(forward * to_sensor, axis=1) / norm
        votes.append(cos[np.isfinite(cos)])
    if not votes:
        return None
    cos_all = np.concatenate(votes)
    if cos_all.size == 0:
        return None
    med = float(np.median(cos_all))
    if abs(med) < 0.3:
        return None
    return med < 0
