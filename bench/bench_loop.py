"""Benchmark: the fixed-rate loop at 500 Hz and 1 kHz against the simulated devices.

The simulated board (pseudo-terminal) and Motive server (loopback UDP, 240 Hz) run in a separate
process started with ``softarm sim-devices``, pinned away from the loop's CPU. Each cycle does
what an experiment does: read motion capture (non-blocking), collect board replies, check the
faults (lost tracking, serial timeout), compute commands, range-check them and write the board.
Optionally (--log) every command and measurement is also logged to MCAP.

Prints a JSON list of flat records: p50/p99/max wake-up jitter (us) relative to the absolute
deadline, p99/max work time (us), missed deadlines and skipped slots. Target at 1 kHz: p99 jitter
under 50 us and no missed deadline.

    python bench/bench_loop.py                 # 30 s per rate, SCHED_FIFO if allowed
    python bench/bench_loop.py --duration 3    # quick run
    (from a source checkout: PYTHONPATH=python python bench/bench_loop.py)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import softarm
from softarm.hardware.drivers.natnet_client import NatNetClient
from softarm.hardware.drivers.pwm_board import PwmBoard
from softarm.hardware.faults import CommandOutOfRange
from softarm.hardware.runtime.loop import FixedRateLoop
from softarm.hardware.runtime.safety import SafeState, TrackingMonitor

# the simulated devices must import the same softarm as this process
PKG_ROOT = str(Path(softarm.__file__).resolve().parents[1])


def start_sim_devices(avoid_cpu: int | None) -> tuple[subprocess.Popen, dict]:
    """Start `softarm sim-devices` in its own process; returns (process, endpoints)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [PKG_ROOT, *filter(None, [os.environ.get("PYTHONPATH")])]))
    p = subprocess.Popen([sys.executable, "-m", "softarm.cli", "sim-devices", "--command-port",
                          "0", "--watchdog-ms", "500"], stdout=subprocess.PIPE, env=env)
    r, _, _ = select.select([p.stdout], [], [], 30.0)
    if not r:
        p.kill()
        raise RuntimeError("softarm sim-devices did not start")
    info = json.loads(p.stdout.readline())
    cpus = os.sched_getaffinity(0)
    for tid in os.listdir(f"/proc/{p.pid}/task"):
        # The twin stands in for hardware that always answers (a UART interrupt, Motive's
        # own machine): keep it off the loop's CPU and, if allowed, above ordinary processes.
        if avoid_cpu is not None and len(cpus) > 1:
            os.sched_setaffinity(int(tid), cpus - {avoid_cpu})
        try:
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(70))
        except PermissionError:
            pass
    return p, info


def run_rate(rate_hz: float, duration_s: float, info: dict, *, realtime: bool, cpu: int | None,
             spin_s: float, log_path: str | None) -> dict:
    """One benchmark run; returns a flat record."""
    board = PwmBoard(info["board_port"], reply_timeout_s=0.1).open()
    client = NatNetClient(command_port=info["natnet_command_port"], background=False)
    client.connect()
    monitor = TrackingMonitor([1, 2], max_lost_frames=10, max_silence_s=0.2)
    logger = None
    if log_path:
        from softarm.hardware.runtime.log import McapLogger, frame_to_message

        logger = McapLogger(log_path, flush_interval_s=0.5)
    counters = {"frames": 0, "replies": 0, "tx_skipped": 0}
    duty = np.zeros(16)
    pressure = np.zeros(8, dtype=np.int64)

    def step(k: int, t: float) -> None:
        client.poll()
        frames = client.drain()
        counters["frames"] += len(frames)
        monitor.update(frames)
        replies = board.poll()
        counters["replies"] += len(replies)
        board.check_timeout()
        duty[:4] = 0.4 + 0.2 * math.sin(2 * math.pi * 0.5 * t)
        pressure[:4] = 1000 + int(500 * math.sin(2 * math.pi * 0.25 * t))
        if duty.max() > 0.9:
            raise CommandOutOfRange("duty above the rig limit")
        seq = board.send_outputs(duty, pressure)
        if seq is None:
            counters["tx_skipped"] += 1
        if logger is not None:
            for f in frames:
                logger.log("/mocap/frame", frame_to_message(f))
            for st in replies:
                logger.log("/board/status", {"ack_seq": st.ack_seq, "adc": st.pressure_adc})
            logger.log("/board/command", {"t_s": t, "seq": seq, "pwm_duty": duty,
                                          "pressure_counts": pressure})

    loop = FixedRateLoop(rate_hz, spin_s=spin_s, realtime_priority=80 if realtime else None,
                         cpu=cpu, lock_memory=realtime)
    try:
        time.sleep(0.2)
        client.poll()
        client.drain()
        stats = loop.run(step, duration_s=duration_s, safe_state=SafeState([board]))
    finally:
        client.close()
        board.close()
        if logger is not None:
            logger.close()
    rec = {"bench": "fixed_rate_loop", "mode": "sleep_then_spin", "duration_s": duration_s,
           "logging": bool(log_path)}
    rec.update(stats.summary())
    rec.update(mocap_frames=counters["frames"], board_replies=counters["replies"],
               board_rejected=board.stats.rejected,
               board_stale_replies=board.stats.stale_replies,
               board_tx_skipped=counters["tx_skipped"])
    if rate_hz == 1000:
        rec["target_p99_jitter_us"] = 50.0
        rec["meets_target"] = bool(rec["p99_jitter_us"] < 50.0 and rec["missed_deadlines"] == 0
                                   and rec["fault"] is None)
    return rec


