"""Lab hardware layer: drivers for the real devices and protocol-faithful simulated twins.

Every device kind has one driver that speaks the device's wire protocol and one simulated device
that implements the same protocol over a pseudo-terminal or loopback socket, so a controller
cannot tell a real arm from its twin. Modules are imported on demand (``softarm.hardware.natnet``,
``softarm.hardware.pwm_board`` ...); this package itself imports nothing heavy.

Conventions: SI units inside the library (metres, seconds, pascals, newtons; duty cycles as
fractions in [0, 1]); drivers convert to the device's units at the edge. Quaternions are
(w, x, y, z).
"""

from __future__ import annotations

from .faults import CommandOutOfRange, Fault, SerialTimeout, TrackingLost

__all__ = ["CommandOutOfRange", "Fault", "SerialTimeout", "TrackingLost"]
