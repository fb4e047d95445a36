"""CRC-16/XMODEM (poly 0x1021, init 0x0000, no reflection, no final xor).

This is the CRC that avr-libc's ``_crc_xmodem_update`` computes byte by byte, so the firmware
(firmware/pwm_board/pwm_board.ino) and the host compute identical checksums. Check value:
``crc16_xmodem(b"123456789") == 0x31C3``.
"""

from __future__ import annotations


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
        table.append(crc)
    return tuple(table)


_TABLE = _make_table()


def crc16_xmodem(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/XMODEM of ``data``, continuing from ``crc`` (0 to start). Returns an int in [0, 65535]."""
    table = _TABLE
    for b in bytes(data):
        crc = ((crc << 8) & 0xFF00) ^ table[((crc >> 8) ^ b) & 0xFF]
    return crc


def crc16_xmodem_bitwise(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """Bit-by-bit form, a transcription of the avr-libc loop; used to cross-check the table."""
    for b in bytes(data):
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc
