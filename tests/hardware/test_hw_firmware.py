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
             "FLAG_WATCHDOG_TRIPPED", "WATCHDOG_DEFAULT_MS"]
    assert {n: c.get(n) for n in names} == {n: getattr(bp, n) for n in names}
    # the simulated board defaults to the sketch's regulator count and watchdog period
    from softarm.hardware.sim.board_sim import SimBoard

    sim = SimBoard()
    assert c["N_PRESSURE"] == sim.n_pressure == 8
    assert re.search(r"uint16_t watchdog_ms = WATCHDOG_DEFAULT_MS;", SKETCH.read_text())
    assert c["WATCHDOG_DEFAULT_MS"] == sim.watchdog_ms == sim.default_watchdog_ms == 150


def _function(text: str, signature: str) -> str:
    """Body of the C function starting with ``signature`` (up to its closing brace)."""
    i = text.index(signature)
    depth, j = 0, text.index("{", i)
    for k in range(j, len(text)):
        depth += {"{": 1, "}": -1}.get(text[k], 0)
        if depth == 0:
            return text[j:k + 1]
    raise AssertionError(f"unterminated {signature}")


def test_sketch_watchdog_fed_only_by_new_setpoints():
    text = SKETCH.read_text()
    code = re.sub(r"//[^\n]*", "", text)  # comments do not count
    feeds = [m.start() for m in re.finditer(r"last_valid_ms\s*=\s*millis\(\)", code)]
    set_outputs = _function(code, "static void handleSetOutputs(")
    setup = _function(code, "void setup()")
    # one feed in handleSetOutputs, after the stale / out-of-range exits, and one at boot
    assert len(feeds) == 2
    assert re.search(r"last_valid_ms\s*=\s*millis\(\)", set_outputs)
    tail = set_outputs[set_outputs.index("if (bad)"):]
    assert re.search(r"last_valid_ms\s*=\s*millis\(\)", tail)
    assert "last_valid_ms" not in _function(code, "static void handleFrame(")
    # WDRF must be cleared before wdt_disable(), or the AVR keeps its watchdog on
    assert re.search(r"MCUSR\s*&=\s*~_BV\(WDRF\);\s*wdt_disable\(\);", setup)


def test_sketch_frames_start_with_a_delimiter():
    code = re.sub(r"//[^\n]*", "", SKETCH.read_text())
    send = _function(code, "static void sendFrame(")
    first = send.strip("{ \n").split(";")[0]
    assert first.strip() == "Serial.write((uint8_t)0)"


def test_sketch_uses_avr_libc_crc_and_full_off():
    text = SKETCH.read_text()
    assert "_crc_xmodem_update" in text          # the CRC crc.py reproduces
    assert "Serial.begin(1000000)" in text       # the driver's default baud rate
    assert "off = 4096" in text                  # fully off = setPWM(ch, 0, 4096)