def plain_sleep_baseline(rate_hz: float, duration_s: float) -> dict:
    """The naive loop for comparison: time.sleep(period) after each cycle, normal priority."""
    period = 1.0 / rate_hz
    n = int(duration_s * rate_hz)
    lat = np.zeros(n)
    t0 = time.perf_counter()
    for k in range(n):
        lat[k] = time.perf_counter() - (t0 + k * period)
        time.sleep(period)
    lat_us = np.diff(lat) * 1e6  # each cycle's slip relative to the previous one
    return {"bench": "fixed_rate_loop", "mode": "plain_sleep", "duration_s": duration_s,
            "rate_hz": rate_hz, "cycles": n,
            "p50_jitter_us": float(np.percentile(lat_us, 50)),
            "p99_jitter_us": float(np.percentile(lat_us, 99)),
            "max_jitter_us": float(lat_us.max()),
            "drift_after_run_ms": float(lat[-1] * 1e3)}


def clock_gap_probe(cpu: int, realtime: bool, spin_s: float = 0.5, repeats: int = 3) -> dict:
    """How often this machine takes the CPU away from a thread that does nothing but read the
    clock (SCHED_FIFO, pinned). Runs of ``spin_s`` with pauses between them stay far below the
    kernel's real-time throttling budget (950 ms per s), so what it sees is the hypervisor or
    interrupts, the floor under any loop's jitter."""
    saved = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
    gaps = []
    total = 0.0
    try:
        os.sched_setaffinity(0, {cpu})
        if realtime:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
        clock = time.perf_counter_ns
        for _ in range(repeats):
            end = clock() + int(spin_s * 1e9)
            last = clock()
            while last < end:
                now = clock()
                if now - last > 20_000:
                    gaps.append(now - last)
                last = now
            total += spin_s
            time.sleep(0.5)
    finally:
        os.sched_setscheduler(0, saved[0], saved[1])
        os.sched_setaffinity(0, saved[2])
    g = np.asarray(gaps, dtype=float) / 1e3
    return {"bench": "clock_gap_probe", "mode": "spin_read_clock", "duration_s": total,
            "cpu": cpu, "realtime": realtime,
            "gaps_over_20us_per_s": len(g) / total,
            "gaps_over_50us_per_s": float((g > 50).sum() / total),
            "stolen_time_percent": float(g.sum() / 1e4 / total) if g.size else 0.0,
            "max_gap_us": float(g.max()) if g.size else 0.0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=30.0, help="seconds per rate (default 30)")
    ap.add_argument("--rates", type=float, nargs="*", default=[500.0, 1000.0])
    ap.add_argument("--no-realtime", action="store_true", help="do not use SCHED_FIFO")
    ap.add_argument("--cpu", type=int, default=None, help="CPU for the loop (default: last)")
    ap.add_argument("--spin-us", type=float, default=300.0, help="spin before each deadline")
    ap.add_argument("--log", action="store_true", help="also log every cycle to MCAP")
    ap.add_argument("--baseline", action="store_true", help="add a plain-sleep loop at 1 kHz")
    ap.add_argument("--probe", action="store_true",
                    help="add a clock-gap probe of the machine (3 x 0.5 s of spinning)")
    args = ap.parse_args(argv)
    cpu = args.cpu if args.cpu is not None else max(os.sched_getaffinity(0))
    realtime = not args.no_realtime
    if realtime:
        try:
            os.sched_setscheduler(0, os.sched_getscheduler(0), os.sched_getparam(0))
            probe = os.sched_getparam(0)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
            os.sched_setscheduler(0, os.SCHED_OTHER, probe)
        except PermissionError:
            print("bench_loop: SCHED_FIFO not permitted; running without real-time priority",
                  file=sys.stderr)
            realtime = False
    records = []
    if args.probe:
        records.append(clock_gap_probe(cpu, realtime))
    if not args.rates and not args.baseline:
        print(json.dumps(records, indent=1))
        return 0
    proc, info = start_sim_devices(cpu)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for rate in args.rates:
                log_path = str(Path(tmp) / f"bench_{int(rate)}.mcap") if args.log else None
                records.append(run_rate(rate, args.duration, info, realtime=realtime, cpu=cpu,
                                        spin_s=args.spin_us * 1e-6, log_path=log_path))
        if args.baseline:
            records.append(plain_sleep_baseline(1000.0, args.duration))
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        proc.stdout.close()
    print(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
