"""Simulated pressure regulators: first-order chamber pressure dynamics behind the board."""

from __future__ import annotations

import numpy as np

from ..drivers.pressure import DEFAULT_FULL_SCALE_PA, pa_to_adc_counts, setpoint_counts_to_pa


class RegulatorModel:
    """Simulated twin of ``n`` regulators with first-order pressure dynamics.

    Parameters
    ----------
    n : number of chambers (regulators).
    tau_s : time constant (s) of ``tau dp/dt = p_d - p``.
    full_scale_pa : regulator full scale (Pa), maps 4095 set-point counts and 1023 ADC counts.
    noise_pa : standard deviation (Pa) of read-back noise; 0 for a deterministic twin.
    """

    def __init__(self, n: int = 8, tau_s: float = 0.12,
                 full_scale_pa: float = DEFAULT_FULL_SCALE_PA, noise_pa: float = 0.0,
                 seed: int = 0) -> None:
        if tau_s <= 0:
            raise ValueError(f"tau_s must be > 0 s, got {tau_s}")
        self.n = int(n)
        self.tau_s = float(tau_s)
        self.full_scale_pa = float(full_scale_pa)
        self.noise_pa = float(noise_pa)
        self.pressure_pa = np.zeros(self.n)
        self.setpoint_pa = np.zeros(self.n)
        self._rng = np.random.default_rng(seed)

    def set_counts(self, counts) -> None:
        """Apply set-points given in 12-bit counts, shape (n,)."""
        self.setpoint_pa = setpoint_counts_to_pa(np.asarray(counts), self.full_scale_pa)

    def step(self, dt_s: float) -> None:
        """Advance the chamber pressures by ``dt_s`` seconds (exact solution of the linear ODE)."""
        a = np.exp(-max(dt_s, 0.0) / self.tau_s)
        self.pressure_pa = self.setpoint_pa + (self.pressure_pa - self.setpoint_pa) * a

    def adc_counts(self) -> list[int]:
        """Measured pressures as the firmware reports them (10-bit ADC counts), length n."""
        p = self.pressure_pa
        if self.noise_pa > 0:
            p = p + self._rng.normal(0.0, self.noise_pa, self.n)
        return [int(c) for c in pa_to_adc_counts(p, self.full_scale_pa)]
