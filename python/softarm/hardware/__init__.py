"""Lab hardware layer: drivers for the real devices and protocol-faithful simulated twins.

Every device kind has one driver that speaks the device's wire protocol and one simulated device
that implements the same protocol over a pseudo-terminal or loopback socket, so a controller
cannot tell a real arm from its twin. The subpackages are the roles:

* ``wire``: codecs, bytes <-> messages (``cobs``, ``crc``, ``board_frames``, ``natnet_codec``);
* ``drivers``: one per device (``natnet_client``, ``pwm_board``, ``pressure``, ``camera``,
  ``loadcell``);
* ``sim``: simulated devices on ptys and loopback (``board_sim``, ``regulator``, ``motive_sim``,
  ``camera_sim``, ``loadcell_sim``) and the closed-loop twin;
* ``runtime``: the fixed-rate loop, safety monitors and safe state, MCAP log, scenarios.

``faults`` (the Fault classes) is shared by all. Modules are imported on demand; this package
itself imports nothing heavy.

Conventions: SI units inside the library (metres, seconds, pascals, newtons; duty cycles as
fractions in [0, 1]); drivers convert to the device's units at the edge. Quaternions are
(w, x, y, z).
"""

from __future__ import annotations

from .faults import (
    BoardDisconnected,
    BoardReset,
    CommandOutOfRange,
    Fault,
    MocapStale,
    ProtocolFault,
    SerialTimeout,
    Stopped,
    TrackingLost,
)

__all__ = ["BoardDisconnected", "BoardReset", "CommandOutOfRange", "Fault", "MocapStale",
           "ProtocolFault", "SerialTimeout", "Stopped", "TrackingLost"]
