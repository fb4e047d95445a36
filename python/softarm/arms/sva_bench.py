"""The SVA load-cell bench of Fig. 3.8 as a twin: one SVA glued between a fixed plate and a load
cell in a 25 deg C water chamber, read through the load-cell driver.

The twin's SVA is a :class:`~softarm.arms.sva.SVABank` with its own coefficients plus effects the
identified model (3.31) does not have: a thermal transport delay between the voltage and the
force, and the load cell's noise (in the bridge's V/V units, so it passes tare and calibration like
a real reading). The bench runs on a virtual clock; the driver's ``read_force_n`` samples the
force at the bench's current time. The identifier sees only the driver's readings and the voltage
it commanded.

Units: volts, seconds, newtons, kilograms.
"""

from __future__ import annotations

import numpy as np

from softarm.arms.sva import SVABank, SVAForceModel
from softarm.hardware.drivers.loadcell import G
from softarm.hardware.sim.loadcell_sim import SimLoadCell


class SVALoadCellBench:
    """An SVA on a simulated PhidgetBridge load cell (Section 3.2.3, Fig. 3.8).

    Parameters
    ----------
    model : SVAForceModel, optional
        The twin's true coefficients (default: Table 3.2).
    delay_s : float
        Thermal delay [s] from the commanded voltage to the SVA's response (not in (3.31)).
    noise_n : float
        Standard deviation of the load-cell noise expressed in newtons (converted to V/V with the
        cell's sensitivity).
    sensitivity_ratio_per_n : float
        Bridge output per newton [V/V per N] of the 0-100 g cell.
    seed : int
        Noise seed.
    """

    def __init__(self, model: SVAForceModel | None = None, *, delay_s: float = 0.0,
                 noise_n: float = 0.0, sensitivity_ratio_per_n: float = 1.02e-3, seed: int = 0):
        if not (np.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"delay_s must be >= 0 [s], got {delay_s}")
        if not (np.isfinite(noise_n) and noise_n >= 0):
            raise ValueError(f"noise_n must be >= 0 [N], got {noise_n}")
        self.sva = SVABank(1, model)
        self.delay_s = float(delay_s)
        self.t = 0.0
        self._pending: list[tuple[float, float]] = []   # (time the heater sees it, voltage)
        self._hanging_kg = 0.0
        self.cell = SimLoadCell(lambda _wall_t: self._force_now(),
                                sensitivity_ratio_per_n=sensitivity_ratio_per_n,
                                noise_ratio=noise_n * sensitivity_ratio_per_n, seed=seed)

    def _force_now(self) -> float:
        return float(self.sva.force[0]) + self._hanging_kg * G

    def reset(self) -> None:
        """A fully swollen (cold) SVA at t = 0, nothing hanging."""
        self.sva.reset()
        self.t = 0.0
        self._pending.clear()
        self._hanging_kg = 0.0

    def hang_mass(self, mass_kg: float) -> None:
        """Hang a calibration mass on the cell (0 removes it)."""
        self._hanging_kg = float(mass_kg)

    def set_voltage(self, voltage: float) -> None:
        """Command the heater voltage [V] now; the SVA responds ``delay_s`` later."""
        self.sva.model.check_voltage(voltage)
        self._pending.append((self.t + self.delay_s, float(voltage)))

    def advance(self, until: float) -> None:
        """Run the bench to time ``until`` [s], applying delayed commands at their times."""
        if until < self.t:
            raise ValueError(f"until must be >= the bench time {self.t} s, got {until}")
        while self._pending and self._pending[0][0] <= until:
            t_on, v = self._pending.pop(0)
            if t_on > self.t:
                self.sva.advance(t_on - self.t)
                self.t = t_on
            self.sva.set_voltage([v])
        self.sva.advance(until - self.t)
        self.t = float(until)


def record_step_tests(bench: SVALoadCellBench, voltages, *, on_s: float = 40.0,
                      off_s: float = 40.0, rate_hz: float = 25.0, calibration_kg: float = 0.02,
                      progress=None):
    """Step tests through the load-cell driver: per voltage, tare, calibrate with a known mass,
    then ``on_s`` seconds at the voltage and ``off_s`` seconds off, sampled at ``rate_hz``.

    Returns
    -------
    t : ndarray (T,)
        Sample times from the voltage step [s].
    forces : ndarray (len(voltages), T)
        Forces read through ``LoadCell.read_force_n`` [N].
    """
    volts = np.asarray(voltages, dtype=float)
    bench.sva.model.check_voltage(volts, "voltages")
    n = int(round((on_s + off_s) * rate_hz))
    t = np.arange(n) / rate_hz
    forces = np.empty((len(volts), n))
    cell = bench.cell
    for i, v in enumerate(volts):
        bench.reset()
        cell.tare(n=50)                      # cold SVA, nothing hanging: zero
        bench.hang_mass(calibration_kg)
        cell.calibrate(calibration_kg, n=50)  # known mass: gain
        bench.hang_mass(0.0)
        bench.set_voltage(v)
        for k in range(n):
            bench.advance(t[k])
            if k == int(round(on_s * rate_hz)):
                bench.set_voltage(0.0)
            forces[i, k] = cell.read_force_n()
        if progress:
            progress(i + 1, len(volts))
    return t, forces
