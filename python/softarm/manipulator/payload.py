"""Payload transport by an array of four 9 mm manipulators, Section 2.2.12 (Fig. 2.11, Table 2.4).

Four manipulators in a row carry a flat plate on their tips; neighbours run the same reference
path with a 180 degree phase shift (manipulators 1, 3 against 2, 4), so the plate is alternately
carried by one pair while the other pair returns underneath it.

Contact model (our choice; the dissertation gives no model):

* each tip follows its closed-loop tracked path (from :func:`softarm.manipulator.tracking.track`)
  and yields vertically under the contact force with stiffness ``tip_stiffness_n_per_m`` (the
  hydrogel SVAs; the thermal actuator is far too slow to react within a contact phase);
* the plate stays horizontal and is quasi-static (its inertia is negligible at tip speeds of
  0.1 mm/s): its height makes the normal forces N_i = k max(0, y_i - Y) balance its apparent
  weight in water (buoyancy of the acrylic plate and steel loads included);
* tangential forces are regularized Coulomb friction, F_i = mu N_i tanh((v_i - V) / v_s), plus
  viscous water drag -c V on the plate; the plate velocity V solves sum F_i - c V = 0.

SI units inside; :func:`transport` reports the displacement in mm at its edge (Table 2.4 unit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from softarm.manipulator.model import ManipulatorModel, model_9mm_borrowed
from softarm.manipulator.tracking import track
from softarm.synthesis.observer import LTIController

G_M_S2 = 9.81
RHO_WATER = 1000.0      # kg/m^3
RHO_ACRYLIC = 1180.0    # kg/m^3, the clear acrylic plate
RHO_STEEL = 7900.0      # kg/m^3, the stainless-steel nuts used as extra load


@dataclass(frozen=True)
class ContactParams:
    """Contact and friction parameters of the payload model (SI)."""

    tip_stiffness_n_per_m: float = 120.0   # two SVAs, E ~ 5 kPa swollen hydrogel, 36 mm^2, 3 mm
    friction_coefficient: float = 0.5
    slip_velocity_m_s: float = 1e-7        # regularization of the Coulomb law
    drag_n_s_per_m: float = 1e-3           # viscous drag of the plate in water

    def __post_init__(self):
        for name in ("tip_stiffness_n_per_m", "friction_coefficient", "slip_velocity_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.drag_n_s_per_m < 0:
            raise ValueError(f"drag_n_s_per_m must be >= 0, got {self.drag_n_s_per_m}")


def apparent_weight_n(plate_mass_kg: float, load_mass_kg: float = 0.0) -> float:
    """Weight minus buoyancy in water of an acrylic plate plus steel loads, in N."""
    if plate_mass_kg <= 0 or load_mass_kg < 0:
        raise ValueError("plate mass must be positive and load mass non-negative (kg)")
    return G_M_S2 * (plate_mass_kg * (1 - RHO_WATER / RHO_ACRYLIC)
                     + load_mass_kg * (1 - RHO_WATER / RHO_STEEL))


def plate_height(tip_y: np.ndarray, weight_n: float, k: float) -> float:
    """Plate height Y (m) with sum_i k max(0, y_i - Y) = weight (piecewise linear, exact)."""
    ys = np.sort(np.asarray(tip_y, dtype=float))[::-1]
    for j in range(1, len(ys) + 1):
        Y = (ys[:j].sum() - weight_n / k) / j          # the j highest tips in contact
        if j == len(ys) or Y >= ys[j]:
            return float(Y)
    raise AssertionError("unreachable")


def plate_velocity(tip_vx: np.ndarray, normal: np.ndarray, p: ContactParams) -> float:
    """Plate velocity V (m/s) balancing friction mu N_i tanh((v_i - V)/v_s) and drag c V."""
    def force(V):
        return (p.friction_coefficient * np.sum(normal * np.tanh((tip_vx - V)
                                                                 / p.slip_velocity_m_s))
                - p.drag_n_s_per_m * V)
    lo, hi = float(np.min(tip_vx)) - 1e-9, float(np.max(tip_vx)) + 1e-9
    if np.all(normal <= 0):
        return 0.0
    return float(brentq(force, lo, hi, xtol=1e-15))


@dataclass(frozen=True)
class TransportResult:
    """Plate displacement over the gait cycles; t (T,) s, plate_x (T,) m, tips (4, T, 2) m."""

    t_s: np.ndarray
    plate_x_m: np.ndarray
    tips_m: np.ndarray
    dx_mm: float
    ideal_dx_mm: float


def transport(ctrl: LTIController, shape: str = "ellipse", period_s: float = 60.0,
              cycles: int = 5, plate_mass_g: float = 2.7, load_g: float = 0.0,
              params: ContactParams | None = None, model: ManipulatorModel | None = None,
              dt_s: float = 0.05) -> TransportResult:
    """Simulate the four-manipulator array for ``cycles`` gait cycles after one approach cycle.

    Manipulators 1 and 3 run the path with phase 0, 2 and 4 with phase 0.5 (180 degrees). The
    tips' paths come from closed-loop tracking with ``ctrl`` on ``model`` (default: the 25 mm
    dynamics at the 9 mm operating point, :func:`model_9mm_borrowed`). Returns the plate
    displacement dx_mm after the gait cycles and, for comparison, ideal_dx_mm, the displacement
    of a no-slip transfer (each pair carries the plate while it is the higher one).
    """
    p = ContactParams() if params is None else params
    model = model_9mm_borrowed() if model is None else model
    runs = []
    for phase in (0.0, 0.5):
        res = track(model, ctrl, shape=shape, cycles=cycles + 1, dt_s=dt_s, period_s=period_s,
                    phase=phase)
        runs.append(res)
    t = runs[0].t_s
    gait = t >= period_s - 1e-9
    tips = np.stack([runs[0].tip_mm, runs[1].tip_mm, runs[0].tip_mm, runs[1].tip_mm]) * 1e-3
    tips = tips[:, gait]
    t = t[gait] - t[gait][0]
    vx = np.gradient(tips[:, :, 0], dt_s, axis=1)
    W = apparent_weight_n(plate_mass_g * 1e-3, load_g * 1e-3)
    k = p.tip_stiffness_n_per_m
    X = np.zeros(len(t))
    X_ideal = np.zeros(len(t))
    for i in range(len(t) - 1):
        y = tips[:, i, 1]
        Y = plate_height(y, W, k)
        N = k * np.maximum(0.0, y - Y)
        V = plate_velocity(vx[:, i], N, p)
        X[i + 1] = X[i] + V * dt_s
        top = np.argmax(y)
        X_ideal[i + 1] = X_ideal[i] + vx[top, i] * dt_s
    return TransportResult(t, X, tips, float(X[-1] - X[0]) * 1e3,
                           float(X_ideal[-1] - X_ideal[0]) * 1e3)


def table_2_4_rows() -> list[dict]:
    """The published rows of Table 2.4 (trajectory, plate + load mass, gait period, dX)."""
    from softarm.published import section

    return section("manipulator_2dof_ch2_2")["table_2_4_payload"]


__all__ = ["ContactParams", "TransportResult", "apparent_weight_n", "plate_height",
           "plate_velocity", "table_2_4_rows", "transport"]
