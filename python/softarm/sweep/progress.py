"""A one-line progress bar with ETA on stderr, drawn only when stderr is a terminal."""

from __future__ import annotations

import sys
import time


def _hms(seconds: float) -> str:
    seconds = int(round(max(seconds, 0.0)))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Counts finished tasks; ``enabled=None`` means: only if stderr is a TTY.

    The ETA extrapolates the rate of tasks finished in this run (resumed tasks excluded).
    """

    def __init__(self, total: int, already_done: int = 0, enabled: bool | None = None,
                 label: str = "sweep", stream=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.start_done, self.done, self.failed = total, already_done, already_done, 0
        self.label = label
        self.t0 = time.monotonic()
        self._last = 0.0

    def update(self, ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        now = time.monotonic()
        if self.enabled and (now - self._last > 0.2 or self.done == self.total):
            self._last = now
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()

    def line(self) -> str:
        elapsed = time.monotonic() - self.t0
        new = self.done - self.start_done
        left = self.total - self.done
        eta = "?" if new == 0 else _hms(elapsed / new * left)
        frac = self.done / self.total if self.total else 1.0
        bar = ("#" * int(24 * frac)).ljust(24, ".")
        return (f"[{self.label}] {bar} {self.done}/{self.total} ({self.failed} failed) "
                f"{100 * frac:3.0f}% elapsed {_hms(elapsed)} ETA {eta}")

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
