"""The identified 25 mm manipulator model of Section 2.2.5 (eq. 2.19) and its coordinates.

Coordinate convention (Errata E10 of shared/DESIGN.md), used everywhere in this package:

* The printed model (A, B, C, D) is in *deviation coordinates* about its operating point: zero
  input gives zero output. The operating point is the half-actuated manipulator (both SVAs at
  50 % PWM, the "50 % shift" of Section 2.2.5), i.e. p1 = p2 = 2.5 mm, so theta0 = 0 and
  rho0 = d + 2.5 mm = 27.5 mm for d = 25 mm (11.5 mm for d = 9 mm).
* Inputs u = (V1, V2) are 12-bit PWM counts relative to mid-scale 2048 (the dissertation does not
  state the unit; the printed DC gain, about 0.006 per unit, only gives millimetre motion for
  counts, not volts). The physical range is -2048 ... +2047.
* Outputs y = (theta - theta0, rho - rho0) with theta in rad and rho in mm. These are the native
  units of the printed numbers; this module and the reports are the only places where mm are used
  (the dissertation reports mm), the kinematics module works in metres.
* References (2.27) are tip paths x, y in mm (Tables 2.2-2.3); they are mapped to the model's
  output coordinates by (2.18) minus the operating point. Errors are reported back in tip x, y mm
  after mapping outputs through the inverse of (2.18).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softarm.manipulator import kinematics
from softarm.published import section

_REF = section("manipulator_2dof_ch2_2")

#: PWM mid-scale (50 % duty) of the 12-bit PCA9685, the input operating point in counts.
PWM_MID_COUNTS: int = 2 ** (_REF["pwm_bits"] - 1)
#: Half-activated SVA height (m): the operating point p1 = p2.
OPERATING_HEIGHT_M: float = 0.5 * sum(kinematics.HEIGHT_RANGE_M)


@dataclass(frozen=True)
class ManipulatorModel:
    """A linear state-space model (2.19) in the deviation coordinates described above.

    Attributes
    ----------
    A : (n, n) array, 1/s.   B : (n, 2) array, output units per count per s.
    C : (2, n) array.        D : (2, 2) array.
    d_m : extension length in m (sets the operating point rho0).
    rho0_mm, theta0_rad : operating point of the outputs.
    name : label used in reports.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    d_m: float
    rho0_mm: float
    theta0_rad: float = 0.0
    name: str = "model"
    notes: str = field(default="", compare=False)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def tip_to_output(self, x_mm, y_mm) -> np.ndarray:
        """Tip path (x, y) in mm -> model outputs (theta - theta0 [rad], rho - rho0 [mm]).

        x_mm, y_mm: arrays of shape (T,). Returns shape (T, 2). Implements (2.18).
        """
        theta, rho = kinematics.polar(x_mm, y_mm)
        return np.column_stack([np.ravel(theta) - self.theta0_rad, np.ravel(rho) - self.rho0_mm])

    def output_to_tip(self, y_dev) -> np.ndarray:
        """Model outputs, shape (T, 2), -> tip (x, y) in mm, shape (T, 2); inverse of (2.18)."""
        y_dev = np.atleast_2d(np.asarray(y_dev, dtype=float))
        x, y = kinematics.cartesian(y_dev[:, 0] + self.theta0_rad, y_dev[:, 1] + self.rho0_mm)
        return np.column_stack([x, y])


def operating_rho_mm(d_m: float) -> float:
    """rho at the half-activated operating point for extension d (m), in mm, from (2.17)-(2.18)."""
    x, y = kinematics.forward_kinematics(OPERATING_HEIGHT_M, OPERATING_HEIGHT_M, d_m)
    return float(np.hypot(x, y)) * 1e3


def printed_model_25mm() -> ManipulatorModel:
    """The identified 25 mm model exactly as printed in Section 2.2.5 (rounded to 4 decimals)."""
    m = _REF["identified_model_d25mm"]
    d = kinematics.EXTENSIONS_M[0]
    return ManipulatorModel(
        A=np.array(m["A"], dtype=float), B=np.array(m["B"], dtype=float),
        C=np.array(m["C"], dtype=float), D=np.array(m["D"], dtype=float),
        d_m=d, rho0_mm=operating_rho_mm(d), name="printed_25mm",
        notes="Section 2.2.5 identified model; inputs PWM counts about 2048, outputs (rad, mm)")


def model_9mm_borrowed() -> ManipulatorModel:
    """The 25 mm dynamics placed at the 9 mm operating point (rho0 = 11.5 mm).

    The dissertation prints no 9 mm model. The SVAs are the same, so for the payload array and the
    9 mm trajectories we reuse the 25 mm (A, B, C, D) with the 9 mm kinematics; this is our
    assumption, not a published model.
    """
    base = printed_model_25mm()
    d = kinematics.EXTENSIONS_M[1]
    return ManipulatorModel(A=base.A, B=base.B, C=base.C, D=base.D, d_m=d,
                            rho0_mm=operating_rho_mm(d), name="borrowed_9mm",
                            notes="25 mm identified dynamics at the 9 mm operating point")


def printed_gains() -> dict[str, np.ndarray]:
    """The printed controller gains for the 25 mm model: K_Hinf (2x2), K_O (2x4), L (4x2)."""
    obs = _REF["observer_controller_d25mm"]
    return {"K_Hinf": np.array(_REF["hinf_output_feedback_d25mm"]["K_Hinf"], dtype=float),
            "K_O": np.array(obs["K_O"], dtype=float), "L": np.array(obs["L"], dtype=float)}
