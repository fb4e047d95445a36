"""Fixed-rate loop: read / update / write at a set rate against absolute deadlines.

Each cycle k has the deadline ``t0 + k * period`` on time.perf_counter_ns(). The loop sleeps until
``spin_s`` before the deadline, then spins on the clock, so wake-up jitter is the spin's
resolution rather than the kernel's timer slack. Deadlines are absolute: a late cycle does not
shift later ones. A cycle whose work is still running when its slot ends (deadline + period) has
missed its deadline; the loop counts it, and skips (and counts) the slots that began while it
was busy, staying on the grid.

Optional real-time set-up (Linux): SCHED_FIFO priority (needs root or CAP_SYS_NICE), pinning
to one CPU, locking memory (mlockall), and the garbage collector disabled while running, so a
collection never lands inside a cycle.

A step that raises a Fault (TrackingLost, SerialTimeout, CommandOutOfRange) stops the loop and the
``safe_state`` callback runs (all heaters off, regulators vented); any other exception also runs
``safe_state`` before propagating. Timings are in the returned LoopStats (ns arrays, shape (n,)).
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..faults import Fault

Step = Callable[[int, float], None]


@dataclass
class LoopStats:
    """What happened in a run.

    lateness_ns : (cycles,) wake-up time minus deadline, ns (the jitter).
    work_ns : (cycles,) duration of each step, ns.
    missed_deadlines : cycles whose work was still running when their slot ended (deadline +
        period), i.e. whose output came late.
    skipped_slots : slots not run at all because an overrunning cycle was still busy.
    fault : Fault.kind of the fault that stopped the loop, or None.
    """

    rate_hz: float
    cycles: int = 0
    missed_deadlines: int = 0
    skipped_slots: int = 0
    lateness_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    work_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    fault: str | None = None
    fault_message: str = ""
    fault_exception: BaseException | None = field(default=None, repr=False)
    safe_state_ok: bool | None = None
    realtime: bool = False
    cpu: int | None = None
    spin_us: float = 0.0

    def summary(self) -> dict:
        """Flat record: p50/p99/max jitter and work time in us, missed deadlines, fault."""
        lat = self.lateness_ns[: self.cycles] / 1e3
        work = self.work_ns[: self.cycles] / 1e3
        def q(a, p):
            return float(np.percentile(a, p)) if a.size else float("nan")
        return {
            "rate_hz": self.rate_hz, "cycles": self.cycles,
            "p50_jitter_us": q(lat, 50), "p99_jitter_us": q(lat, 99),
            "max_jitter_us": float(lat.max()) if lat.size else float("nan"),
            "p99_work_us": q(work, 99),
            "max_work_us": float(work.max()) if work.size else float("nan"),
            "missed_deadlines": self.missed_deadlines, "skipped_slots": self.skipped_slots,
            "realtime": self.realtime,
            "cpu": self.cpu, "spin_us": self.spin_us, "fault": self.fault,
        }


def _mlockall() -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.mlockall(1 | 2) == 0  # MCL_CURRENT | MCL_FUTURE
    except (OSError, AttributeError):
        return False


def _munlockall() -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).munlockall()


class FixedRateLoop:
    """Run a step function at ``rate_hz`` with absolute deadlines.

    Parameters
    ----------
    rate_hz : cycle rate (Hz).
    spin_s : how long before each deadline to stop sleeping and spin (s). With SCHED_FIFO the
        kernel wakes the thread within a few tens of us, so 0.2-0.3 ms is enough and costs about
        a quarter of a core at 1 kHz; without real-time priority use about 1 ms.
    realtime_priority : SCHED_FIFO priority 1..99, or None for the normal scheduler. If the
        process may not raise its priority, ``strict_realtime`` decides between an error and
        running without (LoopStats.realtime says which happened).
    cpu : pin the loop thread to this CPU, or None.
    lock_memory : mlockall() so no page fault happens inside a cycle.
    disable_gc : disable the garbage collector while running (collected after the run).
    """

    def __init__(self, rate_hz: float, *, spin_s: float | None = None,
                 realtime_priority: int | None = None, cpu: int | None = None,
                 lock_memory: bool = False, disable_gc: bool = True,
                 strict_realtime: bool = False) -> None:
        if not 0 < rate_hz <= 20_000:
            raise ValueError(f"rate_hz must be in (0, 20000] Hz, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.period_ns = round(1e9 / self.rate_hz)
        default_spin = 0.0003 if realtime_priority else 0.001
        self.spin_ns = round((default_spin if spin_s is None else spin_s) * 1e9)
        if realtime_priority is not None and not 1 <= realtime_priority <= 99:
            raise ValueError(f"realtime_priority must be in [1, 99], got {realtime_priority}")
        self.realtime_priority = realtime_priority
        self.cpu = cpu
        self.lock_memory = lock_memory
        self.disable_gc = disable_gc
        self.strict_realtime = strict_realtime

    def _enter_realtime(self, stats: LoopStats) -> tuple:
        saved = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
        if self.cpu is not None:
            os.sched_setaffinity(0, {self.cpu})
            stats.cpu = self.cpu
        if self.realtime_priority is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.realtime_priority))
                stats.realtime = True
            except PermissionError:
                if self.strict_realtime:
                    raise PermissionError("SCHED_FIFO needs root or CAP_SYS_NICE; run without "
                                          "realtime_priority or grant the capability") from None
        if self.lock_memory:
            _mlockall()
        return saved

    def _leave_realtime(self, saved: tuple) -> None:
        policy, param, affinity = saved
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, policy, param)
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, affinity)
        if self.lock_memory:
            _munlockall()

    def run(self, step: Step, *, duration_s: float | None = None, max_cycles: int | None = None,
            safe_state: Callable[[], None] | None = None,
            progress: Callable[[dict], None] | None = None,
            progress_interval_s: float = 1.0) -> LoopStats:
        """Run ``step(k, t_s)`` each cycle (k = cycle index, t_s = scheduled time since start).

        Stops after ``duration_s`` seconds or ``max_cycles`` cycles (one is required), or at the
        first Fault, after which ``safe_state()`` runs and the fault is reported in the stats.
        ``progress(record)`` is called about every ``progress_interval_s`` between cycles (after
        the cycle's work was timed) with cycles, t_s, rate_hz (measured over the interval),
        missed_deadlines and skipped_slots; and once more at the end with ``fault``.
        """
        if duration_s is None and max_cycles is None:
            raise ValueError("give duration_s or max_cycles: a loop must be bounded")
        n = int(max_cycles if max_cycles is not None else round(duration_s * self.rate_hz))
        stats = LoopStats(self.rate_hz, lateness_ns=np.zeros(n, np.int64),
                          work_ns=np.zeros(n, np.int64), spin_us=self.spin_ns / 1e3)
        lat, work = stats.lateness_ns, stats.work_ns
        period, spin = self.period_ns, self.spin_ns
        clock, sleep = time.perf_counter_ns, time.sleep
        saved = self._enter_realtime(stats)
        gc_was_enabled = gc.isenabled()
        if self.disable_gc:
            gc.collect()
            gc.disable()
        k = 0
        missed = 0
        skipped = 0
        every = max(1, round(progress_interval_s * self.rate_hz)) if progress else 0
        mark_k, mark_t = 0, clock()

        def report(fault=None):
            nonlocal mark_k, mark_t
            now = clock()
            rate = (k - mark_k) / ((now - mark_t) * 1e-9) if now > mark_t else float("nan")
            progress({"cycles": k, "t_s": k / self.rate_hz, "rate_hz": rate,
                      "missed_deadlines": missed, "skipped_slots": skipped, "fault": fault})
            mark_k, mark_t = k, now

        try:
            t0 = clock() + period
            deadline = t0
            mark_t = t0
            while k < n:
                remaining = deadline - clock()
                if remaining > spin:
                    sleep((remaining - spin) * 1e-9)
                while clock() < deadline:
                    pass
                start = clock()
                lat[k] = start - deadline
                step(k, (deadline - t0) * 1e-9)
                end = clock()
                work[k] = end - start
                k += 1
                deadline += period
                if every and k % every == 0:
                    report()
                if end > deadline:
                    # This cycle's work ran past the end of its slot: a missed deadline. The
                    # slots that began during the work are skipped, keeping the grid.
                    missed += 1
                    if k < n:
                        skipped_n = (end - deadline) // period + 1
                        skipped += skipped_n
                        deadline += skipped_n * period
        except Fault as f:
            # the safe state first, then bookkeeping
            stats.safe_state_ok = _run_safe_state(safe_state)
            stats.fault = f.kind
            stats.fault_message = str(f)
            stats.fault_exception = f
        except BaseException:
            _run_safe_state(safe_state)
            raise
        finally:
            stats.cycles = k
            stats.missed_deadlines = missed
            stats.skipped_slots = skipped
            if self.disable_gc and gc_was_enabled:
                gc.enable()
            self._leave_realtime(saved)
        if progress:
            report(stats.fault)
        return stats


def _run_safe_state(safe_state: Callable[[], None] | None) -> bool | None:
    """Run the safe-state callback; never lets its own failure hide the original fault."""
    if safe_state is None:
        return None
    try:
        safe_state()
    except Exception:  # noqa: BLE001 - the caller reports safe_state_ok=False
        return False
    return True
