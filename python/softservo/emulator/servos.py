"""Emulated Dynamixel X-series servos: the control table and the instructions they obey.

Only what softservo uses is modelled: ping, read, write, sync read and sync write of the
model number, return delay time (0: as set for the tracker's rate; kept, not waited),
operating mode, torque enable, hardware error status, goal and present position. As on
the real servo, the operating mode can only be written while torque is off (otherwise the
status packet reports an access error), and a servo with a hardware
error raises the alert bit (0x80) in every status packet and switches its torque off.

Faults for testing a controller's safety: a servo can stop answering (its status
packets are never sent, though it still obeys writes) or raise a hardware error, each
from a given sync write on.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from softservo.emulator import protocol2 as p2
from softservo.errors import SettingError

MODEL_NUMBER = 1020  # XM430-W350
FIRMWARE = 46

ADDR_MODEL_NUMBER = 0
ADDR_FIRMWARE = 6
ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_GOAL_POSITION = 116
ADDR_PRESENT_POSITION = 132
TABLE_SIZE = 147

HARDWARE_ERROR_OVERLOAD = 0x20
FAULT_KINDS = ("silent", "overload")


@dataclass(frozen=True)
class Fault:
    """A fault injected into one servo from sync write number ``after`` on (from 1)."""

    servo_id: int
    kind: str
    after: int

    @classmethod
    def parse(cls, text: str) -> Fault:
        """The fault written ``ID:KIND:AFTER`` (key ``fault``; ``softservo emulate`` takes it)."""
        parts = text.split(":")
        if len(parts) != 3 or parts[1] not in FAULT_KINDS:
            raise SettingError(
                "fault",
                f"must be ID:KIND:AFTER with KIND one of {', '.join(FAULT_KINDS)}, got {text!r}",
            )
        try:
            servo_id, after = int(parts[0]), int(parts[2])
        except ValueError:
            raise SettingError("fault", f"ID and AFTER must be integers, got {text!r}") from None
        return cls(servo_id, parts[1], after)


@dataclass
class EmulatedServo:
    """One servo's control table (little-endian, as on the device)."""

    servo_id: int
    table: bytearray = field(default_factory=lambda: bytearray(TABLE_SIZE))
    silent: bool = False

    def __post_init__(self) -> None:
        self.table[ADDR_MODEL_NUMBER : ADDR_MODEL_NUMBER + 2] = struct.pack("<H", MODEL_NUMBER)
        self.table[ADDR_FIRMWARE] = FIRMWARE
        self.table[ADDR_OPERATING_MODE] = 3  # factory default: position mode

    def get(self, address: int, size: int) -> int:
        """An unsigned value of the table."""
        return int.from_bytes(self.table[address : address + size], "little")

    def signed(self, address: int) -> int:
        """A 4-byte signed value (positions)."""
        return struct.unpack("<i", bytes(self.table[address : address + 4]))[0]

    def set_signed(self, address: int, value: int) -> None:
        """Store a 4-byte signed value."""
        self.table[address : address + 4] = struct.pack("<i", int(value))

    @property
    def torque(self) -> bool:
        """Torque enabled."""
        return bool(self.table[ADDR_TORQUE_ENABLE])

    @property
    def error_byte(self) -> int:
        """The status packets' error byte (alert bit when a hardware error is latched)."""
        return p2.ERROR_ALERT if self.table[ADDR_HARDWARE_ERROR] else 0

    def write(self, address: int, data: bytes) -> int:
        """Write ``data`` at ``address``; return the status error code (0 = done)."""
        if address + len(data) > TABLE_SIZE or address < 0:
            return p2.ERROR_DATA_RANGE
        touches = range(address, address + len(data))
        if ADDR_OPERATING_MODE in touches and self.torque:
            return p2.ERROR_ACCESS  # EEPROM area is locked while torque is on
        if ADDR_TORQUE_ENABLE in touches and self.table[ADDR_HARDWARE_ERROR]:
            value = data[ADDR_TORQUE_ENABLE - address]
            if value:
                return p2.ERROR_ACCESS  # torque stays off until a reboot
        self.table[address : address + len(data)] = data
        return 0

    def raise_hardware_error(self, code: int = HARDWARE_ERROR_OVERLOAD) -> None:
        """Latch a hardware error: alert bit on, torque off."""
        self.table[ADDR_HARDWARE_ERROR] = code
        self.table[ADDR_TORQUE_ENABLE] = 0


