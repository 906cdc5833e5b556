"""The paper's Tables 1-2 as preset error models, exactly as printed.

Each row is ``(theta mean, theta sigma, psi mean, psi sigma)`` in degrees for Targets 1-7 and ALL, for the
four methods ``{MS,NI}-{Elbow,Head}-Hand`` (MS = Microsoft Kinect SDK 1.5, NI = OpenNI NITE 1.5).

Decision on the printed negative sigmas: three of the 64 standard deviations are printed negative
(psi sigma of Target 7 for NI-Elbow-Hand, MS-Head-Hand and NI-Head-Hand: -3.0, -2.9, -2.5). A standard
deviation cannot be negative and the magnitudes match their neighbours, so we read the minus as a
typographic slip and use the absolute value. The printed value is kept in :data:`PRINTED` and every
preset built from such a cell says so in its ``notes``.

Names: ``NI-Elbow-Hand`` is the ALL-targets row; ``NI-Elbow-Hand/T2`` is Target 2's row (the paper uses
Target 2 in its Sec. 8 experiment). Matching is case-insensitive.
"""

from __future__ import annotations

from deixis.errors import InputError

__all__ = ["METHODS", "PRINTED", "TARGETS", "preset_names", "preset_row"]

METHODS = ("MS-Elbow-Hand", "NI-Elbow-Hand", "MS-Head-Hand", "NI-Head-Hand")
TARGETS = ("T1", "T2", "T3", "T4", "T5", "T6", "T7", "ALL")

Row = tuple[float, float, float, float]

#: Tables 1-2 as printed: PRINTED[method][target] = (mu_theta, sigma_theta, mu_psi, sigma_psi), degrees.
PRINTED: dict[str, dict[str, Row]] = {
    "MS-Elbow-Hand": {
        "T1": (-15.7, 2.9, 5.5, 6.1),
        "T2": (-4.3, 6.6, 7.8, 3.1),
        "T3": (-3.7, 2.4, 7.4, 3.1),
        "T4": (-3.6, 1.9, 11.5, 2.9),
        "T5": (-14.5, 4.1, 11.6, 3.7),
        "T6": (-16.6, 3.3, 9.9, 3.7),
        "T7": (-20.8, 3.7, 5.7, 3.4),
        "ALL": (-11.3, 7.7, 8.5, 4.5),
    },
    "NI-Elbow-Hand": {
        "T1": (-16.4, 2.9, 4.3, 7.0),
        "T2": (-3.8, 6.6, 11.3, 10.9),
        "T3": (-4.8, 2.6, 9.7, 3.4),
        "T4": (-4.0, 4.7, 12.4, 2.5),
        "T5": (-12.9, 4.2, 9.7, 5.1),
        "T6": (-16.2, 2.6, 11.7, 3.7),
        "T7": (-20.2, 4.5, 8.1, -3.0),
        "ALL": (-11.2, 7.6, 9.6, 6.3),
    },
    "MS-Head-Hand": {
        "T1": (7.7, 2.6, -12.0, 5.3),
        "T2": (10.8, 6.4, -9.1, 3.2),
        "T3": (2.2, 2.0, -8.3, 3.2),
        "T4": (-4.0, 1.7, -4.3, 3.2),
        "T5": (-9.4, 1.9, -11.6, 3.0),
        "T6": (-7.1, 4.7, -13.8, 1.8),
        "T7": (-8.0, 5.5, -15.6, -2.9),
        "ALL": (-1.1, 8.5, -10.7, 4.8),
    },
    "NI-Head-Hand": {
        "T1": (8.5, 2.6, -11.7, 6.1),
        "T2": (10.2, 6.7, -5.7, 8.0),
        "T3": (2.0, 2.3, -2.9, 4.7),
        "T4": (-3.2, 2.5, 1.45, 4.8),
        "T5": (-11.5, 1.5, -4.7, 4.8),
        "T6": (-11.2, 4.8, -4.9, 2.9),
        "T7": (-12.3, 5.2, -8.9, -2.5),
        "ALL": (-2.4, 9.6, -5.3, 6.4),
    },
}


def preset_names() -> list[str]:
    """Every preset name: ``NI-Elbow-Hand``, ``NI-Elbow-Hand/T1`` ... for the four methods."""
    names = []
    for method in METHODS:
        names.append(method)
        names.extend(f"{method}/{t}" for t in TARGETS[:-1])
    return names


def preset_row(name: str) -> tuple[str, str, Row, list[str]]:
    """Look up a preset: ``(method, target, (mu_t, |sigma_t|, mu_p, |sigma_p|) in degrees, notes)``."""
    method_text, _, target_text = name.strip().partition("/")
    method = next((m for m in METHODS if m.lower() == method_text.lower()), None)
    target = (target_text or "ALL").upper()
    if target.isdigit():
        target = f"T{target}"
    if method is None or target not in TARGETS:
        raise InputError(
            f"unknown preset {name!r}; expected METHOD or METHOD/Tn with METHOD one of "
            f"{', '.join(METHODS)} and n in 1..7"
        )
    mu_t, s_t, mu_p, s_p = PRINTED[method][target]
    notes = []
    for label, value in (("theta", s_t), ("psi", s_p)):
        if value < 0:
            notes.append(
                f"{method} {target}: {label} sigma printed as {value}; used {abs(value)} "
                f"(a standard deviation cannot be negative)"
            )
    return method, target, (mu_t, abs(s_t), mu_p, abs(s_p)), notes
