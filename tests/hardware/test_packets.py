"""Sync write / sync read packets of the Dynamixel backend, byte by byte.

The packets dynamixel-sdk sends for `DynamixelBus` are captured from a fake port and decoded
by the tests' own decoder (`decoder.py`); the emulator's status packets are decoded the same
way; and the emulator's parser reads the SDK's packets.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from softservo.emulator import protocol2 as p2
from softservo.emulator.servos import ServoBus
from softservo.hardware.dynamixel import DynamixelBus
from softservo.hardware.robot_file import ActuatorSettings

from .decoder import crc16_bitwise, decode, split


class LoopbackPort:
    """Stands in for pyserial: what is written goes to an emulated bus, replies come back."""

    def __init__(self, bus: ServoBus) -> None:
        self.bus = bus
        self.reader = p2.PacketReader()
        self.sent: list[bytes] = []
        self.replies = bytearray()
        self.in_waiting = 0

    def write(self, data) -> int:
        data = bytes(data)
        self.sent.append(data)
        for packet in self.reader.feed(data):
            self.replies += self.bus.handle(packet)
        return len(data)

    def read(self, n: int) -> bytes:
        out = bytes(self.replies[:n])
        del self.replies[:n]
        return out

    def reset_input_buffer(self) -> None:
        self.replies.clear()

    def close(self) -> None:
        pass


def settings(ids=(1, 2, 3, 4)) -> ActuatorSettings:
    return ActuatorSettings(
        "dynamixel", "/dev/fake", 1000000, tuple(ids), 0.01, 4096, np.ones(len(ids)),
        "present", 0.05,
    )  # fmt: skip


def bus_on(port_type=LoopbackPort):
    """A `DynamixelBus` on a fake port of ``port_type`` to four emulated servos."""
    servos = ServoBus([1, 2, 3, 4], lambda i: 1000 * i)
    bus = DynamixelBus(settings())
    port = port_type(servos)
    bus.port.ser = port
    bus.port.is_open = True
    bus.port.tx_time_per_byte = 0.01
    bus.port.setBaudRate = lambda rate: True  # the fake port has no baud rate
    bus.port.openPort = lambda: True
    return bus, port, servos


@pytest.fixture
def bus_and_port():
    return bus_on()


def test_crc_implementations_agree_on_the_standard_check_value():
    assert crc16_bitwise(b"123456789") == p2.crc16(b"123456789") == 0xFEE8


def test_sync_write_of_goal_position_is_byte_correct_with_stuffing(bus_and_port):
    bus, port, servos = bus_and_port
    # 0x00FDFFFF little-endian is FF FF FD 00: a header inside the payload, to be stuffed
    ticks = np.array([0x00FDFFFF, -5, 70000, 0])
    bus.write_goals(ticks)
    (raw,) = port.sent
    servo_id, instruction, params = decode(raw)
    assert servo_id == 0xFE and instruction == 0x83
    assert b"\xff\xff\xfd\xfd" in raw  # stuffed on the wire
    address, size = struct.unpack("<HH", params[:4])
    assert (address, size) == (116, 4)
    block = params[4:]
    assert len(block) == 4 * 5
    for k, servo in enumerate((1, 2, 3, 4)):
        assert block[5 * k] == servo
        assert struct.unpack("<i", block[5 * k + 1 : 5 * k + 5])[0] == ticks[k]
    # and the emulated servos took the goals
    assert [servos.servos[i].signed(116) for i in (1, 2, 3, 4)] == list(ticks)


def test_sync_read_of_present_position_is_byte_correct(bus_and_port):
    bus, port, servos = bus_and_port
    servos.servos[3].set_signed(132, -123456)
    present = bus.read_present()
    (raw,) = port.sent
    servo_id, instruction, params = decode(raw)
    assert servo_id == 0xFE and instruction == 0x82
    assert struct.unpack("<HH", params[:4]) == (132, 4)
    assert list(params[4:]) == [1, 2, 3, 4]
    assert list(present) == [1000, 2000, -123456, 4000]
    # the emulator's answers, decoded independently: one status packet per servo, in order
    replies = b"".join(servos.handle(p2.Packet(0xFE, 0x82, params)) for _ in range(1))
    packets = [decode(p) for p in split(replies)]
    assert [p[0] for p in packets] == [1, 2, 3, 4]
    assert all(p[1] == 0x55 and p[2][0] == 0 for p in packets)
    assert struct.unpack("<i", packets[2][2][1:5])[0] == -123456


def test_status_packet_with_stuffing_and_alert_decodes():
    raw = p2.status(7, p2.ERROR_ALERT, struct.pack("<i", 0x00FDFFFF))
    servo_id, instruction, params = decode(raw)
    assert (servo_id, instruction, params[0]) == (7, 0x55, 0x80)
    assert struct.unpack("<i", params[1:5])[0] == 0x00FDFFFF


def test_open_sets_extended_position_mode_with_torque_off_first(bus_and_port):
    bus, port, servos = bus_and_port
    present = bus.open()
    assert list(present) == [1000, 2000, 3000, 4000]
    writes = [decode(raw) for raw in port.sent if decode(raw)[1] == 0x03]
    per_servo = [(sid, struct.unpack("<H", prm[:2])[0], prm[2]) for sid, _, prm in writes]
    assert per_servo[:3] == [(1, 64, 0), (1, 11, 4), (1, 64, 1)]
    assert all(servos.servos[i].get(11, 1) == 4 and servos.servos[i].torque for i in (1, 2, 3, 4))
    bus.torque_off()
    sid, inst, params = decode(port.sent[-1])
    assert (sid, inst, params[:4]) == (0xFE, 0x83, struct.pack("<HH", 64, 1))
    assert not any(servos.servos[i].torque for i in (1, 2, 3, 4))


def test_emulated_servo_refuses_mode_change_with_torque_on():
    servos = ServoBus([1], lambda i: 0)
    servos.servos[1].write(64, b"\x01")
    reply = servos.handle(p2.Packet(1, 0x03, struct.pack("<H", 11) + b"\x04"))
    assert decode(reply)[2][0] == p2.ERROR_ACCESS


def test_emulator_parser_drops_a_corrupt_packet():
    good = p2.encode(1, p2.PING)
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    reader = p2.PacketReader()
    assert reader.feed(bytes(bad) + good) == [p2.Packet(1, p2.PING, b"")]
    assert reader.crc_errors == 1


def test_emulator_parser_finds_the_packets_after_one_cut_short():
    # A master interrupted mid-packet (a signal) sends the next packets right after the
    # fragment: the fragment's length spans them, and they must not be lost with it.
    goals = p2.encode(p2.BROADCAST_ID, p2.SYNC_WRITE, bytes(range(30)))
    ping = p2.encode(1, p2.PING)
    reader = p2.PacketReader()
    found = reader.feed(goals[:12] + goals + ping)
    assert found == [
        p2.Packet(p2.BROADCAST_ID, p2.SYNC_WRITE, bytes(range(30))),
        p2.Packet(1, p2.PING, b""),
    ]
    assert reader.crc_errors == 1


def test_open_reads_each_servos_return_delay_time_and_a_slow_bus_is_warned(bus_and_port):
    from softservo.hardware.return_delay import return_delay_warning

    bus, _, servos = bus_and_port
    servos.servos[2].table[9] = 250  # factory value: 0.5 ms before each answer
    servos.servos[3].table[9] = 250
    servos.servos[4].table[9] = 250
    bus.open()
    assert bus.return_delays == {1: 0, 2: 250, 3: 250, 4: 250}
    warning = return_delay_warning(bus.return_delays, 1 / 240)
    assert warning is not None and "servos 2, 3, 4 wait 500 µs each" in warning
    assert "1.50 ms of each sync read in a 4.17 ms period" in warning
    assert return_delay_warning(bus.return_delays, 1 / 60) is None  # a quarter of 16.7 ms
