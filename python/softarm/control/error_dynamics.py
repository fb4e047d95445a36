"""The closed-loop error dynamics (3.18) as the time discretization sees them."""

from __future__ import annotations

import numpy as np


def bdf2_error_decay(e0: float, kv: float, kp: float, dt: float, n: int) -> np.ndarray:
    """Scalar e_tt + kv e_t + kp e = 0 (3.18) from rest at e0, discretized like the simulator.

    The first step is implicit Euler, then BDF2 (3.3), applied to e and e_t. kv [1/s] and
    kp [1/s^2] are one diagonal entry of K'_v, K'_p (3.19); dt [s]. Returns e at steps 1..n, (n,).
    """
    e, e1, et, et1, out = e0, e0, 0.0, 0.0, []
    for i in range(n):
        c0, c1, c2 = (1 / dt, -1 / dt, 0.0) if i == 0 else (1.5 / dt, -2 / dt, 0.5 / dt)
        he, het = c1 * e + c2 * e1, c1 * et + c2 * et1
        en = (-(c0 * he + het) - kv * he) / (c0**2 + kv * c0 + kp)
        e1, e, et1, et = e, en, et, c0 * en + he
        out.append(e)
    return np.array(out)
