"""Fault monitors and the rig's safe state.

The fixed-rate loop stops on a Fault and calls the safe state: every heater off and every
regulator vented to zero. Monitors turn measurements into Faults:

* TrackingMonitor: a rigid body whose tracking-valid bit is clear (or which is missing) for more
  than ``max_lost_frames`` consecutive frames (TrackingLost); no new frame for ``max_silence_s``,
  counted from the start of the run, so a stream that never starts is a fault too, and frames
  whose frame number does not advance (Motive re-sending a frozen frame) are not new (MocapStale).
* the board driver raises SerialTimeout itself (PwmBoard.check_timeout / retries exhausted);
* range checks raise CommandOutOfRange (PwmBoard.duty_to_counts, PressureRegulators).
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from ..faults import Fault, MocapStale, SerialTimeout, TrackingLost
from ..wire.natnet_codec import MocapFrame


class TrackingMonitor:
    """Raise TrackingLost when a body stays untracked for more than ``max_lost_frames`` frames.

    Parameters
    ----------
    body_ids : rigid body ids that must stay tracked.
    max_lost_frames : consecutive frames a body may be invalid or missing (N in the issue).
    max_silence_s : longest time (s) without a new frame (one whose frame number advanced)
        before the stream itself counts as lost; the clock starts at the first update().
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
        self.last_frame_number: int | None = None
        self.started: float | None = None
        self.repeated_frames = 0   # frames whose number did not advance (ignored)
        self._repeats_since_new = 0

    def update(self, frames: Iterable[MocapFrame], now_s: float | None = None) -> None:
        """Account for newly received ``frames`` (oldest first); raises TrackingLost."""
        now = time.monotonic() if now_s is None else now_s
        if self.started is None:
            self.started = now
        for f in frames:
            if self.last_frame_number is not None and f.frame_number <= self.last_frame_number:
                # re-sent or reordered: no news about the arm, and it must not feed the silence
                # check (a frozen Motive keeps sending its last frame)
                self.repeated_frames += 1
                self._repeats_since_new += 1
                continue
            self._repeats_since_new = 0
            self.last_frame_number = f.frame_number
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
        if self.last_frame_time is None:
            if now - self.started > self.max_silence_s:
                raise MocapStale(f"no motion-capture frame arrived in the first "
                                 f"{now - self.started:.3f} s of the run (limit "
                                 f"{self.max_silence_s} s; is Motive streaming these bodies?)")
        elif now - self.last_frame_time > self.max_silence_s:
            if self._repeats_since_new:
                raise MocapStale(f"motion-capture frame number frozen at "
                                 f"{self.last_frame_number} for {now - self.last_frame_time:.3f} s "
                                 f"({self._repeats_since_new} re-sent frames; limit "
                                 f"{self.max_silence_s} s)")
            raise TrackingLost(f"no new motion-capture frame for {now - self.last_frame_time:.3f}"
                               f" s (limit {self.max_silence_s} s)")


class SafeState:
    """The rig's safe state: all heaters off and all regulators vented, on every board.

    Calling it tries each board (ALL_OFF, retried by the driver). A board that does not answer
    (or whose link failed) is still safe within its firmware watchdog period; the failure is
    recorded in ``errors`` and re-raised as SerialTimeout after the other boards were handled.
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
            except (Fault, OSError) as e:
                failed.append(f"{getattr(b, 'port', b)}: {e}")
        self.errors.extend(failed)
        if failed:
            raise SerialTimeout("safe state not confirmed by " + "; ".join(failed)
                                + " (the firmware watchdog switches those outputs off)")
