"""The recogniser's parameters (paper Sec. 3.2 and the extra evidence): :class:`GestureConfig`.

What each parameter means is written once, in :mod:`deixis.gesture.recognizer` (the state machine) and
:mod:`deixis.gesture.conditions` (the per-frame conditions); both read their thresholds from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from deixis.errors import InputError
from deixis.skeleton.joints import ARMS

__all__ = ["FUSIONS", "Fusion", "GestureConfig"]

Fusion = Literal["median", "mean", "first", "last"]
FUSIONS: tuple[Fusion, ...] = ("median", "mean", "first", "last")


def _deg(x: float) -> float:
    return float(np.deg2rad(x))


@dataclass(frozen=True)
class GestureConfig:
    """Parameters of the recogniser (SI units: seconds, metres, radians). See the module docstring.

    The paper's values are the defaults of ``window`` (T = 30 s), ``phi_g`` (45°) and ``hold_time``
    (Delta t_g = 0.5 s).
    """

    window: float = 30.0
    phi_g: float = _deg(45.0)
    hold_time: float = 0.5
    hold_radius: float = 0.05
    extend_radius: float = 0.08
    min_good: float = 0.8
    min_frames: int = 3
    max_gap: float = 0.4
    merge_gap: float = 0.5
    merge_angle: float = _deg(15.0)
    min_confidence: float = 0.3
    min_elbow_angle: float | None = _deg(100.0)
    min_hand_offset: float | None = 0.45
    min_straight_offset: float | None = 0.15
    max_hand_drop: float | None = 0.55
    min_thigh_distance: float | None = 0.28
    phi_steep: float | None = _deg(25.0)
    straight_elbow_angle: float = _deg(135.0)
    min_steep_reach: float = 0.45
    fuse_time: float | None = 1.0
    fusion: Fusion = "median"
    arms: tuple[str, ...] = ARMS

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise InputError(f"gesture {name} must be a positive number, got {v!r}")

        for name in ("window", "hold_time", "hold_radius", "extend_radius", "max_gap"):
            positive(name)
        if not 0 <= self.merge_gap < np.inf:
            raise InputError(f"gesture merge_gap must be >= 0 seconds, got {self.merge_gap!r}")
        if not 0 < self.phi_g < np.pi / 2:
            raise InputError(f"phi_g must lie in (0, 90) degrees, got {np.rad2deg(self.phi_g):.1f}")
        if not 0 < self.min_good <= 1:
            raise InputError(f"min_good must lie in (0, 1], got {self.min_good!r}")
        if not 0 <= self.min_confidence <= 1:
            raise InputError(f"min_confidence must lie in [0, 1], got {self.min_confidence!r}")
        if self.min_frames < 2:
            raise InputError(f"min_frames must be at least 2, got {self.min_frames!r}")
        if self.extend_radius < self.hold_radius:
            raise InputError("extend_radius must be at least hold_radius")
        if self.min_elbow_angle is not None and not 0 <= self.min_elbow_angle <= np.pi:
            raise InputError("min_elbow_angle must lie in [0, 180] degrees")
        if not 0 <= self.straight_elbow_angle <= np.pi:
            raise InputError("straight_elbow_angle must lie in [0, 180] degrees")
        if self.phi_steep is not None and not 0 < self.phi_steep <= self.phi_g:
            raise InputError(
                f"phi_steep must lie in (0, phi_g] = (0, {np.rad2deg(self.phi_g):.1f}] degrees or be None, "
                f"got {np.rad2deg(self.phi_steep):.1f}"
            )
        for name in (
            "min_hand_offset",
            "min_straight_offset",
            "max_hand_drop",
            "min_thigh_distance",
            "min_steep_reach",
        ):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and np.isfinite(v)):
                raise InputError(f"gesture {name} must be a number (arm lengths) or None, got {v!r}")
        if self.fuse_time is not None and not self.fuse_time > 0:
            raise InputError(f"fuse_time must be positive or None, got {self.fuse_time!r}")
        if self.fusion not in FUSIONS:
            raise InputError(f"unknown fusion {self.fusion!r}; expected one of {', '.join(FUSIONS)}")
        arms = tuple(self.arms)
        if not arms or any(a not in ARMS for a in arms):
            raise InputError(f"arms must be a non-empty subset of {ARMS}, got {self.arms!r}")
        object.__setattr__(self, "arms", arms)

    @classmethod
    def paper(cls, **changes: Any) -> GestureConfig:
        """The paper's recogniser alone: the two conditions of Sec. 3.2, no extra evidence."""
        base = {
            "min_elbow_angle": None,
            "min_hand_offset": None,
            "min_straight_offset": None,
            "max_hand_drop": None,
            "min_thigh_distance": None,
            "phi_steep": None,
        }
        return cls(**{**base, **changes})

    def to_dict(self) -> dict[str, Any]:
        """Plain values, angles in degrees (``*_deg``)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if key in ("phi_g", "merge_angle", "min_elbow_angle", "phi_steep", "straight_elbow_angle"):
                out[f"{key}_deg"] = None if value is None else round(float(np.rad2deg(value)), 6)
            elif key == "arms":
                out[key] = list(value)
            else:
                out[key] = value
        return out
