"""Camera tracker, load cell, and `softarm sim-devices` driven through the real drivers."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from softarm.hardware.drivers.camera import (
    Calibration,
    CameraTracker,
    MarkerTracker,
    calibrate_checkerboard,
)
from softarm.hardware.drivers.loadcell import G, PhidgetLoadCell
from softarm.hardware.drivers.natnet_client import NatNetClient
from softarm.hardware.drivers.pwm_board import PwmBoard
from softarm.hardware.sim.camera_sim import SimCamera, render_checkerboard, render_marker
from softarm.hardware.sim.loadcell_sim import SimLoadCell

REPO = Path(__file__).resolve().parents[2]


# ---- camera ---------------------------------------------------------------------------------------

def test_checkerboard_calibration_gives_mm_per_pixel():
    img = render_checkerboard(squares=(8, 6), square_px=40.0)
    cal = calibrate_checkerboard(img, inner_corners=(7, 5), square_m=0.002)
    assert cal.mm_per_px[0] == pytest.approx(2.0 / 40.0, rel=0.005)
    assert cal.mm_per_px[1] == pytest.approx(2.0 / 40.0, rel=0.005)
    with pytest.raises(ValueError, match="not found"):
        calibrate_checkerboard(np.full((200, 200, 3), 255, np.uint8))


def test_anisotropic_checkerboard_scales_differ():
    import cv2

    img = render_checkerboard(squares=(8, 6), square_px=30.0, size_px=(400, 300),
                              origin_px=(50, 50))
    img = cv2.resize(img, (800, 450), interpolation=cv2.INTER_NEAREST)  # x*2, y*1.5
    cal = calibrate_checkerboard(img, (7, 5))
    assert cal.m_per_px_x == pytest.approx(0.002 / 60.0, rel=0.01)
    assert cal.m_per_px_y == pytest.approx(0.002 / 45.0, rel=0.01)


def test_marker_centroid_subpixel():
    cal = Calibration(1e-4, 1e-4, (320.0, 240.0))
    tr = MarkerTracker()
    for xy in [(0.0, 0.0), (0.00123, -0.0041), (-0.0157, 0.0099)]:
        px = tr.locate(render_marker(xy, cal, noise=3.0))
        got = cal.to_metres(px)
        # within 0.05 px (5 um at 0.1 mm/px): anti-aliased edges keep the centroid sub-pixel
        assert abs(got[0] - xy[0]) < 0.05 * 1e-4 and abs(got[1] - xy[1]) < 0.05 * 1e-4
    assert tr.locate(np.full((100, 100, 3), 255, np.uint8)) is None


def test_simulated_camera_over_http_through_opencv():
    cal = Calibration(1e-4, 1e-4, (320.0, 240.0))

    def xy(k):
        return (0.01 * np.cos(0.2 * k), 0.008 * np.sin(0.2 * k))

    with SimCamera(lambda k, t: render_marker(xy(k), cal), fps=60.0, max_frames=200) as cam, \
            CameraTracker(cam.url, cal) as tracker:
        got = [tracker.read() for _ in range(20)]
    assert tracker.frames == 20 and tracker.misses == 0
    # OpenCV's reader may skip frames; match each measurement to the nearest rendered frame
    truth = np.array([xy(k) for k in range(200)])
    for g in got:
        err = np.min(np.linalg.norm(truth - np.array(g), axis=1))
        assert err < 2e-5  # 0.02 mm = 0.2 px, JPEG artefacts included
    assert cam.frames_served >= 20


def test_camera_open_failure_is_clear():
    with pytest.raises(OSError, match="cannot open camera"):
        CameraTracker("http://127.0.0.1:9/none.mjpg", Calibration(1, 1)).open()


# ---- load cell -------------------------------------------------------------------------------------

def test_sim_load_cell_tare_calibrate_read():
    force = {"n": 0.0}
    cell = SimLoadCell(lambda t: force["n"], noise_ratio=1e-7, gain_n_per_ratio=1.0)
    cell.tare(200)
    force["n"] = 0.05 * G                  # a 50 g calibration mass
    gain = cell.calibrate(0.05, 200)
    assert gain == pytest.approx(1 / 1.02e-3, rel=0.01)
    force["n"] = 0.3
    assert cell.read_force_n() == pytest.approx(0.3, abs=0.003)


def test_phidget_missing_library_is_clear():
    try:
        import Phidget22  # noqa: F401
    except (ImportError, OSError):
        with pytest.raises(ImportError, match="Phidget22.*libphidget22"):
            PhidgetLoadCell().open()
    else:
        pytest.skip("Phidget22 is installed; the missing-library path cannot be exercised")


# ---- softarm sim-devices ------------------------------------------------------------------------------

@pytest.fixture
def sim_devices():
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"))
    p = subprocess.Popen([sys.executable, "-m", "softarm.cli", "sim-devices", "--command-port",
                          "0", "--camera", "--duration", "60"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env)
    try:
        r, _, _ = select.select([p.stdout], [], [], 20.0)
        assert r, "sim-devices printed nothing"
        info = json.loads(p.stdout.readline())
        yield p, info
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        p.stdout.close()
        p.stderr.close()


def test_sim_devices_command_serves_board_mocap_camera(sim_devices):
    proc, info = sim_devices
    assert set(info) >= {"board_port", "natnet_command_port", "camera_url"}
    with PwmBoard(info["board_port"]) as board:
        st = board.set_outputs(np.full(16, 0.25), [100] * 8)
        assert st.result == 0 and len(st.pressure_adc) == 8
    with NatNetClient(command_port=info["natnet_command_port"]) as c:
        assert c.server_info.version == (4, 1)
        assert c.get_frame(2.0) is not None
    with CameraTracker(info["camera_url"], Calibration(1e-4, 1e-4, (320.0, 240.0))) as cam:
        assert cam.read() is not None
    proc.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    assert proc.wait(timeout=10) == 0 and time.monotonic() - t0 < 5


def test_sim_devices_streams_a_recorded_log(tmp_path):
    from softarm.hardware.runtime.log import McapLogger, frame_to_message
    from softarm.hardware.sim.motive_sim import pcc_arm_source, quantize_body
    from softarm.hardware.wire.natnet_codec import MocapFrame

    src = pcc_arm_source(n_segments=2)
    frames = [MocapFrame(k + 1, tuple(quantize_body(b) for b in src(k, k / 240)),
                         timestamp_s=k / 240) for k in range(120)]
    with McapLogger(tmp_path / "rec.mcap") as lg:
        for f in frames:
            lg.log("/mocap/frame", frame_to_message(f))
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"))
    p = subprocess.Popen([sys.executable, "-m", "softarm.cli", "sim-devices", "--no-board",
                          "--command-port", "0", "--mocap-rate", "240", "--replay",
                          str(tmp_path / "rec.mcap"), "--duration", "30"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        r, _, _ = select.select([p.stdout], [], [], 20.0)
        assert r
        info = json.loads(p.stdout.readline())
        with NatNetClient(command_port=info["natnet_command_port"]) as c:
            got = []
            while len(got) < 120:
                f = c.get_frame(2.0)
                if f is None:
                    break
                got.append(f)
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=10)
        p.stdout.close()
        p.stderr.close()
    assert [(f.frame_number, f.rigid_bodies) for f in got] == [
        (f.frame_number, f.rigid_bodies) for f in frames]


def test_camera_read_times_out_on_a_stalled_stream():
    cal = Calibration(1e-4, 1e-4, (320.0, 240.0))
    # the stream sends 3 frames, then keeps the connection open without sending anything
    with SimCamera(lambda k, t: render_marker((0.0, 0.0), cal), fps=30.0, max_frames=3,
                   stall_s=10.0) as cam, CameraTracker(cam.url, cal, timeout_s=1.0) as tracker:
        t0 = time.monotonic()
        with pytest.raises(OSError, match="returned no frame"):
            for _ in range(10):
                tracker.read()
        assert tracker.frames <= 3
        assert time.monotonic() - t0 < 6.0
