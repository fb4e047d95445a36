"""Progress bars of long runs (simulations, sweeps, reproductions), drawn by tqdm.

``enabled=None`` draws only when the stream is a terminal, so a log file or a CI run gets no
carriage-return noise; tqdm adds the rate and the ETA.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["Progress"]


class Progress:
    """Counts finished units (steps, tasks); optionally the failed ones.

    Parameters
    ----------
    total : int
        Units in the whole run.
    already_done : int
        Units finished before this run (a resumed sweep): counted, but not in the rate.
    enabled : bool or None
        True / False, or None: only when ``stream`` is a terminal.
    label : str
        Text before the bar.
    unit : str
        Name of one unit ("task", "step", "cycle").
    failed_label : str
        Name of the failed count ("failed", "deadline misses").
    """

    def __init__(self, total: int, already_done: int = 0, enabled: bool | None = None,
                 label: str = "", stream=None, unit: str = "task", failed_label: str = "failed"):
        self.stream = stream or sys.stderr
        self.failed, self.failed_label = 0, failed_label
        self._bar = tqdm(total=total, initial=already_done, desc=label or None, unit=unit,
                         file=self.stream, dynamic_ncols=True, mininterval=0.2,
                         disable=(not self.stream.isatty()) if enabled is None else not enabled)

    @property
    def done(self) -> int:
        return self._bar.n

    def update(self, ok: bool = True, n: int = 1) -> None:
        """``n`` more units finished; ``ok=False`` counts them as failed (shown beside the bar
        under ``failed_label``: failed tasks, missed deadlines)."""
        if not ok:
            self.failed += n
            self._bar.set_postfix({self.failed_label: self.failed}, refresh=False)
        self._bar.update(n)

    def close(self) -> None:
        self._bar.close()