class ServoBus:
    """The emulated servos on one bus: answers instruction packets with status packets.

    Parameters
    ----------
    ids : sequence of int
        The servos present.
    start_ticks : callable
        Initial present position of a servo id (ticks).
    faults : sequence of Fault
        Faults to inject.
    on_goal : callable, optional
        Called after every sync write with no arguments (the emulator advances its robot).
    """

    def __init__(
        self,
        ids: list[int],
        start_ticks: Callable[[int], int],
        faults: list[Fault] | None = None,
        on_goal: Callable[[], None] | None = None,
    ) -> None:
        self.servos = {i: EmulatedServo(i) for i in ids}
        for servo in self.servos.values():
            start = start_ticks(servo.servo_id)
            servo.set_signed(ADDR_PRESENT_POSITION, start)
            servo.set_signed(ADDR_GOAL_POSITION, start)
        self.faults = list(faults or [])
        self.on_goal = on_goal
        self.sync_writes = 0
        self.instructions: dict[int, int] = {}

    def handle(self, packet: p2.Packet) -> bytes:
        """Act on one instruction packet; return the status packets to send back."""
        self.instructions[packet.instruction] = self.instructions.get(packet.instruction, 0) + 1
        if packet.instruction == p2.SYNC_WRITE:
            return self._sync_write(packet.params)
        if packet.instruction == p2.SYNC_READ:
            return self._sync_read(packet.params)
        servo = self.servos.get(packet.servo_id)
        if servo is None:
            return b""  # nobody with that id on the bus: silence (the master times out)
        if packet.instruction == p2.PING:
            reply = struct.pack("<HB", MODEL_NUMBER, FIRMWARE)
            return self._status(servo, 0, reply)
        if packet.instruction == p2.READ and len(packet.params) == 4:
            address, size = struct.unpack("<HH", packet.params)
            if address + size > TABLE_SIZE:
                return self._status(servo, p2.ERROR_DATA_RANGE)
            return self._status(servo, 0, bytes(servo.table[address : address + size]))
        if packet.instruction == p2.WRITE and len(packet.params) >= 3:
            address = struct.unpack("<H", packet.params[:2])[0]
            return self._status(servo, servo.write(address, packet.params[2:]))
        return self._status(servo, p2.ERROR_INSTRUCTION)

    def _status(self, servo: EmulatedServo, error: int, params: bytes = b"") -> bytes:
        if servo.silent:
            return b""
        return p2.status(servo.servo_id, error | servo.error_byte, params)

    def _sync_write(self, params: bytes) -> bytes:
        if len(params) < 4:
            return b""
        address, size = struct.unpack("<HH", params[:4])
        block = params[4:]
        for start in range(0, len(block) - size, size + 1):
            servo = self.servos.get(block[start])
            if servo is not None:
                servo.write(address, block[start + 1 : start + 1 + size])
        if address == ADDR_GOAL_POSITION:
            self.sync_writes += 1
            self._apply_faults()
            if self.on_goal is not None:
                self.on_goal()
        return b""  # sync write has no status packets

    def _sync_read(self, params: bytes) -> bytes:
        if len(params) < 4:
            return b""
        address, size = struct.unpack("<HH", params[:4])
        out = bytearray()
        for servo_id in params[4:]:  # each answers in the order asked
            servo = self.servos.get(servo_id)
            if servo is None:
                continue
            if address + size > TABLE_SIZE:
                out += self._status(servo, p2.ERROR_DATA_RANGE)
            else:
                out += self._status(servo, 0, bytes(servo.table[address : address + size]))
        return bytes(out)

    def _apply_faults(self) -> None:
        for fault in self.faults:
            servo = self.servos.get(fault.servo_id)
            if servo is None or self.sync_writes < fault.after:
                continue
            if fault.kind == "silent":
                servo.silent = True
            elif fault.kind == "overload" and not servo.table[ADDR_HARDWARE_ERROR]:
                servo.raise_hardware_error()
