"""A second, independent Protocol 2.0 decoder for the tests (bitwise CRC, its own unstuffing).

Written from the packet description, sharing nothing with dynamixel-sdk nor with
softservo.emulator.protocol2, so the three can check one another.
"""

from __future__ import annotations


def crc16_bitwise(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def decode(raw: bytes) -> tuple[int, int, bytes]:
    """(id, instruction, unstuffed parameters) of one complete packet; asserts its framing."""
    assert raw[:4] == b"\xff\xff\xfd\x00", raw.hex()
    length = raw[5] + 256 * raw[6]
    assert len(raw) == 7 + length, (len(raw), length)
    assert crc16_bitwise(raw[:-2]) == raw[-2] + 256 * raw[-1], "CRC"
    body = raw[7:-2]
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(body):
            assert body[i + 1] == 0xFD, "a header inside a payload must be stuffed"
            i += 1
        i += 1
    return raw[4], out[0], bytes(out[1:])


def split(stream: bytes) -> list[bytes]:
    """Cut a byte stream of back-to-back packets into packets."""
    packets = []
    while stream:
        assert stream[:4] == b"\xff\xff\xfd\x00", stream.hex()
        n = 7 + stream[5] + 256 * stream[6]
        packets.append(stream[:n])
        stream = stream[n:]
    return packets
