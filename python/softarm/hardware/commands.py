"""``softarm sim-devices``, ``softarm record`` and ``softarm log`` (routed here by softarm/cli.py)."""

from __future__ import annotations

import json
import signal
import sys
import threading

from softarm.cli_args import parser, port, positive_float, positive_int


def sim_devices_main(argv: list[str]) -> int:
    """Start simulated devices and print their endpoints as one JSON line; run until
    SIGINT/SIGTERM or ``--duration`` seconds. Returns the exit code."""
    ap = parser("sim-devices", "Start the simulated lab devices on this host.")
    ap.add_argument("--no-board", action="store_true", help="no simulated PWM/regulator board")
    ap.add_argument("--n-pressure", type=positive_int, default=8, help="regulator channels")
    ap.add_argument("--watchdog-ms", type=positive_int, default=150, help="board watchdog [ms]")
    ap.add_argument("--no-mocap", action="store_true", help="no simulated Motive server")
    ap.add_argument("--mocap-rate", type=positive_float, default=240.0, help="frames per second")
    ap.add_argument("--natnet-version", default="4.1", choices=["3.0", "3.1", "4.0", "4.1"],
                    help="NatNet protocol version")
    ap.add_argument("--bodies", type=positive_int, default=2, help="rigid bodies (segment tips)")
    ap.add_argument("--interface", default="127.0.0.1", help="IP to serve on")
    ap.add_argument("--command-port", type=port, default=1510, help="NatNet command port "
                    "(0 = any free port)")
    ap.add_argument("--multicast", action="store_true", help="stream frames by multicast")
    ap.add_argument("--multicast-group", default="239.255.42.99", help="multicast address")
    ap.add_argument("--data-port", type=port, default=1511, help="NatNet data port")
    ap.add_argument("--replay", default=None, metavar="LOG.mcap",
                    help="stream the motion-capture frames of a recorded log instead of the "
                         "simulated arm (at --mocap-rate)")
    ap.add_argument("--camera", action="store_true", help="also serve a simulated MJPEG camera")
    ap.add_argument("--duration", type=positive_float, default=None,
                    help="stop after this many seconds (default: run until stopped)")
    args = ap.parse_args(argv)

    from contextlib import ExitStack

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    info: dict = {}
    with ExitStack() as stack:
        if not args.no_board:
            from .sim.board_sim import SimBoard

            b = stack.enter_context(SimBoard(n_pressure=args.n_pressure,
                                             watchdog_ms=args.watchdog_ms))
            info["board_port"] = b.port
        if not args.no_mocap:
            from .sim.motive_sim import MotiveSimServer, default_descriptions, pcc_arm_source

            major, minor = (int(x) for x in args.natnet_version.split(".")[:2])
            source = pcc_arm_source(n_segments=args.bodies)
            n_bodies = args.bodies
            if args.replay:
                from .runtime.log import message_to_frame, read_log

                source = [message_to_frame(m.data)
                          for m in read_log(args.replay).topic("/mocap/frame")]
                if not source:
                    print(f"softarm sim-devices: no /mocap/frame messages in {args.replay}",
                          file=sys.stderr)
                    return 2
                n_bodies = len(source[0].rigid_bodies)
            try:
                srv = MotiveSimServer(source, models=default_descriptions(n_bodies),
                                      rate_hz=args.mocap_rate, version=(major, minor),
                                      interface=args.interface, command_port=args.command_port,
                                      multicast=args.multicast,
                                      multicast_group=args.multicast_group,
                                      data_port=args.data_port)
                stack.enter_context(srv)
            except OSError as e:
                print(f"softarm sim-devices: cannot serve NatNet on {args.interface}:"
                      f"{args.command_port}: {e} (use --command-port 0 for any free port)",
                      file=sys.stderr)
                return 2
            info.update(natnet_server=args.interface, natnet_command_port=srv.command_port,
                        natnet_version=f"{major}.{minor}", multicast=args.multicast)
        if args.camera:
            from .drivers.camera import Calibration
            from .sim.camera_sim import SimCamera, render_marker

            cal = Calibration(1e-4, 1e-4, (320.0, 240.0))
            cam = stack.enter_context(SimCamera(
                lambda k, t: render_marker((0.005 * (k % 100) / 100, 0.0), cal), fps=30.0))
            info["camera_url"] = cam.url
        print(json.dumps(info), flush=True)
        stop.wait(args.duration)
    return 0


def _progress_line(rec: dict) -> None:
    """One terminal line of loop progress (stderr, so stdout stays machine-readable)."""
    fault = rec.get("fault") or "none"
    print(f"softarm: t {rec['t_s']:7.2f} s  {rec['cycles']:7d} cycles  {rec['rate_hz']:7.1f} Hz  "
          f"{rec['missed_deadlines']} missed deadlines  {rec['skipped_slots']} skipped  "
          f"fault: {fault}", file=sys.stderr, flush=True)


