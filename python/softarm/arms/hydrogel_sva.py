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

from softarm.actuators import ContractileElements
from softarm.arms.sva import SVABank, SVAForceModel
from softarm.presets import WATER_DENSITY, horizontal_base
from softarm.published import section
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


# ----- the SVAs on the backbone ---------------------------------------------------------------
N_SEGMENTS = 8


def plate_offset() -> float:
    """Distance [m] of an SVA's line of action from the backbone's centre line: half the backbone
    thickness plus half the voxel (the SVA sits on the plate against the backbone)."""
    r = robot_values()
    return 0.5e-3 * (r["backbone_size_mm"][0] + r["sva_size_mm"][0])


class SegmentSVAs:
    """Force model of one segment's two SVAs (top, bottom) for ``ContractileElements``:
    ``tension(volts (2,), dt)`` advances both voxels by dt with the held voltages and returns
    their tensions [N] (dt = inf: the steady forces)."""

    input_range = (0.0, 3.7)
    input_unit = "V"

    def __init__(self, model: SVAForceModel | None = None):
        self.bank = SVABank(2, model, pairs=[(0, 1)])
        self.input_range = (0.0, self.bank.model.v_max)

    def tension(self, volts, dt: float) -> np.ndarray:
        self.bank.set_voltage(volts)
        if not np.isfinite(dt):
            return self.bank.model.steady_force(self.bank.voltage)
        return self.bank.advance(dt).copy()

    def reset(self) -> None:
        self.bank.reset()


class SVASegment(ContractileElements):
    """The two SVAs of one segment as contractile elements at the plate offset (E13: an internal
    load of the segment's span, the corrected form of (3.30)).

    Element 0 is the top SVA (number i), element 1 the bottom one (i + 8). Inputs are voltages
    [V] in [0, 3.7]; both on at once is refused when the command is applied (Section 3.2.2).
    """

    def __init__(self, index: int, rod: Rod, model: SVAForceModel | None = None):
        if not 1 <= index <= N_SEGMENTS:
            raise ValueError(f"segment index must be 1..{N_SEGMENTS}, got {index}")
        ls = rod.length / N_SEGMENTS
        d = plate_offset()
        # local x points down (horizontal_base): the top SVA sits at x = -d
        super().__init__(f"segment{index}", span=((index - 1) * ls, index * ls),
                         offsets=[(-d, 0.0), (d, 0.0)], force_range=(0.0, 1.0),
                         force_model=SegmentSVAs(model))
        self.index = index

    def check(self, inputs) -> np.ndarray:
        a = super().check(inputs)
        if a[0] > 0 and a[1] > 0:
            raise ValueError(f"actuator {self.name!r}: SVAs {self.index} and {self.index + 8} share "
                             f"segment {self.index} and cannot both be on (got {a[0]:g} V and "
                             f"{a[1]:g} V; Section 3.2.2)")
        return a

    def saturate(self, inputs):
        c, sat = super().saturate(inputs)
        self.check(c)
        return c, sat


def sva_voltages_to_commands(volts) -> dict[str, np.ndarray]:
    """SVA voltages (16,) [V], index 0 = SVA 1, -> commands {"segment<i>": (top, bottom)}."""
    v = np.asarray(volts, dtype=float).reshape(-1)
    if v.shape != (2 * N_SEGMENTS,):
        raise ValueError(f"volts must have 16 entries (SVAs 1-16), got {v.shape}")
    return {f"segment{i + 1}": np.array([v[i], v[i + N_SEGMENTS]]) for i in range(N_SEGMENTS)}


def svas_on(numbers, voltage: float) -> np.ndarray:
    """Voltage vector (16,) with ``voltage`` on the SVAs ``numbers`` (1-based) and 0 elsewhere."""
    v = np.zeros(2 * N_SEGMENTS)
    for k in numbers:
        if not 1 <= int(k) <= 2 * N_SEGMENTS:
            raise ValueError(f"SVA numbers are 1..16, got {k}")
        v[int(k) - 1] = voltage
    return v


def hydrogel_arm(E: float, drag: float, *, N: int = 16, dt: float = 0.01, tau: float = 0.0,
                 model: SVAForceModel | None = None, sensors=None, **simulator_options):
    """The 16-SVA arm as a :class:`softarm.plant.SimulatedArm` in water.

    Parameters
    ----------
    E : float
        Backbone Young's modulus [Pa] (calibrated from the vibration tests, E11).
    drag : float
        Square-law drag C [kg/m^2] of (3.29), C = C I.
    N : int
        Intervals (a multiple of 8).
    dt : float
        Time step [s].
    model : SVAForceModel, optional
        SVA coefficients (default Table 3.2).

    Commands: {"segment<i>": (V_top, V_bottom)}; see :func:`sva_voltages_to_commands`.
    Measurements: "tip_pose" (1, 7) and the defaults of SimulatedArm.
    """
    from softarm.plant import Environment, SimulatedArm

    if N % N_SEGMENTS:
        raise ValueError(f"N must be a multiple of {N_SEGMENTS} (segment ends on nodes), got {N}")
    rod = backbone_rod(E, N, tau=tau)
    acts = [SVASegment(i, rod, model) for i in range(1, N_SEGMENTS + 1)]
    env = Environment(gravity=GRAVITY, fluid_density=WATER_DENSITY, drag=drag)
    return SimulatedArm(rod, acts, env, sensors, dt=dt, **simulator_options)
