"""SIGINT (Ctrl-C) and SIGTERM stop a run the way a fault does: outputs off at once, reason logged.

Python's default turns Ctrl-C into KeyboardInterrupt (a traceback) and SIGTERM into an immediate
exit that neither switches the rig off nor finishes the log. Inside :func:`stop_on_signals` both
raise :class:`~softarm.hardware.faults.Stopped` in the main thread instead, so the fixed-rate
loop treats them as a fault: safe state, event in the log, summary. Only the first signal raises;
a second one during the safe state is recorded but does not interrupt switching off.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from ..faults import Stopped

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stop_on_signals(signals=STOP_SIGNALS):
    """Raise Stopped on the first of ``signals`` while the block runs (main thread only; in
    another thread the block runs unchanged). Yields a list that collects the signal numbers."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, frame):
        received.append(signum)
        if len(received) == 1:
            raise Stopped(f"stopped by {signal.Signals(signum).name}", signum)

    old = {s: signal.signal(s, handler) for s in signals}
    try:
        yield received
    finally:
        for s, h in old.items():
            signal.signal(s, h)
