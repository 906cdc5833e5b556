"""Distances in the corrected angles (paper Sec. 5): the metrics, and thresholds across dimensions.

A leaf of the model package: numpy and the error hierarchy only, so that the models, the fast kernel
(:mod:`deixis.model.kernel`) and the resolver (:mod:`deixis.resolve.decide`) share one definition.

Metrics (``metric=``; the decision between them: :mod:`deixis.model.angular`)
    ``"mahalanobis"``: ``D = sqrt(r^T S^-1 r)`` with the covariance ``S`` of the angular error in
    radians squared (diagonal or full); unitless, ``D^2`` chi-square distributed for a Gaussian error.
    ``"paper"``: the formula as printed, ``S = diag(sigma)`` with angles and sigmas in degrees:
    ``D = sqrt(theta^2 / sigma_theta + psi^2 / sigma_psi)``.
Thresholds (:func:`chi_threshold`)
    ``D <= 2`` holds ``1 - exp(-2) = 86.5%`` of a 2-D Gaussian. A model over several rays has a residual
    of ``dof`` dimensions; the threshold with the same coverage there is the chi-square quantile.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError

__all__ = ["METRICS", "Metric", "check_metric", "chi_threshold", "mahalanobis"]

Metric = Literal["mahalanobis", "paper"]
#: ``mahalanobis``: covariance diag(sigma^2) (or full), unitless. ``paper``: the paper's literal
#: S = diag(sigma) with angles and sigmas in degrees (D then has units of sqrt(degrees)).
METRICS: tuple[Metric, ...] = ("mahalanobis", "paper")


def check_metric(metric: object) -> Metric:
    """``metric`` if it names a metric, else :class:`InputError` listing them."""
    if metric not in METRICS:
        raise InputError(f"unknown metric {metric!r}; expected one of {', '.join(METRICS)}")
    return metric


def mahalanobis(
    residuals: ArrayLike, covariance: ArrayLike, *, metric: str = "mahalanobis"
) -> NDArray[np.float64]:
    """Distances ``sqrt(r^T S^-1 r)`` of residual angles ``(..., 2)`` in radians.

    ``metric="paper"`` uses ``S = diag(sigma)`` in degrees, as printed in the paper (``covariance``'s
    diagonal gives sigma^2).
    """
    r = np.asarray(residuals, dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    if check_metric(metric) == "paper":
        sigma_deg = np.rad2deg(np.sqrt(np.diag(cov)))
        r_deg = np.rad2deg(r)
        out_p: NDArray[np.float64] = np.sqrt(np.sum(r_deg**2 / sigma_deg, axis=-1))
        return out_p
    inv = np.linalg.inv(cov)
    out: NDArray[np.float64] = np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", r, inv, r), 0.0))
    return out


def chi_threshold(dof: int, d_thresh: float = 2.0) -> float:
    """The distance threshold in ``dof`` dimensions with the coverage ``d_thresh`` has in two.

    ``D <= 2`` holds ``1 - exp(-2) = 86.5%`` of a 2-D Gaussian; this returns the ``D`` that holds the
    same share of a ``dof``-dimensional one (chi-square quantile).
    """
    from scipy.stats import chi2

    if dof == 2:
        return float(d_thresh)
    coverage = float(chi2.cdf(d_thresh**2, 2))
    return float(np.sqrt(chi2.ppf(coverage, dof)))
