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
