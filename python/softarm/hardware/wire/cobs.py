"""Consistent Overhead Byte Stuffing (COBS).

COBS removes every 0x00 byte from a frame so 0x00 can delimit frames on the serial line: after
a corrupted or dropped byte the receiver resynchronises at the next 0x00. Overhead is one byte
per 254 bytes of payload plus one.
"""

from __future__ import annotations


class CobsError(ValueError):
    """A byte string is not a valid COBS encoding."""


def encode(data: bytes | bytearray) -> bytes:
    """COBS-encode ``data``. The result contains no 0x00 byte and no delimiter."""
    out = bytearray()
    code_pos = 0
    out.append(0)  # placeholder for the first code byte
    code = 1
    for b in bytes(data):
        if b == 0:
            out[code_pos] = code
            code_pos = len(out)
            out.append(0)
            code = 1
        else:
            out.append(b)
            code += 1
            if code == 0xFF:
                out[code_pos] = code
                code_pos = len(out)
                out.append(0)
                code = 1
    out[code_pos] = code
    return bytes(out)


def decode(data: bytes | bytearray) -> bytes:
    """Decode a COBS block (without its 0x00 delimiter). Raises CobsError if malformed."""
    src = bytes(data)
    n = len(src)
    if n == 0:
        raise CobsError("empty COBS block")
    out = bytearray()
    i = 0
    while i < n:
        code = src[i]
        if code == 0:
            raise CobsError(f"zero byte inside COBS block at offset {i}")
        end = i + code
        if end > n:
            raise CobsError(f"COBS code {code} at offset {i} runs past the end ({n} bytes)")
        block = src[i + 1:end]
        if 0 in block:
            raise CobsError(f"zero byte inside COBS block near offset {i}")
        out += block
        i = end
        # A code of 0xFF means "254 data bytes, no zero follows"; the last block has no zero.
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
