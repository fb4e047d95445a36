"""The dissertation's arms as ready-made rods, with numbers read from seed_values.json.

Choices the dissertation leaves open are stated in each docstring (see docs/cosserat.md).
"""

from __future__ import annotations

import numpy as np

from softarm.published import section
from softarm.rod import Rod

WATER_DENSITY = 1000.0  # rho_w [kg/m^3] of (3.22)


def horizontal_base() -> np.ndarray:
    """R(0) that points the rod's local z axis along global +x (a horizontal arm, gravity -z)."""
    return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def _table_3_1_arm(material: str, scale: float, tapered: bool, N: int | None, kw: dict) -> Rod:
    """One of Table 3.1's two arms: its material, lengths scaled by ``scale`` from the hydrogel
    arm's, Poisson ratio 0.5 and tau = 2 x the hydrogel arm's measured vibration period (both
    overridable by keyword); ``tapered=False`` gives the uniform arm of the proximal radius."""
    t = section("cosserat_tracking_ch3_1")["table_3_1"]
    period = section("hydrogel_arm_ch3_2")["vibration_test"]["period_s"]
    args = {"E": t[f"E_{material}_Pa"], "density": t[f"rho_{material}_kg_m3"], "poisson": 0.5,
            "tau": 2 * period}
    args.update(kw)
    N = t["N_nodes"] if N is None else N  # N = 0 is an error (Rod checks), not "the default"
    L, rp, rd = scale * t["L_m"], scale * t["r_proximal_m"], scale * t["r_distal_m"]
    if tapered:
        return Rod.tapered(L, N, rp, rd, **args)
    return Rod(length=L, N=N, radius=rp, **args)


def hydrogel_arm(tapered: bool = True, N: int | None = None, **kw) -> Rod:
    """The hydrogel arm of Table 3.1 (L 45 mm, r_p 3 mm, r_d 0.5 mm, E 0.6 MPa, rho 1300).

    Not in Table 3.1, chosen here: Poisson ratio 0.5 (the incompressibility the Cosserat model
    assumes, G = E/3) and damping time tau = 2 x the measured tip vibration period of the
    hydrogel arm (Section 3.2.5, "tau is twice the period"), both overridable by keyword.
    ``tapered=False`` gives the uniform arm of radius r_p.
    """
    return _table_3_1_arm("hydrogel", 1.0, tapered, N, kw)


def hydrogel_drag_coefficient() -> float:
    """Square-law drag coefficient C [kg/m^2] of the hydrogel arm in water (Section 3.2.5)."""
    return float(section("hydrogel_arm_ch3_2")["vibration_test"]["damping_coefficient_kg_m2"])


def silicone_table_3_1_literal(tapered: bool = True, N: int | None = None, **kw) -> Rod:
    """Table 3.1's "silicone" arm taken literally: E 188 GPa, rho 2330 kg/m^3 (Errata E3: these
    are crystalline silicon's values), dimensions 10x the hydrogel arm."""
    return _table_3_1_arm("silicone", 10.0, tapered, N, kw)


def steel_cantilever(N: int = 40, **kw) -> Rod:
    """The steel benchmark of shared/DESIGN.md 3.1: E 200 GPa, r 1 mm, L 0.5 m, rho 8000 kg/m^3
    (Poisson 0.3). Used with a 20 g tip mass released under gravity."""
    args = {"E": 200e9, "poisson": 0.3, "density": 8000.0}
    args.update(kw)
    return Rod(length=0.5, N=N, radius=1e-3, **args)