def record_main(argv: list[str]) -> int:
    """Record an experiment from a scenario file; prints the loop summary as JSON.

    Exit codes: 0 finished (or dry run passed), 3 stopped by a fault (rig put in its safe
    state, reason in the log), 2 set-up or pre-flight error (nothing switched on), 128 + signal
    number when SIGINT / SIGTERM stopped it (rig put in its safe state, reason in the log).
    """
    ap = parser("record", "Run a scenario and log it to MCAP.")
    ap.add_argument("scenario", help="scenario file (.toml or .json)")
    ap.add_argument("--out", default=None, help="MCAP file (default: the scenario's log)")
    ap.add_argument("--duration", type=positive_float, default=None, help="override duration_s")
    ap.add_argument("--board", default=None,
                    help="serial port of the board, overrides [devices] board")
    ap.add_argument("--mocap", default=None,
                    help="Motive host[:command_port], overrides [devices] mocap")
    ap.add_argument("--dry-run", action="store_true",
                    help="connect, run the pre-flight checks, switch nothing on, print them")
    ap.add_argument("--flush-interval", type=positive_float, default=0.5,
                    help="close an MCAP chunk at least this often (s)")
    ap.add_argument("--progress", action="store_true",
                    help="print {\"flushed_messages\": N} after each chunk reaches the disk")
    ap.add_argument("--quiet", action="store_true",
                    help="no progress lines on the terminal (stderr)")
    ap.add_argument("--convert", choices=["parquet", "hdf5"], default=None,
                    help="also convert the log after the run")
    args = ap.parse_args(argv)

    from .drivers.pwm_board import BoardNotFoundError, BoardNotReadyError
    from .faults import Fault, Stopped
    from .runtime.scenario import load_scenario, run_scenario
    from .wire.board_frames import ProtocolError
    from .wire.natnet_codec import NatNetError

    def flushed(n: int) -> None:
        print(json.dumps({"flushed_messages": n}), flush=True)

    try:
        scn = load_scenario(args.scenario)
        if args.board is not None:
            scn.board = args.board
        if args.mocap is not None:
            scn.mocap = args.mocap
        res = run_scenario(scn, out=args.out, duration_s=args.duration,
                           on_flush=flushed if args.progress else None,
                           flush_interval_s=args.flush_interval, dry_run=args.dry_run,
                           progress=None if args.quiet else _progress_line)
    except Stopped as e:  # during set-up: nothing was switched on yet
        print(f"softarm record: {e} during set-up; no output was switched on", file=sys.stderr)
        return 128 + e.signum
    except Fault as e:
        print(f"softarm record: {e.kind} during set-up: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, BoardNotFoundError, BoardNotReadyError, ProtocolError,
            NatNetError, ValueError, RuntimeError) as e:
        print(f"softarm record: {e}", file=sys.stderr)
        return 2
    if res.dry_run:
        print(json.dumps(res.preflight), flush=True)
        return 0
    out = dict(res.summary, log=res.log_path, messages=res.messages,
               fault_message=res.fault_message, safe_state_ok=res.safe_state_ok)
    if args.convert:
        from .runtime.log import convert

        target = res.log_path.rsplit(".", 1)[0] + (".h5" if args.convert == "hdf5" else "")
        out["converted"] = [str(p) for p in convert(res.log_path, target, args.convert)]
    print(json.dumps(out), flush=True)
    if res.fault:
        print(f"softarm record: {res.fault}: {res.fault_message} (outputs switched off, "
              f"safe state confirmed: {res.safe_state_ok})", file=sys.stderr)
    if res.stop_signal is not None:
        return 128 + res.stop_signal
    return 3 if res.fault else 0


def log_main(argv: list[str]) -> int:
    """``softarm log recover IN.mcap OUT.mcap``: rewrite a log cut short (killed writer) as a
    complete MCAP file that standard readers open. Prints a JSON record."""
    ap = parser("log", "Experiment log tools.")
    sub = ap.add_subparsers(dest="action", required=True)
    rec = sub.add_parser("recover", help="make a killed log readable by standard MCAP readers")
    rec.add_argument("log", help="the MCAP log (possibly cut short)")
    rec.add_argument("out", help="the recovered, complete MCAP file")
    args = ap.parse_args(argv)
    from .runtime.log import recover

    try:
        info = recover(args.log, args.out)
    except (FileNotFoundError, ValueError) as e:
        print(f"softarm log recover: {e}", file=sys.stderr)
        return 2
    print(json.dumps(info), flush=True)
    return 0
