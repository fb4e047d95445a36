"""Faults that force the rig into its safe state (all heaters off, regulators vented to zero)."""

from __future__ import annotations


class Fault(RuntimeError):
    """A condition under which the fixed-rate loop must stop and put the rig in its safe state."""

    kind = "fault"


class TrackingLost(Fault):
    """Motion capture lost a rigid body (tracking-valid bit clear) for more than N frames."""

    kind = "tracking_lost"


class SerialTimeout(Fault):
    """The PWM / regulator board did not answer within the allowed time."""

    kind = "serial_timeout"


class CommandOutOfRange(Fault, ValueError):
    """A command (duty cycle, pressure set-point) is outside its allowed range."""

    kind = "command_out_of_range"


class BoardReset(Fault):
    """The board reset during a run (a READY with seq 0 arrived): its outputs are off, its
    sequence numbers and watchdog period are back to their defaults; the host keeps them off."""

    kind = "board_reset"


class BoardDisconnected(Fault):
    """The serial link to the board failed (cable pulled, port closed): reads or writes raise."""

    kind = "board_disconnected"


class ProtocolFault(Fault):
    """The board sent a frame of another protocol version (or refused ours) during a run."""

    kind = "protocol_version"


class MocapStale(Fault):
    """Motion capture stopped delivering new frames: none ever arrived, or Motive keeps re-sending
    the same frame number."""

    kind = "mocap_stale"


class Stopped(Fault):
    """The operator stopped the run (SIGINT / Ctrl-C or SIGTERM); the rig goes to its safe state."""

    kind = "stopped"

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.signum = int(signum)
