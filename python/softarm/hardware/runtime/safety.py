"""Fault monitors and the rig's safe state.

The fixed-rate loop stops on a Fault and calls the safe state: every heater off and every
regulator vented to zero. Monitors turn measurements into Faults:

* TrackingMonitor: a rigid body whose tracking-valid bit is clear (or which is missing) for more
  than ``max_lost_frames`` consecutive frames, or no frame at all for ``max_silence_s``.
* the board driver raises SerialTimeout itself (PwmBoard.check_timeout / retries exhausted);
* range checks raise CommandOutOfRange (PwmBoard.duty_to_counts, PressureRegulators).
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from ..faults import SerialTimeout, TrackingLost
from ..wire.natnet_codec import MocapFrame


class TrackingMonitor:
    """Raise TrackingLost when a body stays untracked for more than ``max_lost_frames`` frames.

    Parameters
    ----------
    body_ids : rigid body ids that must stay tracked.
    max_lost_frames : consecutive frames a body may be invalid or missing (N in the issue).
    max_silence_s : longest gap between frames (s) before the stream itself counts as lost.
    """

    def __init__(self, body_ids: Iterable[int], max_lost_frames: int = 10,
                 max_silence_s: float = 0.1) -> None:
        self.body_ids = tuple(int(b) for b in body_ids)
        if max_lost_frames < 0:
            raise ValueError(f"max_lost_frames must be >= 0, got {max_lost_frames}")
        self.max_lost_frames = int(max_lost_frames)
        self.max_silence_s = float(max_silence_s)
        self.lost = dict.fromkeys(self.body_ids, 0)
        self.last_frame_time: float | None = None

    def update(self, frames: Iterable[MocapFrame], now_s: float | None = None) -> None:
        """Account for newly received ``frames`` (oldest first); raises TrackingLost."""
        now = time.monotonic() if now_s is None else now_s
        for f in frames:
            self.last_frame_time = now
            for bid in self.body_ids:
                rb = f.body(bid)
                if rb is None or not rb.tracking_valid:
                    self.lost[bid] += 1
                    if self.lost[bid] > self.max_lost_frames:
                        raise TrackingLost(f"rigid body {bid} untracked for {self.lost[bid]} "
                                           f"frames (limit {self.max_lost_frames}), last at "
                                           f"frame {f.frame_number}")
                else:
                    self.lost[bid] = 0
        if self.last_frame_time is not None and now - self.last_frame_time > self.max_silence_s:
            raise TrackingLost(f"no motion-capture frame for {now - self.last_frame_time:.3f} s "
                               f"(limit {self.max_silence_s} s)")


class SafeState:
    """The rig's safe state: all heaters off and all regulators vented, on every board.

    Calling it tries each board (ALL_OFF, retried by the driver). A board that does not answer
    is still safe within its firmware watchdog period; the failure is recorded in ``errors``
    and re-raised as SerialTimeout after the other boards were handled.
    """

    def __init__(self, boards: Iterable) -> None:
        self.boards = list(boards)
        self.errors: list[str] = []
        self.calls = 0

    def __call__(self) -> None:
        self.calls += 1
        failed = []
        for b in self.boards:
            try:
                b.all_off()
            except (SerialTimeout, OSError) as e:
                failed.append(f"{getattr(b, 'port', b)}: {e}")
        self.errors.extend(failed)
        if failed:
            raise SerialTimeout("safe state not confirmed by " + "; ".join(failed)
                                + " (the firmware watchdog switches those outputs off)")
