"""Simulated load cell: a bridge ratio following a force profile, through the driver's code."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..drivers.loadcell import LoadCell


class SimLoadCell(LoadCell):
    """Simulated twin: a bridge whose ratio follows ``force_fn(t_s)`` (N) through the cell's
    sensitivity, with optional noise, so tare/calibrate/read run the same code as the real one.

    sensitivity_ratio_per_n : bridge output per newton (V/V per N); a 100 g cell with 1 mV/V
        full scale gives about 1.0e-3 / (0.1 * 9.81) = 1.02e-3.
    zero_ratio : unloaded output (V/V), removed by tare().
    """

    def __init__(self, force_fn: Callable[[float], float] | None = None, *,
                 sensitivity_ratio_per_n: float = 1.02e-3, zero_ratio: float = 2.0e-5,
                 noise_ratio: float = 0.0, seed: int = 0, gain_n_per_ratio: float | None = None,
                 offset_ratio: float = 0.0) -> None:
        super().__init__(1.0 / sensitivity_ratio_per_n if gain_n_per_ratio is None
                         else gain_n_per_ratio, offset_ratio)
        self.force_fn = force_fn or (lambda t: 0.0)
        self.sensitivity = float(sensitivity_ratio_per_n)
        self.zero_ratio = float(zero_ratio)
        self.noise_ratio = float(noise_ratio)
        self._rng = np.random.default_rng(seed)
        self._t0 = time.monotonic()

    def _ratio(self) -> float:
        t = time.monotonic() - self._t0
        r = self.zero_ratio + self.sensitivity * float(self.force_fn(t))
        if self.noise_ratio > 0:
            r += float(self._rng.normal(0.0, self.noise_ratio))
        return r
