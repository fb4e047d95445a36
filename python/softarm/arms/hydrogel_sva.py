"""The hydrogel SVA arm of Section 3.2: backbone rod, water, and its 16 soft voxel actuators.

Geometry (Section 3.2.1, read from seed_values.json): a 4.5 x 11 x 45 mm printed backbone with
orthogonal plates holding 16 SVAs of 4.5 mm, two per segment, 8 segments; 3 g in total, so the
density over the backbone volume is 1346.8 kg/m^3. The arm is clamped horizontally in water; it
bends in the vertical plane, about the 11 mm side (the 4.5 mm thickness is the bending depth).

Frames: the rod's local z runs along the backbone (global +x, ``presets.horizontal_base``), its
local x points down (global -z). The dissertation's tip coordinate "X" (Figs. 3.12, 3.14,
Table 3.3) is the vertical one: here global z, positive up. SVAs 1-8 are the top row, 9-16 the
bottom row; SVA i and SVA i + 8 share segment i, segment 1 at the clamp (Table 3.3 never puts
two SVAs of one segment on together under this numbering).
"""

from __future__ import annotations

import numpy as np

from softarm.presets import WATER_DENSITY, horizontal_base
from softarm.reference import section
from softarm.rod import Rod

GRAVITY = (0.0, 0.0, -9.81)


def robot_values() -> dict:
    """Section 3.2.1's numbers (seed_values.json)."""
    return section("hydrogel_arm_ch3_2")["robot"]


def backbone_rod(E: float, N: int = 16, tau: float = 0.0, poisson: float = 0.5) -> Rod:
    """The backbone as a rectangular Cosserat rod, clamped horizontally.

    Parameters
    ----------
    E : float
        Young's modulus [Pa] (to be calibrated: see :mod:`softarm.arms.vibration`, E11).
    N : int
        Intervals (a multiple of 8 puts segment boundaries on nodes).
    tau : float
        Structural damping time [s] (B = tau K); 0 leaves damping to the water drag.
    poisson : float
        Poisson ratio (G = E / (2 (1 + poisson))).
    """
    r = robot_values()
    thick, wide, length = (1e-3 * x for x in r["backbone_size_mm"])
    return Rod(length=length, N=N, E=E, density=r["density_kg_m3"], width=thick, height=wide,
               poisson=poisson, tau=tau, base_rotation=horizontal_base())


def environment() -> dict:
    """Keyword arguments of Simulator for the water tank: gravity, rho_w (buoyancy of (3.29))."""
    return {"gravity": GRAVITY, "fluid_density": WATER_DENSITY}
