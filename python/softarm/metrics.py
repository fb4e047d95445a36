"""Error metrics shared by every reproduction (tracking, identification, payload).

Conventions (the dissertation's): errors are computed per channel over time, normalized by the
range (max - min) of the reference of that channel, and averaged over channels (nodes, axes).
All functions take arrays shaped (T,) or (T, C) -- time first -- and return percent where the
name says so.
"""

from __future__ import annotations

import numpy as np


def _as_2d(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim < 2:
        raise ValueError(f"{name} must have shape (T,) or (T, ...), got {a.shape}")
    a = a.reshape(a.shape[0], -1)
    if a.shape[0] < 1:
        raise ValueError(f"{name} must contain at least one time sample")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _pair(actual, reference) -> tuple[np.ndarray, np.ndarray]:
    y = _as_2d("actual", actual)
    r = _as_2d("reference", reference)
    if y.shape != r.shape:
        raise ValueError(f"actual {y.shape} and reference {r.shape} must have the same shape")
    return y, r


def _range(r: np.ndarray, floor: float | None) -> np.ndarray:
    rng = r.max(axis=0) - r.min(axis=0)
    if floor is not None:
        rng = np.maximum(rng, floor)
    if np.any(rng <= 0):
        raise ValueError("reference has zero range in some channel; pass range_floor to "
                         "normalize constant references")
    return rng


def rmse(actual, reference) -> np.ndarray:
    """Root-mean-square error over time per channel, shape (C,)."""
    y, r = _pair(actual, reference)
    return np.sqrt(np.mean((y - r) ** 2, axis=0))


def mae(actual, reference) -> np.ndarray:
    """Mean absolute error over time per channel, shape (C,)."""
    y, r = _pair(actual, reference)
    return np.mean(np.abs(y - r), axis=0)


def nrmse_percent(actual, reference, range_floor: float | None = None) -> float:
    """Average over channels of RMSE / range(reference), in percent.

    This is the dissertation's "average NRMSE over all spatial nodes" (Section 3.1.3) when the
    channels are the nodes. ``range_floor`` guards channels whose reference is (nearly) constant.
    """
    y, r = _pair(actual, reference)
    return float(100.0 * np.mean(rmse(y, r) / _range(r, range_floor)))


def nmae_percent(actual, reference, range_floor: float | None = None) -> float:
    """Average over channels of MAE / range(reference), in percent (Tables 2.2-2.3)."""
    y, r = _pair(actual, reference)
    return float(100.0 * np.mean(mae(y, r) / _range(r, range_floor)))


def fit_percent(actual, reference) -> float:
    """Normalized-RMSE fit, 100 (1 - ||y - r|| / ||r - mean(r)||), averaged over channels.

    The usual system-identification "fit" (as in MATLAB's compare); 100 is a perfect fit.
    """
    y, r = _pair(actual, reference)
    num = np.linalg.norm(y - r, axis=0)
    den = np.linalg.norm(r - r.mean(axis=0), axis=0)
    if np.any(den <= 0):
        raise ValueError("reference is constant in some channel; fit is undefined")
    return float(np.mean(100.0 * (1.0 - num / den)))


def euclidean_mae(actual, reference) -> float:
    """Mean over time of the Euclidean distance between points, shape (T, C) -> float.

    The "x - y MAE" of Tables 2.2-2.3 (mean tip-position error in the plane).
    """
    y, r = _pair(actual, reference)
    return float(np.mean(np.linalg.norm(y - r, axis=1)))


def euclidean_nmae_percent(actual, reference) -> float:
    """:func:`euclidean_mae` over the diagonal of the reference's bounding box, in percent.

    The "x - y NMAE" of Tables 2.2-2.3: the printed values equal x-y MAE divided by
    sqrt(range_x^2 + range_y^2) of the reference (e.g. 0.131 mm / 1.612 mm = 8.1 %).
    """
    y, r = _pair(actual, reference)
    diag = float(np.linalg.norm(_range(r, None)))
    return 100.0 * euclidean_mae(y, r) / diag


def node_nrmse_percent(actual, reference, rel_range_floor: float = 1e-9) -> float:
    """The dissertation's "average NRMSE over all spatial nodes" (Section 3.1.3), in percent.

    ``actual``, ``reference``: arrays (T, N+1) of one component per node over time. Per node the
    RMSE over time is divided by the range (max - min) of that node's reference; the result is
    averaged over nodes. Nodes whose reference range is below ``rel_range_floor`` times the
    largest node range (e.g. the clamped base node, where the reference is identically zero)
    have no meaningful normalization and are left out of the average.
    """
    y, r = _pair(actual, reference)
    rng = r.max(axis=0) - r.min(axis=0)
    keep = rng > rel_range_floor * max(float(rng.max()), 0.0)
    if not np.any(keep):
        raise ValueError("reference has zero range at every node; NRMSE is undefined")
    return float(100.0 * np.mean(rmse(y[:, keep], r[:, keep]) / rng[keep]))
