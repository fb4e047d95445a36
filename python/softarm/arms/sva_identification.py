"""Identify the SVA coefficients d_ij of (3.32) from load-cell step tests (Section 3.2.3).

Data: per voltage V_i, the force f_i(t) of a step on for ``on_s`` seconds, then off. Model: the
pulse response of (3.31) with the cooling rule of :mod:`softarm.arms.sva` (heating with the poles
of V, cooling with the same poles and no drive), clipped at zero force.

Three stages, each a least-squares problem (scipy):

1. per voltage, (b0, b1, b2) of the pulse response (a few starts, bounded b1, b2 > 0);
2. (3.32) by linear regression: b0 ~ V, b1 ~ V^2, b2 ~ V, giving d_ij;
3. all six d_ij jointly by nonlinear least squares on every sample of every voltage, started
   from stage 2.

The fit quality is the NRMSE per voltage: RMSE / (max f - min f) of the measured curve, in percent
(the dissertation's "under 5 %" for all voltages).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from softarm.arms.sva import COEFFICIENTS, SVAForceModel


@dataclass
class SVAFit:
    """Result of :func:`identify`.

    model : the identified SVAForceModel.
    voltages : (n,) [V]; nrmse_percent, rmse_n : (n,) per voltage; per_voltage_b : (n, 3) stage-1
    (b0, b1, b2); t : (T,) [s]; measured, fitted : (n, T) [N]; cost : final sum of squares [N^2].
    """

    model: SVAForceModel
    voltages: np.ndarray
    nrmse_percent: np.ndarray
    rmse_n: np.ndarray
    per_voltage_b: np.ndarray
    t: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray
    cost: float
    success: bool


def _pulse(b0, b1, b2, t, on_s):
    m = SVAForceModel(b0, 0.0, 0.0, b1, 0.0, b2, v_max=np.inf)   # V = 0 row gives (b0, b1, b2)
    return np.maximum(m.pulse_response(0.0, t, on_s), 0.0)


def _model_curves(d, volts, t, on_s):
    m = SVAForceModel.from_vector(d, v_max=np.inf)
    return np.array([np.maximum(m.pulse_response(v, t, on_s), 0.0) for v in volts])


def identify(t, voltages, forces, on_s: float) -> SVAFit:
    """Fit d_ij of (3.32) to step tests.

    Parameters
    ----------
    t : array (T,)
        Sample times from the voltage step [s].
    voltages : array (n,)
        Step voltage of each test [V] (at least 2 distinct nonzero values).
    forces : array (n, T)
        Measured force [N].
    on_s : float
        How long the voltage was on [s].
    """
    t = np.asarray(t, dtype=float)
    volts = np.asarray(voltages, dtype=float)
    F = np.asarray(forces, dtype=float)
    if F.shape != (len(volts), len(t)):
        raise ValueError(f"forces must have shape (len(voltages), len(t)) = "
                         f"({len(volts)}, {len(t)}), got {F.shape}")
    if len(np.unique(volts[volts > 0])) < 2:
        raise ValueError("voltages needs at least two distinct positive values to fit (3.32)")
    if not np.all(np.isfinite(F)):
        raise ValueError("forces contains NaN or inf")
    # stage 1: (F_ss = b0/b2, b1, b2) per voltage, log-parametrized rates
    per_b = np.zeros((len(volts), 3))
    for i, v in enumerate(volts):
        f = F[i]
        fmax = max(float(np.max(f)), 1e-6)

        def res(x, f=f):
            b2, b1 = np.exp(x[2]), np.exp(x[1])
            return _pulse(x[0] * b2, b1, b2, t, on_s) - f

        best = None
        for lb1 in np.log([0.2, 1.0, 5.0]):
            for lb2 in np.log([0.005, 0.03, 0.2]):
                r = least_squares(res, [1.2 * fmax, lb1, lb2], method="trf",
                                  x_scale=[fmax, 1.0, 1.0])
                if best is None or r.cost < best.cost:
                    best = r
        b2, b1 = np.exp(best.x[2]), np.exp(best.x[1])
        per_b[i] = (best.x[0] * b2, b1, b2)
    # stage 2: (3.32) by linear regression
    d11, d12 = np.polyfit(volts, per_b[:, 0], 1)
    d21, d22 = np.polyfit(volts**2, per_b[:, 1], 1)
    d31, d32 = np.polyfit(volts, per_b[:, 2], 1)
    d0 = np.array([d11, d12, d21, d22, d31, d32])
    # stage 3: joint nonlinear least squares on all samples
    scale = np.maximum(np.abs(d0), 1e-5)
    sol = least_squares(lambda x: (_model_curves(x * scale, volts, t, on_s) - F).ravel(),
                        d0 / scale, method="trf", x_scale="jac")
    d = sol.x * scale
    fitted = _model_curves(d, volts, t, on_s)
    rmse = np.sqrt(np.mean((fitted - F) ** 2, axis=1))
    span = F.max(axis=1) - F.min(axis=1)
    nrmse = 100.0 * rmse / np.where(span > 0, span, np.nan)
    return SVAFit(SVAForceModel.from_vector(d), volts, nrmse, rmse, per_b, t, F, fitted,
                  float(sol.cost), bool(sol.success))


def coefficient_table(fit: SVAFit, published: SVAForceModel | None = None) -> list[dict]:
    """Records {"table": "3.2", "coefficient", "identified", "published", "rel_error"}."""
    pub = published or SVAForceModel.published()
    rows = []
    for k in COEFFICIENTS:
        a, b = getattr(fit.model, k), getattr(pub, k)
        rows.append({"table": "3.2", "coefficient": k, "identified": float(a),
                     "published": float(b), "rel_error": float(abs(a - b) / abs(b))})
    return rows
