"""Wire format of the PWM / regulator board (Arduino Mega + PCA9685), shared by host and twin.

Frame on the wire::

    0x00 COBS( version:u8 | type:u8 | seq:u16 | payload | crc:u16 ) 0x00

The leading 0x00 ends whatever line noise came before, so the first frame after noise is not
glued to the noise and lost; a receiver ignores the empty block between two delimiters.

All integers are little-endian. ``crc`` is CRC-16/XMODEM over version..payload (what avr-libc's
``_crc_xmodem_update`` computes). COBS removes every 0x00 so the 0x00 delimiter lets a receiver
resynchronise after line noise. ``seq`` is chosen by the host and increases by one per command
(mod 2**16); the board applies a command only if its ``seq`` is newer than the last one applied, so
a delayed, reordered or duplicated frame never overrides a newer set-point, and every reply echoes
the ``seq`` it answers. HELLO (sent by the host when it connects) and a reset start a new
session: the board forgets the last sequence number, so a new host process may start again at 1.
The host never uses seq 0: a READY with seq 0 is the board's boot message (it reset), a READY
with the seq of a HELLO answers that HELLO.

Watchdog: only an applied SET_OUTPUTS (a new set-point) feeds it; GET_STATUS, HELLO, a stale
or unknown command, or one the board refused does not keep the outputs on. After a reset the
period is the firmware's default again (WATCHDOG_DEFAULT_MS), which READY reports.

Timing (firmware): each heater channel whose count changed costs about I2C_US_PER_CHANNEL of
I2C traffic to the PCA9685 before the STATUS reply goes out, so a command that changes all 16
channels keeps the board busy for about 2 ms; :func:`board_busy_us` is that budget and the host
refuses loop rates the board cannot keep (runtime.preflight).

Host -> board messages::

    HELLO        (empty)                      -> READY
    SET_OUTPUTS  pwm[16]:u16, n:u8, p[n]:u16  -> STATUS   (pwm 12-bit counts 0..4095,
                                                           p = regulator set-points 0..4095)
    GET_STATUS   (empty)                      -> STATUS
    ALL_OFF      (empty)                      -> STATUS   (heaters off, regulators vented)
    SET_WATCHDOG period_ms:u16 (50..2000)     -> STATUS

Board -> host messages::

    READY     version:u8, n_pwm:u8, n_pressure:u8, watchdog_ms:u16, firmware:u16
              (sent after every reset and in answer to HELLO; the host checks ``version``)
    STATUS    ack_seq:u16, result:u8, flags:u8, rx_bad:u16, rx_stale:u16, n:u8, p_adc[n]:u16
              (``p_adc`` = measured regulator pressures, 10-bit ADC counts 0..1023)
    WATCHDOG  last_seq:u16   (sent once when the watchdog switched every output off)

The decoder never raises on bad input: malformed frames are dropped and counted.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from . import cobs
from .crc import crc16_xmodem

PROTOCOL_VERSION = 1
N_PWM = 16
PWM_MAX_COUNT = 4095          # PCA9685 is 12-bit
SETPOINT_MAX_COUNT = 4095     # regulator set-point, 12-bit timer PWM on the Mega
ADC_MAX_COUNT = 1023          # Mega ADC is 10-bit
MAX_PRESSURE_CHANNELS = 16
WATCHDOG_MIN_MS = 50
WATCHDOG_MAX_MS = 2000
WATCHDOG_DEFAULT_MS = 150     # the firmware's period after every reset
BAUD_RATE = 1_000_000
#: I2C time per changed PCA9685 channel at 400 kHz (address, register, 4 data bytes + ACKs,
#: Wire.endTransmission overhead), as measured on the Mega for issue 11.
I2C_US_PER_CHANNEL = 126.0
#: Main-loop work per frame besides I2C: COBS decode, CRC, one analogRead (~110 us).
FIRMWARE_OVERHEAD_US = 200.0
HEADER = struct.Struct("<BBH")
#: Largest decoded frame: header + SET_OUTPUTS with 16 pressure channels + CRC.
MAX_FRAME = HEADER.size + 2 * N_PWM + 1 + 2 * MAX_PRESSURE_CHANNELS + 2 + 8
#: Largest COBS-encoded frame (one overhead byte per 254, plus one).
MAX_ENCODED = MAX_FRAME + MAX_FRAME // 254 + 2

# message types
HELLO = 0x01
SET_OUTPUTS = 0x02
GET_STATUS = 0x03
ALL_OFF = 0x04
SET_WATCHDOG = 0x05
READY = 0x80
STATUS = 0x81
WATCHDOG = 0x82

MESSAGE_NAMES = {HELLO: "HELLO", SET_OUTPUTS: "SET_OUTPUTS", GET_STATUS: "GET_STATUS",
                 ALL_OFF: "ALL_OFF", SET_WATCHDOG: "SET_WATCHDOG", READY: "READY",
                 STATUS: "STATUS", WATCHDOG: "WATCHDOG"}

# STATUS.result codes
RESULT_OK = 0
RESULT_OUT_OF_RANGE = 1
RESULT_STALE_SEQ = 2
RESULT_BAD_LENGTH = 3
RESULT_UNKNOWN_TYPE = 4
RESULT_BAD_VERSION = 5
RESULT_NAMES = {0: "ok", 1: "out_of_range", 2: "stale_seq", 3: "bad_length", 4: "unknown_type",
                5: "bad_version"}

# STATUS.flags bits
FLAG_OUTPUTS_OFF = 0x01        # every heater off and every regulator vented
FLAG_WATCHDOG_TRIPPED = 0x02   # latched: the watchdog fired since the last SET_OUTPUTS

READY_STRUCT = struct.Struct("<BBBHH")
STATUS_HEAD = struct.Struct("<HBBHHB")


class ProtocolError(ValueError):
    """A frame or payload that does not follow the board protocol."""


class ProtocolVersionError(ProtocolError):
    """The board speaks a different protocol version than this host code."""


@dataclass(frozen=True)
class Frame:
    """One decoded frame: protocol ``version``, message ``type``, ``seq`` and raw ``payload``."""

    version: int
    type: int
    seq: int
    payload: bytes


def encode_frame(msg_type: int, seq: int, payload: bytes = b"",
                 version: int = PROTOCOL_VERSION) -> bytes:
    """Build the wire bytes (COBS-encoded, 0x00-terminated) of one frame."""
    body = HEADER.pack(version & 0xFF, msg_type & 0xFF, seq & 0xFFFF) + bytes(payload)
    body += struct.pack("<H", crc16_xmodem(body))
    return b"\x00" + cobs.encode(body) + b"\x00"


def decode_block(block: bytes) -> Frame:
    """Decode one COBS block (without delimiter). Raises ProtocolError / CobsError on bad input."""
    if len(block) > MAX_ENCODED:
        raise ProtocolError(f"frame of {len(block)} encoded bytes exceeds {MAX_ENCODED}")
    raw = cobs.decode(block)
    if len(raw) < HEADER.size + 2:
        raise ProtocolError(f"frame of {len(raw)} bytes is shorter than header + CRC (6)")
    (crc_rx,) = struct.unpack_from("<H", raw, len(raw) - 2)
    crc = crc16_xmodem(raw[:-2])
    if crc != crc_rx:
        raise ChecksumError(f"CRC mismatch: frame says 0x{crc_rx:04x}, computed 0x{crc:04x}")
    version, msg_type, seq = HEADER.unpack_from(raw, 0)
    return Frame(version, msg_type, seq, raw[HEADER.size:-2])


class ChecksumError(ProtocolError):
    """CRC-16 of a frame does not match."""


@dataclass
class DecoderStats:
    """Counters of a FrameDecoder; bad input is counted, never raised."""

    frames: int = 0
    cobs_errors: int = 0
    crc_errors: int = 0
    length_errors: int = 0
    overflows: int = 0

    @property
    def bad_frames(self) -> int:
        """Every frame dropped for any reason."""
        return self.cobs_errors + self.crc_errors + self.length_errors + self.overflows


class FrameDecoder:
    """Streaming decoder: feed it bytes as they arrive, get whole valid frames back.

    Memory is bounded: a run of more than MAX_ENCODED bytes without a delimiter is discarded
    (counted as an overflow) and the decoder resynchronises on the next 0x00.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._discarding = False
        self.stats = DecoderStats()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Consume ``data`` and return the frames completed by it (possibly none)."""
        frames: list[Frame] = []
        data = bytes(data)
        start = 0
        while True:
            idx = data.find(b"\x00", start)
            if idx < 0:
                self._append(data[start:])
                break
            self._append(data[start:idx])
            if self._discarding:
                self._discarding = False
            elif self._buf:
                frame = self._decode(bytes(self._buf))
                if frame is not None:
                    frames.append(frame)
            self._buf.clear()
            start = idx + 1
        return frames

    def _append(self, part: bytes) -> None:
        if self._discarding or not part:
            return
        self._buf += part
        if len(self._buf) > MAX_ENCODED:
            self._buf.clear()
            self._discarding = True
            self.stats.overflows += 1

    def _decode(self, block: bytes) -> Frame | None:
        try:
            frame = decode_block(block)
        except cobs.CobsError:
            self.stats.cobs_errors += 1
            return None
        except ChecksumError:
            self.stats.crc_errors += 1
            return None
        except ProtocolError:
            self.stats.length_errors += 1
            return None
        self.stats.frames += 1
        return frame


def board_busy_us(n_changed_channels: int, n_pressure: int = 8,
                  baudrate: int = BAUD_RATE) -> float:
    """Time (us) one SET_OUTPUTS that changes ``n_changed_channels`` heater channels occupies
    the board: the longest of receiving the frame, sending the STATUS (10 bits per byte at
    ``baudrate``; both by UART interrupt, in parallel with the main loop) and the main loop's own
    work (I2C writes plus per-frame overhead). A loop period shorter than this makes the board
    fall behind: its receive buffer fills and replies come ever later."""
    if not 0 <= n_changed_channels <= N_PWM:
        raise ValueError(f"n_changed_channels must be in [0, {N_PWM}], got {n_changed_channels}")
    frame = len(encode_frame(SET_OUTPUTS, 1, pack_set_outputs([1] * N_PWM, [1] * n_pressure)))
    reply = len(encode_frame(STATUS, 1, pack_status(StatusReport(1, 0, 0, 0, 0,
                                                                 (1,) * n_pressure))))
    work_us = n_changed_channels * I2C_US_PER_CHANNEL + FIRMWARE_OVERHEAD_US
    return max(frame * 10 / baudrate * 1e6, reply * 10 / baudrate * 1e6, work_us)


def seq_newer(a: int, b: int) -> bool:
    """True if sequence number ``a`` is newer than ``b`` in mod-2**16 serial-number arithmetic."""
    d = (a - b) & 0xFFFF
    return 0 < d < 0x8000


# ---- payloads --------------------------------------------------------------------------------

def pack_set_outputs(pwm_counts, pressure_counts) -> bytes:
    """Payload of SET_OUTPUTS: 16 PWM counts (0..4095) and n regulator set-points (0..4095)."""
    pwm = [int(c) for c in pwm_counts]
    prs = [int(c) for c in pressure_counts]
    if len(pwm) != N_PWM:
        raise ProtocolError(f"pwm_counts must have {N_PWM} entries, got {len(pwm)}")
    if len(prs) > MAX_PRESSURE_CHANNELS:
        raise ProtocolError(f"at most {MAX_PRESSURE_CHANNELS} pressure channels, got {len(prs)}")
    for name, vals, hi in (("pwm_counts", pwm, PWM_MAX_COUNT),
                           ("pressure_counts", prs, SETPOINT_MAX_COUNT)):
        for i, v in enumerate(vals):
            if not 0 <= v <= hi:
                raise ProtocolError(f"{name}[{i}] = {v} outside [0, {hi}]")
    return struct.pack(f"<{N_PWM}HB{len(prs)}H", *pwm, len(prs), *prs)


def unpack_set_outputs(payload: bytes) -> tuple[list[int], list[int]]:
    """Inverse of pack_set_outputs; raises ProtocolError on a wrong length (values unchecked)."""
    if len(payload) < 2 * N_PWM + 1:
        raise ProtocolError(f"SET_OUTPUTS payload of {len(payload)} bytes is too short")
    pwm = list(struct.unpack_from(f"<{N_PWM}H", payload, 0))
    n = payload[2 * N_PWM]
    if n > MAX_PRESSURE_CHANNELS or len(payload) != 2 * N_PWM + 1 + 2 * n:
        raise ProtocolError(f"SET_OUTPUTS payload of {len(payload)} bytes does not fit n={n}")
    prs = list(struct.unpack_from(f"<{n}H", payload, 2 * N_PWM + 1))
    return pwm, prs


@dataclass(frozen=True)
class ReadyInfo:
    """Contents of READY: what the board is and how it is configured."""

    version: int
    n_pwm: int
    n_pressure: int
    watchdog_ms: int
    firmware: int


def pack_ready(info: ReadyInfo) -> bytes:
    """Payload of READY."""
    return READY_STRUCT.pack(info.version, info.n_pwm, info.n_pressure, info.watchdog_ms,
                             info.firmware)


def unpack_ready(payload: bytes) -> ReadyInfo:
    """Parse a READY payload; raises ProtocolError on a wrong length."""
    if len(payload) != READY_STRUCT.size:
        raise ProtocolError(f"READY payload of {len(payload)} bytes, expected {READY_STRUCT.size}")
    return ReadyInfo(*READY_STRUCT.unpack(payload))


@dataclass(frozen=True)
class StatusReport:
    """Contents of STATUS (raw counts; drivers convert to SI)."""

    ack_seq: int
    result: int
    flags: int
    rx_bad: int
    rx_stale: int
    pressure_adc: tuple[int, ...] = field(default_factory=tuple)

    @property
    def outputs_off(self) -> bool:
        """Every heater off and every regulator vented."""
        return bool(self.flags & FLAG_OUTPUTS_OFF)

    @property
    def watchdog_tripped(self) -> bool:
        """The firmware watchdog fired since the last SET_OUTPUTS."""
        return bool(self.flags & FLAG_WATCHDOG_TRIPPED)


def pack_status(st: StatusReport) -> bytes:
    """Payload of STATUS."""
    n = len(st.pressure_adc)
    return STATUS_HEAD.pack(st.ack_seq, st.result, st.flags, st.rx_bad & 0xFFFF,
                            st.rx_stale & 0xFFFF, n) + struct.pack(f"<{n}H", *st.pressure_adc)


def unpack_status(payload: bytes) -> StatusReport:
    """Parse a STATUS payload; raises ProtocolError on a wrong length."""
    if len(payload) < STATUS_HEAD.size:
        raise ProtocolError(f"STATUS payload of {len(payload)} bytes is too short")
    ack, result, flags, bad, stale, n = STATUS_HEAD.unpack_from(payload, 0)
    if n > MAX_PRESSURE_CHANNELS or len(payload) != STATUS_HEAD.size + 2 * n:
        raise ProtocolError(f"STATUS payload of {len(payload)} bytes does not fit n={n}")
    adc = struct.unpack_from(f"<{n}H", payload, STATUS_HEAD.size)
    return StatusReport(ack, result, flags, bad, stale, tuple(adc))
