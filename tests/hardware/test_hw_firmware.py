"""The Arduino sketch cannot be compiled here; check that it states the same protocol constants
as the Python side (wire/board_frames.py), so the firmware and its simulated twin stay in step."""

from __future__ import annotations

import re
from pathlib import Path

from softarm.hardware.wire import board_frames as bp

SKETCH = Path(__file__).resolve().parents[2] / "firmware" / "pwm_board" / "pwm_board.ino"


def _constants() -> dict[str, int]:
    text = SKETCH.read_text()
    out = {}
    for name, value in re.findall(r"\b([A-Z][A-Z0-9_]+)\s*=\s*(0x[0-9A-Fa-f]+|\d+)\b", text):
        out.setdefault(name, int(value, 0))
    return out


def test_sketch_constants_match_board_frames():
    c = _constants()
    names = ["PROTOCOL_VERSION", "N_PWM", "MAX_PRESSURE_CHANNELS", "PWM_MAX_COUNT",
             "SETPOINT_MAX_COUNT", "WATCHDOG_MIN_MS", "WATCHDOG_MAX_MS", "HELLO", "SET_OUTPUTS",
             "GET_STATUS", "ALL_OFF", "SET_WATCHDOG", "READY", "STATUS", "WATCHDOG",
             "RESULT_OK", "RESULT_OUT_OF_RANGE", "RESULT_STALE_SEQ", "RESULT_BAD_LENGTH",
             "RESULT_UNKNOWN_TYPE", "RESULT_BAD_VERSION", "FLAG_OUTPUTS_OFF",
             "FLAG_WATCHDOG_TRIPPED"]
    assert {n: c.get(n) for n in names} == {n: getattr(bp, n) for n in names}
    # the simulated board defaults to the sketch's regulator count and watchdog period
    from softarm.hardware.sim.board_sim import SimBoard

    sim = SimBoard()
    assert c["N_PRESSURE"] == sim.n_pressure == 8
    m = re.search(r"uint16_t watchdog_ms = (\d+);", SKETCH.read_text())
    assert int(m.group(1)) == sim._watchdog_ms == 150


def test_sketch_uses_avr_libc_crc_and_full_off():
    text = SKETCH.read_text()
    assert "_crc_xmodem_update" in text          # the CRC crc.py reproduces
    assert "Serial.begin(1000000)" in text       # the driver's default baud rate
    assert "off = 4096" in text                  # fully off = setPWM(ch, 0, 4096)
